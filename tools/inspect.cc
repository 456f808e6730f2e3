#include "tools/inspect.h"

#include <cstdio>
#include <filesystem>
#include <map>

#include "ir/defined_op.h"
#include "ir/model_import.h"
#include "plan/plan.h"
#include "support/overloaded.h"
#include "tools/load_executor.h"
#include "train/init.h"

namespace taxel::tools {
namespace {

uint64_t TensorSize(const ir::Tensor& t) { return t.present ? t.values.size() : 0; }

LayerFacts DescribeLayer(const ir::Model& model, const ir::Layer& layer, const ir::ValueShape& in,
                         const ir::ValueShape& out) {
  LayerFacts f{layer.name, ir::LayerKindName(layer.kind), out.ToString(), 0, 0, std::max(out.time_steps, in.time_steps)};
  const double width_in = static_cast<double>(in.elements()), width_out = static_cast<double>(out.elements());
  auto graph_edges = [&] {
    const auto* e = std::get_if<ir::EdgeList>(&model.sensor.graph);
    return e ? static_cast<double>(e->source.size()) : 0.0;
  };
  std::visit(
      Overloaded{
          [&](const ir::TagConv& conv) {
            for (const ir::Tensor& w : conv.hop_weights) f.parameters += TensorSize(w);
            f.parameters += TensorSize(conv.bias);
            f.ops_per_step = model.sensor.num_taxels * (conv.k + 1.0) * conv.in_channels * conv.out_channels +
                             conv.k * graph_edges() * conv.in_channels;
            f.steps = out.time_steps;
          },
          [&](const ir::Linear& linear) {
            f.parameters = TensorSize(linear.weight) + TensorSize(linear.bias);
            f.ops_per_step = static_cast<double>(linear.in_features) * linear.out_features;
          },
          [&](const ir::BatchNorm& bn) {
            f.parameters = TensorSize(bn.gamma) + TensorSize(bn.beta) + TensorSize(bn.running_mean) +
                           TensorSize(bn.running_var);
            f.ops_per_step = 2 * width_out;
          },
          [&](const ir::Lif&) { f.ops_per_step = 3 * width_out; },
          [&](const ir::TemporalMaxPool& pool) {
            f.ops_per_step = static_cast<double>(pool.window) * width_out;
            f.steps = out.time_steps;
          },
          [&](const ir::SpikeRate&) { f.ops_per_step = width_in; },
          [&](const ir::HypergraphConv& h) {
            // X Theta^T, plus the factored propagation of min(in, out) channels (two incidence products).
            f.parameters = TensorSize(h.weight) + TensorSize(h.bias);
            uint64_t incidence = 0;
            if (const ir::Hypergraph* g = model.sensor.FindHypergraph(h.hypergraph)) {
              std::map<std::string, size_t> patch_size;
              for (const ir::Patch& patch : model.sensor.patches) patch_size[patch.name] = patch.taxels.size();
              if (g->hyperedge_per_patch) incidence += model.sensor.num_taxels;
              for (const ir::Hyperedge& e : g->hyperedges) {
                incidence += e.taxels.size();
                for (const std::string& p : e.patches) incidence += patch_size[p];
              }
            }
            f.ops_per_step = static_cast<double>(model.sensor.num_taxels) * h.in_channels * h.out_channels +
                             2.0 * incidence * std::min(h.in_channels, h.out_channels);
            f.steps = 1;
          },
          [&](const ir::GcnConv& g) {
            f.parameters = TensorSize(g.weight) + TensorSize(g.bias);
            const double edges = model.sensor.num_taxels + graph_edges();  // with the self-loops
            f.ops_per_step = static_cast<double>(model.sensor.num_taxels) * g.in_channels * g.out_channels +
                             edges * std::min(g.in_channels, g.out_channels);
            f.steps = 1;
          },
          // A defined op costs what its definition does.
          [&](const ir::DefinedLayer& defined) {
            const ir::Layer definition{layer.name, layer.inputs, defined.op().Define(ir::DefinitionTensors::kOwn)};
            const auto kind = f.kind;
            f = DescribeLayer(model, definition, in, out);
            f.kind = kind;
          },
          // No parameters and no arithmetic worth counting.
          [](const std::monostate&) {},
          [](const ir::Flatten&) {},
          [](const ir::Voting&) {},
          [](const ir::Relu&) {},
          [](const ir::Sigmoid&) {},
          [](const ir::FeatureMaxPool&) {},
          [](const ir::Concat&) {},
      },
      layer.kind);
  if (model.is_static()) f.steps = 1;  // one frame per sample
  return f;
}

// Bytes of what a step stores: its weights in their precision, biases, scales and tables in f32.
uint64_t OpParameterBytes(const plan::Op& op) {
  struct Counter {
    uint64_t operator()(const plan::GraphConvOp& c) const {
      return c.propagation.value.size() + c.hop_weights.size() + c.hop_columns.size() + c.bias.size() + c.event_columns.size();
    }
    uint64_t operator()(const plan::ChannelAffineOp& a) const { return a.scale.size() + a.shift.size(); }
    uint64_t operator()(const plan::LinearOp& l) const {
      return Matrix(l.precision, l.in_features, l.out_features) + 4 * (l.bias.size() + l.low.scale.size());
    }
    uint64_t operator()(const plan::TemporalMaxPoolOp&) const { return 0; }
    uint64_t operator()(const plan::LifOp&) const { return 0; }
    uint64_t operator()(const plan::SpikeRateOp&) const { return 0; }
    uint64_t operator()(const plan::VotingOp&) const { return 0; }
    uint64_t operator()(const plan::StaticGraphConvOp& c) const {
      return c.left.value.size() + c.right.value.size() + c.g.value.size() + c.dense_g.size() + c.weight.size() +
             c.bias.size();
    }
    uint64_t operator()(const plan::FullyConnectedOp& f) const {
      return Matrix(f.precision, f.in_features, f.out_features) + 4 * (f.bias.size() + f.low.scale.size());
    }
    uint64_t operator()(const plan::ActivationOp&) const { return 0; }
    uint64_t operator()(const plan::FeatureMaxPoolOp&) const { return 0; }
    uint64_t operator()(const plan::ConcatOp&) const { return 0; }
    static uint64_t Matrix(plan::WeightPrecision p, uint32_t in, uint32_t out) {
      return uint64_t{in} * out * plan::WeightBytes(p);
    }
  };
  // Every case above but the two weight matrices counts floats.
  const uint64_t counted = std::visit(Counter{}, op);
  const bool in_bytes = std::holds_alternative<plan::LinearOp>(op) || std::holds_alternative<plan::FullyConnectedOp>(op);
  return in_bytes ? counted : 4 * counted;
}

std::string OpDetail(const plan::Op& op) {
  auto epilogue = [](const plan::Epilogue& e) {
    std::string s;
    if (e.activation == plan::Activation::kRelu) s += " +relu";
    if (e.activation == plan::Activation::kSigmoid) s += " +sigmoid";
    if (e.pool_ratio > 1) s += " +pool" + std::to_string(e.pool_ratio);
    return s;
  };
  return std::visit(
      Overloaded{
          [](const plan::GraphConvOp& c) {
            std::string s = std::string(plan::ConvStrategyName(c.strategy)) + ", K=" + std::to_string(c.hops);
            if (c.pool_window > 1 || c.pool_stride > 1) {
              s += ", pool " + std::to_string(c.pool_window) + "/" + std::to_string(c.pool_stride);
            }
            return s;
          },
          [&](const plan::StaticGraphConvOp& c) {
            return std::string(plan::PropagationFormName(c.form)) + " (" + std::to_string(c.operator_entries()) +
                   " nz), " + (c.theta_first ? "Theta first" : "Theta after") + epilogue(c.epilogue);
          },
          [&](const plan::FullyConnectedOp& f) {
            return std::string(f.precision == plan::WeightPrecision::kF32 ? "GEMM" : "rows")+ ", " +
                   plan::WeightPrecisionName(f.precision) + " weights" + epilogue(f.epilogue);
          },
          [](const plan::LifOp& l) {
            char buf[64];
            std::snprintf(buf, sizeof buf, "decay %g, threshold %g", l.decay, l.threshold);
            return std::string(buf);
          },
          // The op's name says it all.
          [](const plan::TemporalMaxPoolOp&) { return std::string(); },
          [](const plan::ChannelAffineOp&) { return std::string(); },
          [](const plan::LinearOp& l) { return std::string(plan::WeightPrecisionName(l.precision)) + " weights"; },
          [](const plan::SpikeRateOp&) { return std::string(); },
          [](const plan::VotingOp&) { return std::string(); },
          [](const plan::ActivationOp&) { return std::string(); },
          [](const plan::FeatureMaxPoolOp&) { return std::string(); },
          [](const plan::ConcatOp&) { return std::string(); },
      },
      op);
}

// The first weights file an architecture-only import named that does not exist, or empty. A
// tensor's origin is "file:key", the file relative to the model's folder.
std::string MissingWeightsFile(const ir::Model& model, const std::string& model_path) {
  std::string missing;
  const auto check = [&](const ir::Tensor& t) {
    const size_t colon = t.origin.rfind(':');
    if (!missing.empty() || colon == std::string::npos) return;
    std::filesystem::path file = t.origin.substr(0, colon);
    if (file.is_relative()) file = std::filesystem::path(model_path).parent_path() / file;
    std::error_code ec;
    if (!std::filesystem::exists(file, ec)) missing = file.string();
  };
  for (const ir::Layer& layer : model.layers) ir::ForEachTensor(layer.kind, check);
  return missing;
}

}  // namespace

Expected<ModelReport> AnalyzeModelFile(const std::string& path) {
  auto model = ir::ImportModelFile(path);
  std::string weights_not_read;
  // A model's layers, shapes and costs do not need its weights: when a weights file it names is not
  // there (not made yet, or elsewhere), describe the architecture, with tensors of the declared
  // shapes. A weights file that is there but wrong stays an error.
  if (!model.ok()) {
    auto architecture = ir::ImportModelFile(path, ir::ImportOptions{"", true});
    if (!architecture.ok()) return model.status();
    const std::string missing = MissingWeightsFile(*architecture, path);
    if (missing.empty()) return model.status();
    TAXEL_RETURN_IF_ERROR(train::CheckInitializable(*architecture, path));
    weights_not_read = missing + " does not exist";
    train::InitializeParameters(*architecture, 0);
    model = std::move(architecture);
  }
  auto analysis = ir::ValidateModel(*model);
  if (!analysis.ok()) return analysis.status();
  ModelReport report{std::move(model).value(), std::move(analysis).value(), {}, 0, 0, 0, weights_not_read};
  std::map<std::string, ir::ValueShape> shape_of;
  for (size_t i = 0; i < report.model.inputs.size(); ++i) {
    shape_of[report.model.inputs[i].name] = report.analysis.input_shapes[i];
  }
  for (size_t index : report.analysis.order) {
    const ir::Layer& layer = report.model.layers[index];
    report.layers.push_back(DescribeLayer(report.model, layer, shape_of[layer.inputs[0]], report.analysis.shapes[index]));
    shape_of[layer.name] = report.analysis.shapes[index];
    report.parameters += report.layers.back().parameters;
    report.ops += report.layers.back().ops_per_step * report.layers.back().steps;
  }
  if (const auto* e = std::get_if<ir::EdgeList>(&report.model.sensor.graph)) report.edges = e->source.size();
  return report;
}

nlohmann::json ModelReportJson(const std::string& path, const ModelReport& r) {
  nlohmann::json j = {{"file", path}, {"name", r.model.name}, {"ir_version", r.model.ir_version},
                      {"producer", r.model.producer}, {"taxels", r.model.sensor.num_taxels},
                      {"directed_edges", r.edges}, {"input", r.analysis.input_shape.ToString()},
                      {"execution", r.model.is_static() ? "static" : "spiking"},
                      {"parameters", r.parameters}, {"parameter_bytes", r.parameters * 4},
                      {"dense_ops_per_sample", r.ops}, {"weights_read", r.weights_not_read.empty()}};
  if (!r.weights_not_read.empty()) j["weights_not_read"] = r.weights_not_read;
  for (size_t i = 0; i < r.model.inputs.size(); ++i) {
    j["inputs"].push_back({{"name", r.model.inputs[i].name}, {"shape", r.analysis.input_shapes[i].ToString()}});
  }
  for (const LayerFacts& f : r.layers) {
    j["layers"].push_back({{"name", f.name}, {"kind", f.kind}, {"output", f.shape},
                           {"parameters", f.parameters}, {"dense_ops_per_step", f.ops_per_step}});
  }
  return j;
}

Expected<PlanReport> AnalyzePlanFile(const std::string& path) {
  auto loaded = executor::Executor::Load(path);  // reads and checks the plan
  if (!loaded.ok()) return loaded.status();
  PlanReport report{std::move(loaded).value(), nlohmann::json::array(), 0, 0, {}};
  const plan::Plan& plan = report.exec.plan();
  for (const plan::Step& step : plan.steps) {
    report.parameter_bytes += OpParameterBytes(step.op);
    // Time steps in (of the first operand: a join's operands share them, CheckPlan) and computed.
    uint64_t steps_in = 1, runs = 1;
    if (!plan.is_static) {
      const int64_t producer = plan.StepOf(step.operands[0]);
      steps_in = producer < 0 ? plan.inputs[step.operands[0]].time_bins
                              : plan.steps[static_cast<size_t>(producer)].time_steps_out;
      runs = step.time_steps_out > 0 ? step.time_steps_out : steps_in;
    }
    const uint64_t steps_out = plan.is_static ? 1 : std::max<uint64_t>(step.time_steps_out, 1);
    const BytesPerSample moved{OpParameterBytes(step.op) * runs, uint64_t{step.in_width} * 4 * std::max<uint64_t>(steps_in, 1),
                               uint64_t{step.out_width} * 4 * steps_out};
    report.bytes_per_sample.weights += moved.weights;
    report.bytes_per_sample.activations_read += moved.activations_read;
    report.bytes_per_sample.activations_written += moved.activations_written;
    // What the step reads, by name: a model input or an earlier step.
    nlohmann::json reads = nlohmann::json::array();
    for (uint32_t v : step.operands) {
      const int64_t producer = plan.StepOf(v);
      reads.push_back(producer < 0 ? plan.inputs[v].name : plan.steps[static_cast<size_t>(producer)].name);
    }
    report.steps.push_back({{"name", step.name}, {"op", plan::OpName(step.op)}, {"detail", OpDetail(step.op)},
                            {"in_width", step.in_width}, {"out_width", step.out_width},
                            {"time_steps", step.time_steps_out}, {"parameter_bytes", OpParameterBytes(step.op)},
                            {"reads", reads},
                            {"bytes_per_sample", {{"weights", moved.weights},
                                                  {"activations_read", moved.activations_read},
                                                  {"activations_written", moved.activations_written}}}});
    if (const auto* l = std::get_if<plan::LinearOp>(&step.op)) {
      report.steps.back()["precision"] = plan::WeightPrecisionName(l->precision);
    } else if (const auto* f = std::get_if<plan::FullyConnectedOp>(&step.op)) {
      report.steps.back()["precision"] = plan::WeightPrecisionName(f->precision);
    }
  }
  if (plan.is_static) {
    auto session = report.exec.NewStaticSession(1);
    if (session.ok()) report.state_bytes = session->state_bytes();
  } else {
    report.state_bytes = report.exec.NewStream().state_bytes();
  }
  return report;
}

nlohmann::json PlanReportJson(const std::string& path, const PlanReport& r) {
  const plan::Plan& plan = r.exec.plan();
  nlohmann::json inputs = nlohmann::json::array();
  for (const plan::InputSpec& in : plan.inputs) {
    inputs.push_back({{"name", in.name}, {"taxels", in.taxels}, {"channels", in.channels},
                      {"time_bins", in.time_bins}, {"features", in.features}, {"binary", in.binary}});
  }
  return {{"file", path}, {"version", plan.version}, {"model", plan.model_name}, {"producer", plan.producer},
          {"execution", plan.is_static ? "static" : "spiking"}, {"inputs", inputs},
          {"outputs", plan.num_outputs()}, {"steps", r.steps}, {"parameter_bytes", r.parameter_bytes},
          {"stream_state_bytes", r.state_bytes},
          {"bytes_per_sample", {{"weights", r.bytes_per_sample.weights},
                                {"activations_read", r.bytes_per_sample.activations_read},
                                {"activations_written", r.bytes_per_sample.activations_written}}}};
}

Expected<nlohmann::json> InspectJson(const std::string& path) {
  if (IsPlanFile(path)) {
    auto report = AnalyzePlanFile(path);
    if (!report.ok()) return report.status();
    return PlanReportJson(path, *report);
  }
  auto report = AnalyzeModelFile(path);
  if (!report.ok()) return report.status();
  return ModelReportJson(path, *report);
}

}  // namespace taxel::tools
