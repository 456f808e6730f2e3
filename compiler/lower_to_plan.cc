#include "compiler/lower_to_plan.h"

#include "support/overloaded.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "compiler/passes.h"
#include "ir/validate.h"
#include "support/version.h"

namespace taxel::compiler {
namespace {

std::vector<float> BiasOrZeros(const ir::Tensor& bias, uint32_t size) {
  return bias.present ? bias.values : std::vector<float>(size, 0.f);
}

// Dense P^k for k = 0..K in double, [k][i][j]: from the sparse powers normalize_graph built, or
// (a conv assembled without that pass) by dense products with P.
std::vector<double> DensePowers(const ir::TagConv& conv) {
  const ir::SparseMatrix& p = *conv.propagation;
  const size_t n = p.rows;
  std::vector<double> powers((conv.k + 1) * n * n, 0.0);
  for (size_t i = 0; i < n; ++i) powers[i * n + i] = 1.0;
  for (uint32_t k = 1; k <= conv.k; ++k) {
    double* dense = &powers[k * n * n];
    if (k == 1 || k - 2 < conv.propagation_powers.size()) {
      const ir::SparseMatrix& pk = k == 1 ? p : conv.propagation_powers[k - 2];
      for (size_t i = 0; i < n; ++i) {
        for (uint32_t e = pk.row_begin[i]; e < pk.row_begin[i + 1]; ++e) dense[i * n + pk.column[e]] = pk.value[e];
      }
      continue;
    }
    const double* prev = &powers[(k - 1) * n * n];
    for (size_t i = 0; i < n; ++i) {
      for (uint32_t e = p.row_begin[i]; e < p.row_begin[i + 1]; ++e) {
        const double* src = prev + size_t{p.column[e]} * n;
        for (size_t j = 0; j < n; ++j) dense[i * n + j] += p.value[e] * src[j];
      }
    }
  }
  return powers;
}

plan::GraphConvOp LowerConv(const ir::TagConv& conv, uint32_t nodes, bool binary_input) {
  plan::GraphConvOp op;
  op.nodes = nodes;
  op.in_channels = conv.in_channels;
  op.out_channels = conv.out_channels;
  op.hops = conv.k;
  if (conv.fused_input_pool) {
    op.pool_window = conv.fused_input_pool->window;
    op.pool_stride = conv.fused_input_pool->stride;
  }
  op.bias = BiasOrZeros(conv.bias, conv.out_channels);
  switch (conv.order) {
    case ir::ConvOrder::kHopsOnOutputs: op.strategy = plan::ConvStrategy::kHopsOnOutputs; break;
    case ir::ConvOrder::kEventColumns: op.strategy = plan::ConvStrategy::kEventColumns; break;
    case ir::ConvOrder::kHopsOnInputs: op.strategy = plan::ConvStrategy::kHopsOnInputs; break;
    case ir::ConvOrder::kUnchosen: op.strategy = plan::ConvStrategy::kHopsOnInputs; break;  // no cost model ran
  }
  if (op.strategy == plan::ConvStrategy::kEventColumns) {
    op.event_columns = BuildEventColumns(conv, nodes);
    return op;
  }
  const ir::SparseMatrix& p = *conv.propagation;
  op.propagation = LowerCsr(p);
  const uint32_t in = conv.in_channels, out = conv.out_channels;
  op.hop_weights.resize((conv.k + 1) * in * out);
  for (uint32_t k = 0; k <= conv.k; ++k) {
    for (uint32_t c = 0; c < out; ++c) {
      for (uint32_t q = 0; q < in; ++q) {
        op.hop_weights[(k * in + q) * out + c] = conv.hop_weights[k].values[c * in + q];
      }
    }
  }
  // The dense P^k columns are worth it only while small; past the budget the executor
  // propagates through the sparse P instead (same results within rounding).
  if (binary_input && op.strategy == plan::ConvStrategy::kHopsOnInputs && HopColumnsFit(conv, nodes)) {
    // Event-driven propagation: an input event at taxel j adds column j of each P^k.
    const std::vector<double> powers = DensePowers(conv);
    const size_t stride = op.padded_nodes();
    op.hop_columns.assign((conv.k + 1) * nodes * stride, 0.f);
    for (uint32_t k = 0; k <= conv.k; ++k) {
      for (size_t i = 0; i < nodes; ++i) {
        for (size_t j = 0; j < nodes; ++j) {
          op.hop_columns[(k * nodes + j) * stride + i] = static_cast<float>(powers[(k * nodes + i) * nodes + j]);
        }
      }
    }
  }
  return op;
}

plan::ChannelAffineOp LowerBatchNorm(const ir::BatchNorm& bn) {
  plan::ChannelAffineOp op;
  op.channels = bn.channels;
  for (uint32_t c = 0; c < bn.channels; ++c) {
    const double s = bn.scale(c);
    op.scale.push_back(static_cast<float>(s));
    op.shift.push_back(static_cast<float>(bn.beta.values[c] - s * bn.running_mean.values[c]));
  }
  return op;
}

plan::LinearOp LowerLinear(const ir::Linear& linear) {
  plan::LinearOp op;
  op.in_features = linear.in_features;
  op.out_features = linear.out_features;
  op.bias = BiasOrZeros(linear.bias, linear.out_features);
  op.weight_by_input.resize(size_t{linear.in_features} * linear.out_features);
  for (uint32_t o = 0; o < linear.out_features; ++o) {
    for (uint32_t j = 0; j < linear.in_features; ++j) {
      op.weight_by_input[size_t{j} * linear.out_features + o] =
          linear.weight.values[size_t{o} * linear.in_features + j];
    }
  }
  return op;
}

plan::Epilogue LowerEpilogue(const ir::Epilogue& e) {
  plan::Epilogue out;
  out.activation = e.activation == ir::Activation::kRelu      ? plan::Activation::kRelu
                   : e.activation == ir::Activation::kSigmoid ? plan::Activation::kSigmoid
                                                              : plan::Activation::kNone;
  out.pool_ratio = e.pool_ratio;
  return out;
}

plan::StaticGraphConvOp LowerStaticGraphConv(const ir::GraphOperator& g, uint32_t in, uint32_t out,
                                             const ir::Tensor& weight, const ir::Tensor& bias,
                                             const ir::Epilogue& epilogue) {
  plan::StaticGraphConvOp op;
  op.nodes = g.nodes;
  op.in_channels = in;
  op.out_channels = out;
  op.theta_first = g.theta_first;
  op.weight = weight.values;
  op.bias = BiasOrZeros(bias, out);
  op.epilogue = LowerEpilogue(epilogue);
  switch (g.form) {
    case ir::PropagationForm::kFactored:
      op.form = plan::PropagationForm::kFactored;
      op.left = LowerCsr(g.left);
      op.right = LowerCsr(g.right);
      break;
    case ir::PropagationForm::kDense: {
      op.form = plan::PropagationForm::kDense;
      op.dense_g.assign(size_t{g.nodes} * g.nodes, 0.f);
      for (uint32_t i = 0; i < g.nodes; ++i) {
        for (uint32_t e = g.g.row_begin[i]; e < g.g.row_begin[i + 1]; ++e) {
          op.dense_g[size_t{i} * g.nodes + g.g.column[e]] = static_cast<float>(g.g.value[e]);
        }
      }
      break;
    }
    default:
      op.form = plan::PropagationForm::kSparse;
      op.g = LowerCsr(g.g);
      break;
  }
  return op;
}

}  // namespace

plan::CsrMatrix LowerCsr(const ir::SparseMatrix& m) {
  return plan::CsrMatrix{m.rows, m.cols, m.row_begin, m.column, std::vector<float>(m.value.begin(), m.value.end())};
}

std::vector<float> BuildEventColumns(const ir::TagConv& conv, uint32_t nodes) {
  const size_t n = nodes, in = conv.in_channels, out = conv.out_channels;
  const std::vector<double> powers = DensePowers(conv);
  std::vector<float> columns(n * in * n * out);
  for (size_t j = 0; j < n; ++j) {
    for (size_t q = 0; q < in; ++q) {
      float* row = &columns[(j * in + q) * n * out];
      for (size_t i = 0; i < n; ++i) {
        for (size_t c = 0; c < out; ++c) {
          double sum = 0.0;
          for (uint32_t k = 0; k <= conv.k; ++k) {
            sum += powers[(k * n + i) * n + j] * conv.hop_weights[k].values[c * in + q];
          }
          row[i * out + c] = static_cast<float>(sum);
        }
      }
    }
  }
  return columns;
}

Expected<plan::Plan> LowerToPlan(ir::Model& model, bool move_weights) {
  auto analysis = ir::ValidateModel(model);
  if (!analysis.ok()) return analysis.status();
  plan::Plan plan;
  plan.model_name = model.name;
  // Which compiler made the plan, and who wrote the model it came from.
  plan.producer = std::string("taxel compile ") + kVersion +
                  (model.producer.empty() ? std::string() : " (model by " + model.producer + ")");
  plan.is_static = model.is_static();
  // Values by IR name: the plan's inputs, then each step's result (a flatten aliases its input).
  std::map<std::string, uint32_t> value_of;
  std::map<std::string, const ir::ValueShape*> shape_of;
  for (size_t i = 0; i < model.inputs.size(); ++i) {
    const ir::Input& in = model.inputs[i];
    plan.inputs.push_back({in.name, in.taxels, in.channels, in.time_bins, in.binary, in.features, in.fields});
    value_of[in.name] = static_cast<uint32_t>(i);
    shape_of[in.name] = &analysis->input_shapes[i];
  }
  for (size_t index : analysis->order) {
    const ir::Layer& layer = model.layers[index];
    const ir::ValueShape& out_shape = analysis->shapes[index];
    const ir::ValueShape& in_shape = *shape_of.at(layer.inputs[0]);
    shape_of[layer.name] = &out_shape;
    plan::Step step;
    step.name = layer.name;
    step.binary_input = true;  // when every operand is binary
    for (const std::string& in : layer.inputs) {
      step.operands.push_back(value_of.at(in));
      step.in_width += plan.ValueWidth(value_of.at(in));
      step.binary_input = step.binary_input && shape_of.at(in)->binary;
    }
    step.out_width = static_cast<uint32_t>(out_shape.elements());
    step.time_steps_out = out_shape.time_steps;
    using Lowered = Expected<std::optional<plan::Op>>;  // nullopt: the layer moves no data
    const auto emit = [](plan::Op op) -> Lowered { return std::optional<plan::Op>(std::move(op)); };
    Lowered lowered = std::visit(
        Overloaded{
            [&](const ir::Flatten&) -> Lowered { return std::optional<plan::Op>(); },  // nothing to compute
            [&](const ir::TemporalMaxPool& pool) -> Lowered {
              return emit(plan::TemporalMaxPoolOp{pool.window, pool.stride});
            },
            [&](const ir::TagConv& conv) -> Lowered {
              if (!conv.propagation) return Status::Error("layer '" + layer.name + "': graph not normalized before lowering");
              // Event columns add one column per nonzero input, whatever its value: 0/1 inputs only.
              const double n = model.sensor.num_taxels;
              const double column_bytes =
                  std::max(static_cast<double>(conv.in_channels) * conv.out_channels * n * n * sizeof(float),
                           PowersBytes(conv, model.sensor.num_taxels));
              if (conv.order == ir::ConvOrder::kEventColumns && (column_bytes > kMaxDenseTableBytes || !HasAllPowers(conv))) {
                return Status::Error("layer '" + layer.name + "': evaluation order event-columns needs a " +
                                     std::to_string(static_cast<uint64_t>(column_bytes) >> 20) + " MiB table, over the " +
                                     std::to_string(static_cast<uint64_t>(kMaxDenseTableBytes) >> 20) +
                                     " MiB limit; use hops-on-inputs or hops-on-outputs");
              }
              if (conv.order == ir::ConvOrder::kEventColumns && !step.binary_input) {
                return Status::Error("layer '" + layer.name + "': evaluation order event-columns needs binary (0/1) "
                                     "input, found real values; use hops-on-inputs or hops-on-outputs");
              }
              return emit(LowerConv(conv, model.sensor.num_taxels, step.binary_input));
            },
            [&](const ir::BatchNorm& bn) -> Lowered { return emit(LowerBatchNorm(bn)); },
            [&](const ir::Lif& lif) -> Lowered {
              return emit(plan::LifOp{lif.decay, lif.threshold,
                                 lif.reset == ir::LifReset::kSubtract ? plan::LifReset::kSubtract : plan::LifReset::kToZero});
            },
            [&](const ir::Linear& linear) -> Lowered {
              std::vector<float>& weight = std::get<ir::Linear>(model.layers[index].kind).weight.values;
              if (!model.is_static()) {
                plan::LinearOp op = LowerLinear(linear);  // transposed: a copy, then the source goes
                if (move_weights) std::vector<float>().swap(weight);
                return emit(std::move(op));
              }
              return emit(plan::FullyConnectedOp{linear.in_features, linear.out_features,
                                                 move_weights ? std::move(weight) : weight,
                                                 BiasOrZeros(linear.bias, linear.out_features),
                                                 LowerEpilogue(linear.epilogue), plan::WeightPrecision::kF32, {}});
            },
            [&](const ir::SpikeRate&) -> Lowered { return emit(plan::SpikeRateOp{}); },
            [&](const ir::Voting& voting) -> Lowered { return emit(plan::VotingOp{voting.num_classes, voting.group_size}); },
            [&](const ir::HypergraphConv& hconv) -> Lowered {
              if (!hconv.op) return Status::Error("layer '" + layer.name + "': operator not built before lowering");
              return emit(LowerStaticGraphConv(*hconv.op, hconv.in_channels, hconv.out_channels, hconv.weight, hconv.bias,
                                          hconv.epilogue));
            },
            [&](const ir::GcnConv& gconv) -> Lowered {
              if (!gconv.op) return Status::Error("layer '" + layer.name + "': operator not built before lowering");
              return emit(LowerStaticGraphConv(*gconv.op, gconv.in_channels, gconv.out_channels, gconv.weight, gconv.bias,
                                          gconv.epilogue));
            },
            [&](const ir::Relu&) -> Lowered { return emit(plan::ActivationOp{plan::Activation::kRelu}); },
            [&](const ir::Sigmoid&) -> Lowered { return emit(plan::ActivationOp{plan::Activation::kSigmoid}); },
            [&](const ir::FeatureMaxPool& fpool) -> Lowered {
              return emit(plan::FeatureMaxPoolOp{in_shape.dims.back(), fpool.ratio});
            },
            [&](const ir::Concat&) -> Lowered {
              return emit(plan::ConcatOp{static_cast<uint32_t>(in_shape.elements() / in_shape.dims.back())});
            },
            [&](const std::monostate&) -> Lowered { return Status::Error("layer '" + layer.name + "' cannot be lowered"); },
            [&](const ir::DefinedLayer&) -> Lowered {
              return Status::Error("layer '" + layer.name + "': a defined op reached lowering (expand_defined_ops runs first)");
            },
        },
        layer.kind);
    if (!lowered.ok()) return lowered.status();
    if (!lowered->has_value()) {
      // [taxels, channels] is stored node-major already: flattening moves no data.
      value_of[layer.name] = step.operands[0];
      if (step.operands[0] >= plan.inputs.size()) plan.steps[step.operands[0] - plan.inputs.size()].name += "+" + layer.name;
      continue;
    }
    step.op = std::move(**lowered);
    value_of[layer.name] = plan.num_values();
    plan.steps.push_back(std::move(step));
  }
  plan.output = value_of.at(model.layers[analysis->output].name);
  if (plan.is_static) {
    if (plan.output < plan.inputs.size()) {
      return Status::Error("the model output '" + model.layers[analysis->output].name +
                           "' is a model input unchanged; expected at least one computing layer");
    }
    AssignBuffers(plan);
  }
  return plan;
}

}  // namespace taxel::compiler
