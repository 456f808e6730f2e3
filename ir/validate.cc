#include "ir/validate.h"

#include <cmath>
#include <algorithm>
#include <map>
#include <set>
#include <string>
#include <type_traits>

#include "ir/defined_op.h"
#include "ir/validation_messages.h"
#include "support/time_clocks.h"

namespace taxel::ir {
namespace {

using validation::Str;
using validation::Where;
using validation::ValidateSensor;

Status CheckTensor(const Where& where, const std::string& field, const Tensor& tensor,
                   const std::vector<int64_t>& expected_shape, bool required) {
  if (!tensor.present) {
    if (!required) return Status::Ok();
    return where.Field(field, "a tensor of shape " + ShapeToString(expected_shape), "none");
  }
  if (tensor.shape != expected_shape) {
    return where.Field(field, "shape " + ShapeToString(expected_shape),
                       ShapeToString(tensor.shape) + " (" + tensor.origin + ")");
  }
  return Status::Ok();
}

Status ValidateInput(const Input& input, const Sensor& sensor, bool is_static, const Where& where) {
  if (input.name.empty()) return where.Field("name", "a name for the input", "an empty name");
  if (!input.kind_specified) return where.Field("kind", "BINARY_SPIKES or REAL_VALUES", "none");
  if (is_static) {
    if (input.binary) {
      return where.Field("kind", "REAL_VALUES (a static model takes real-valued frames)", "BINARY_SPIKES");
    }
    if (input.time_bins != 0) {
      return where.Field("time_bins", "none (a static model takes one frame per sample)", Str(input.time_bins));
    }
    if (input.taxels == 0 && input.channels == 0) {
      if (input.features == 0 || input.features > kMaxFeatures) {
        return where.Field("features", "1.." + Str(kMaxFeatures) + " (or taxels and channels)", Str(input.features));
      }
      return Status::Ok();
    }
    if (input.features != 0) {
      return where.Field("features", "none for a per-taxel input (taxels, channels)", Str(input.features));
    }
  } else if (input.features != 0) {
    return where.Field("features", "none (a spiking model's input is per taxel, over time)", Str(input.features));
  }
  if (input.taxels != sensor.num_taxels) {
    return where.Field("taxels", Str(sensor.num_taxels) + " (sensor.num_taxels)", Str(input.taxels));
  }
  if (input.channels == 0 || input.channels > kMaxChannels) {
    return where.Field("channels", "1.." + Str(kMaxChannels), Str(input.channels));
  }
  const uint64_t step_values = uint64_t{input.taxels} * input.channels;
  if (step_values > kMaxStepValues) {
    return where.Field("taxels x channels", "at most " + Str(kMaxStepValues) + " values per time step",
                       Str(step_values) + " (" + Str(input.taxels) + " x " + Str(input.channels) + ")");
  }
  if (is_static) return Status::Ok();
  if (input.time_bins == 0 || input.time_bins > kMaxTimeBins) {
    return where.Field("time_bins", "1.." + Str(kMaxTimeBins), Str(input.time_bins));
  }
  if (step_values * input.time_bins > kMaxSampleValues) {
    return where.Field("taxels x channels x time_bins", "at most " + Str(kMaxSampleValues) + " values per sample",
                       Str(step_values * input.time_bins) + " (" + Str(step_values) + " x " + Str(input.time_bins) + ")");
  }
  return Status::Ok();
}

Status ValidateInputs(const Model& model, const std::string& file) {
  if (model.inputs.empty()) return Status::Error(file + ": field 'inputs': expected at least one input, found none");
  if (!model.is_static() && model.inputs.size() != 1) {
    return Status::Error(file + ": field 'inputs': expected one input for a spiking model, found " +
                         Str(model.inputs.size()));
  }
  if (model.inputs.size() > kMaxInputs) {
    return Status::Error(file + ": field 'inputs': expected at most " + Str(kMaxInputs) + ", found " +
                         Str(model.inputs.size()));
  }
  std::set<std::string> names;
  for (size_t i = 0; i < model.inputs.size(); ++i) {
    const Input& input = model.inputs[i];
    const std::string place = model.inputs.size() == 1 ? "input" : "inputs[" + Str(i) + "] '" + input.name + "'";
    TAXEL_RETURN_IF_ERROR(ValidateInput(input, model.sensor, model.is_static(), Where(file + ": " + place)));
    if (!names.insert(input.name).second) {
      return Where(file + ": " + place).Field("name", "a unique input name", "'" + input.name + "' used twice");
    }
    if (input.fields.size() > kMaxInputs) {
      return Where(file + ": " + place).Field("fields", "at most " + Str(kMaxInputs) + " data fields",
                                              Str(input.fields.size()));
    }
    std::set<std::string> fields;
    for (size_t f = 0; f < input.fields.size(); ++f) {
      if (input.fields[f].empty() || !fields.insert(input.fields[f]).second) {
        return Where(file + ": " + place).Field("fields[" + Str(f) + "]", "a non-empty field name used once",
                                                "'" + input.fields[f] + "'");
      }
    }
  }
  return Status::Ok();
}

ValueShape InputShape(const Input& input) {
  if (input.taxels == 0) return ValueShape{{input.features}, 0, input.binary};
  return ValueShape{{input.taxels, input.channels}, input.time_bins, input.binary};
}

// Orders the layers so that each comes after what it reads (Kahn's algorithm, ready layers in
// file order), and checks that every layer leads to the one output.
struct LayerOrder {
  std::vector<size_t> order;
  size_t output = 0;  // layer index
};
Expected<LayerOrder> OrderLayers(const Model& model, const std::string& file) {
  std::map<std::string, size_t> by_name;
  for (size_t i = 0; i < model.layers.size(); ++i) {
    const Layer& layer = model.layers[i];
    const Where where(file + ": layer " + Str(i));
    if (layer.name.empty()) return where.Field("name", "a layer name", "an empty name");
    if (model.FindInput(layer.name)) {
      return where.Field("name", "a name other than an input's", "'" + layer.name + "'");
    }
    if (!by_name.emplace(layer.name, i).second) {
      return where.Field("name", "a unique name", "'" + layer.name + "' used twice");
    }
  }
  if (model.layers.empty()) return Status::Error(file + ": field 'layers': expected at least one layer, found none");
  std::string input_names;
  for (const Input& input : model.inputs) input_names += (input_names.empty() ? "'" : ", '") + input.name + "'";
  std::vector<std::vector<size_t>> consumers(model.layers.size());
  std::vector<size_t> waiting(model.layers.size(), 0);
  std::map<std::string, size_t> input_uses;
  for (size_t i = 0; i < model.layers.size(); ++i) {
    const Layer& layer = model.layers[i];
    const Where where(file + ": layer '" + layer.name + "'");
    if (layer.inputs.empty() || layer.inputs.size() > kMaxLayerInputs) {
      return where.Field("inputs", "1.." + Str(kMaxLayerInputs) + " input names", Str(layer.inputs.size()));
    }
    if (layer.inputs.size() > 1 && !std::holds_alternative<Concat>(layer.kind)) {
      return where.Field("inputs", "one input (only concat takes several)", Str(layer.inputs.size()) + " inputs");
    }
    for (const std::string& in : layer.inputs) {
      if (model.FindInput(in)) {
        ++input_uses[in];
        continue;
      }
      auto it = by_name.find(in);
      if (it == by_name.end()) {
        return where.Field("input", "a model input (" + input_names + ") or a layer name",
                           "'" + in + "', which is neither (dangling input)");
      }
      if (it->second == i) {
        return where.Field("input", "a path back to a model input", "a cycle through '" + in + "' (it reads itself)");
      }
      consumers[it->second].push_back(i);
      ++waiting[i];
    }
  }
  LayerOrder result;
  std::vector<bool> done(model.layers.size(), false);
  // Ready layers are taken in file order, so that the order (and the plan) is stable.
  for (bool progress = true; progress;) {
    progress = false;
    for (size_t i = 0; i < model.layers.size(); ++i) {
      if (done[i] || waiting[i] != 0) continue;
      done[i] = true;
      progress = true;
      result.order.push_back(i);
      for (size_t c : consumers[i]) --waiting[c];
    }
  }
  for (size_t i = 0; i < model.layers.size(); ++i) {
    if (done[i]) continue;
    // Name an input that is itself stuck: it lies on the cycle (or leads to it).
    std::string through = model.layers[i].inputs[0];
    for (const std::string& in : model.layers[i].inputs) {
      auto it = by_name.find(in);
      if (it != by_name.end() && !done[it->second]) {
        through = in;
        break;
      }
    }
    return Status::Error(file + ": layer '" + model.layers[i].name +
                         "', field 'input': expected a path back to a model input, found "
                         "a cycle through '" + through + "'");
  }
  // The output: named, or the one layer nobody reads. Every other unread layer is a second output.
  std::vector<size_t> sinks;
  for (size_t i : result.order) if (consumers[i].empty()) sinks.push_back(i);
  if (!model.output.empty()) {
    auto it = by_name.find(model.output);
    if (it == by_name.end()) {
      return Status::Error(file + ": field 'output': expected a layer name, found '" + model.output + "'");
    }
    result.output = it->second;
  } else {
    result.output = sinks.back();
  }
  if (!consumers[result.output].empty()) {
    return Status::Error(file + ": field 'output': expected a layer no other layer reads, found '" +
                         model.layers[result.output].name + "', read by '" +
                         model.layers[consumers[result.output][0]].name + "'");
  }
  for (size_t i : sinks) {
    if (i != result.output) {
      return Status::Error(file + ": layer '" + model.layers[i].name +
                           "': expected every layer to lead to the output '" + model.layers[result.output].name +
                           "', found a second output (nothing reads this layer)");
    }
  }
  for (const Input& input : model.inputs) {
    if (!input_uses.count(input.name)) {
      return Status::Error(file + ": input '" + input.name + "': expected a layer to read it, found none");
    }
  }
  return result;
}

struct ShapeInference {
  const Where& where;
  const std::vector<ValueShape>& ins;
  const ValueShape& in;  // ins[0]
  const Model& model;

  // A layer's per-taxel output: bounded per time step and over the sample (time_steps 0: static).
  Status CheckPerTaxelWidth(const char* field, uint32_t channels, uint32_t time_steps) const {
    const uint64_t n = model.sensor.num_taxels;
    const uint64_t step_values = n * channels;
    if (step_values > kMaxStepValues) {
      return where.Field(field, "at most " + Str(kMaxStepValues) + " output values per time step or frame (taxels x channels)",
                         Str(step_values) + " (" + Str(n) + " x " + Str(channels) + ")");
    }
    if (step_values * time_steps > kMaxSampleValues) {
      return where.Field(field, "at most " + Str(kMaxSampleValues) +
                                    " output values per sample (taxels x channels x time steps)",
                         Str(step_values * time_steps) + " (" + Str(n) + " x " + Str(channels) + " x " +
                             Str(time_steps) + ")");
    }
    return Status::Ok();
  }

  // Per-taxel values: per time step in spiking models, per frame in static ones.
  Status NeedNodeMatrix(uint32_t channels, const char* field) const {
    if (model.is_static() && in.dims.size() != 2) {
      return where.Field("input", "per-taxel values [taxels, channels]", in.ToString());
    }
    if (!model.is_static() && (!in.has_time() || in.dims.size() != 2)) {
      return where.Field("input", "per-step values [taxels, channels] over time", in.ToString());
    }
    if (in.dims[1] != channels) {
      return where.Field(field, Str(in.dims[1]) + " (the input's channels)", Str(channels));
    }
    return Status::Ok();
  }

  Expected<ValueShape> operator()(const std::monostate&) const {
    std::string kinds = "temporal_max_pool, tag_conv, batch_norm, lif, linear, flatten, spike_rate, voting, "
                        "hypergraph_conv, gcn_conv, relu, sigmoid, feature_max_pool, concat";
    for (const std::string& kind : DefinedOpKinds()) kinds += ", " + kind;
    return where.Plain("expected a layer kind (" + kinds + "), found none");
  }
  // A defined op: its own rules and tensors, then its definition's rules (which name the same
  // scalar fields) and shape.
  Expected<ValueShape> operator()(const DefinedLayer& defined) const {
    const DefinedOp& op = defined.op();
    if (const std::optional<FieldProblem> problem = op.CheckFields()) {
      return where.Field(problem->field, problem->expected, problem->found);
    }
    const std::vector<TensorSpec> specs = op.tensor_specs();
    for (size_t i = 0; i < specs.size(); ++i) {
      const TensorSpec& spec = specs[i];
      const std::vector<Tensor>& tensors = op.tensors_of(spec.field);
      if (!spec.repeated) {
        TAXEL_RETURN_IF_ERROR(CheckTensor(where, spec.field, tensors.empty() ? Tensor{} : tensors[0], spec.shape,
                                          spec.required));
        continue;
      }
      if (tensors.size() != spec.count) {
        return where.Field(spec.field, Str(spec.count) + " tensors", Str(tensors.size()));
      }
      for (size_t t = 0; t < tensors.size(); ++t) {
        TAXEL_RETURN_IF_ERROR(CheckTensor(where, spec.field + "[" + Str(t) + "]", tensors[t], spec.shape, true));
      }
    }
    return std::visit(*this, op.Define(DefinitionTensors::kOwn));
  }
  Expected<ValueShape> operator()(const TemporalMaxPool& pool) const {
    if (!in.has_time()) return where.Field("input", "values over time", in.ToString());
    if (pool.window == 0) return where.Field("window", ">= 1", "0");
    if (pool.stride == 0) return where.Field("stride", ">= 1", "0");
    if (pool.window > in.time_steps) {
      return where.Field("window", "at most the " + Str(in.time_steps) + " input time steps",
                         Str(pool.window));
    }
    ValueShape out = in;
    out.time_steps = pool.output_steps(in.time_steps);
    return out;
  }
  Expected<ValueShape> operator()(const TagConv& conv) const {
    if (in.dims.size() == 2 && in.has_time() && in.dims[1] != conv.in_channels) {
      return where.Field("in_channels", Str(in.dims[1]) + " (the input's channels)",
                         Str(conv.in_channels));
    }
    TAXEL_RETURN_IF_ERROR(NeedNodeMatrix(conv.in_channels, "in_channels"));
    if (!conv.graph.empty() && !model.sensor.FindGraph(conv.graph)) {
      std::string known;
      for (const NamedGraph& g : model.sensor.graphs) known += (known.empty() ? "'" : ", '") + g.name + "'";
      return where.Field("graph", "one of the sensor's graphs (" + (known.empty() ? std::string("it names none") : known) + ")",
                         "'" + conv.graph + "'");
    }
    if (conv.k > kMaxHops) return where.Field("k", "0.." + Str(kMaxHops), Str(conv.k));
    if (conv.out_channels == 0 || conv.out_channels > kMaxChannels) {
      return where.Field("out_channels", "1.." + Str(kMaxChannels), Str(conv.out_channels));
    }
    TAXEL_RETURN_IF_ERROR(CheckPerTaxelWidth("out_channels", conv.out_channels, in.time_steps));
    const uint64_t hop_weights = uint64_t{conv.k + 1} * conv.in_channels * conv.out_channels;
    if (hop_weights > kMaxSampleValues) {
      return where.Field("hop_weights", "at most " + Str(kMaxSampleValues) + " weights in all ((K+1) x in x out)",
                         Str(hop_weights) + " (" + Str(conv.k + 1) + " x " + Str(conv.in_channels) + " x " +
                             Str(conv.out_channels) + ")");
    }
    if (!conv.normalization_specified) return where.Field("normalization", "SYMMETRIC or NONE", "none");
    if (conv.hop_weights.size() != conv.k + 1) {
      return where.Field("hop_weights", Str(conv.k + 1) + " tensors (K+1)",
                         Str(conv.hop_weights.size()));
    }
    const std::vector<int64_t> w_shape = {conv.out_channels, conv.in_channels};
    for (size_t h = 0; h < conv.hop_weights.size(); ++h) {
      TAXEL_RETURN_IF_ERROR(
          CheckTensor(where, "hop_weights[" + Str(h) + "]", conv.hop_weights[h], w_shape, true));
    }
    TAXEL_RETURN_IF_ERROR(CheckTensor(where, "bias", conv.bias, {conv.out_channels}, false));
    ValueShape out = in;
    out.dims[1] = conv.out_channels;
    out.binary = false;
    if (conv.fused_input_pool) {
      out.time_steps = conv.fused_input_pool->output_steps(in.time_steps);
    }
    return out;
  }
  Expected<ValueShape> operator()(const BatchNorm& bn) const {
    if (!in.has_time() || in.dims.empty()) {
      return where.Field("input", "values over time", in.ToString());
    }
    if (bn.channels != in.dims.back()) {
      return where.Field("channels", Str(in.dims.back()) + " (the input's last axis)", Str(bn.channels));
    }
    if (!(bn.eps > 0.f) || !std::isfinite(bn.eps)) return where.Field("eps", "a finite value > 0", Str(bn.eps));
    if (!(bn.alpha > 0.f) || !std::isfinite(bn.alpha)) return where.Field("alpha", "> 0", Str(bn.alpha));
    if (!(bn.v_th > 0.f) || !std::isfinite(bn.v_th)) return where.Field("v_th", "> 0", Str(bn.v_th));
    const std::vector<int64_t> shape = {bn.channels};
    TAXEL_RETURN_IF_ERROR(CheckTensor(where, "gamma", bn.gamma, shape, true));
    TAXEL_RETURN_IF_ERROR(CheckTensor(where, "beta", bn.beta, shape, true));
    TAXEL_RETURN_IF_ERROR(CheckTensor(where, "running_mean", bn.running_mean, shape, true));
    TAXEL_RETURN_IF_ERROR(CheckTensor(where, "running_var", bn.running_var, shape, true));
    for (size_t c = 0; c < bn.running_var.values.size(); ++c) {
      if (bn.running_var.values[c] < 0.f) {
        return where.Field("running_var[" + Str(c) + "]", ">= 0", Str(bn.running_var.values[c]));
      }
    }
    ValueShape out = in;
    out.binary = false;
    return out;
  }
  Expected<ValueShape> operator()(const Lif& lif) const {
    if (!in.has_time()) return where.Field("input", "values over time", in.ToString());
    if (!(lif.decay >= 0.f && lif.decay <= 1.f)) return where.Field("decay", "0..1", Str(lif.decay));
    if (!(lif.threshold > 0.f) || !std::isfinite(lif.threshold)) {
      return where.Field("threshold", "a finite value > 0", Str(lif.threshold));
    }
    if (lif.reset == LifReset::kUnspecified) return where.Field("reset", "TO_ZERO or SUBTRACT", "none");
    ValueShape out = in;
    out.binary = true;
    return out;
  }
  Expected<ValueShape> operator()(const Linear& linear) const {
    if (model.is_static() ? in.dims.size() != 1 : (!in.has_time() || in.dims.size() != 1)) {
      return where.Field("input", model.is_static() ? "a feature vector (flatten first)"
                                                    : "per-step feature vectors over time (flatten first)",
                         in.ToString());
    }
    if (linear.in_features != in.dims[0]) {
      return where.Field("in_features", Str(in.dims[0]) + " (the input's features)",
                         Str(linear.in_features));
    }
    if (linear.out_features == 0 || linear.out_features > kMaxFeatures) {
      return where.Field("out_features", "1.." + Str(kMaxFeatures), Str(linear.out_features));
    }
    const uint64_t weights = uint64_t{linear.in_features} * linear.out_features;
    if (weights > kMaxSampleValues) {
      return where.Field("in_features x out_features", "at most " + Str(kMaxSampleValues) + " weights",
                         Str(weights) + " (" + Str(linear.in_features) + " x " + Str(linear.out_features) + ")");
    }
    TAXEL_RETURN_IF_ERROR(CheckTensor(where, "weight", linear.weight,
                                      {linear.out_features, linear.in_features}, true));
    TAXEL_RETURN_IF_ERROR(CheckTensor(where, "bias", linear.bias, {linear.out_features}, false));
    TAXEL_RETURN_IF_ERROR(CheckEpilogue(linear.epilogue, linear.out_features));
    return ValueShape{{linear.out_features / linear.epilogue.pool_ratio}, in.time_steps, false};
  }
  Expected<ValueShape> operator()(const Flatten&) const {
    if (!model.is_static() && !in.has_time()) return where.Field("input", "values over time", in.ToString());
    const uint64_t n = in.elements();
    if (n > kMaxFeatures) return where.Field("input", "at most " + Str(kMaxFeatures) + " values", Str(n));
    return ValueShape{{static_cast<uint32_t>(n)}, in.time_steps, in.binary};
  }
  Expected<ValueShape> operator()(const SpikeRate&) const {
    if (!in.has_time() || in.dims.size() != 1) {
      return where.Field("input", "per-step feature vectors over time", in.ToString());
    }
    return ValueShape{in.dims, 0, false};
  }
  Expected<ValueShape> operator()(const Voting& voting) const {
    if (in.has_time() || in.dims.size() != 1) {
      return where.Field("input", "a rate vector (after spike_rate)", in.ToString());
    }
    if (voting.num_classes == 0) return where.Field("num_classes", ">= 1", "0");
    if (voting.group_size == 0) return where.Field("group_size", ">= 1", "0");
    const uint64_t need = uint64_t{voting.num_classes} * voting.group_size;
    if (need != in.dims[0]) {
      return where.Field("num_classes * group_size", Str(in.dims[0]) + " (the input's size)", Str(need));
    }
    return ValueShape{{voting.num_classes}, 0, false};
  }

  // [taxels, in_channels] -> [taxels, out_channels] for a static graph conv.
  Expected<ValueShape> GraphConvShape(uint32_t in_channels, uint32_t out_channels, const Tensor& weight,
                                      const Tensor& bias, const Epilogue& epilogue) const {
    const uint32_t n = model.sensor.num_taxels;
    if (in.dims.size() != 2 || in.dims[0] != n || model.is_static() == in.has_time()) {
      return where.Field("input", "per-taxel features [" + Str(n) + ", channels]" + (model.is_static() ? "" : " over time"),
                         in.ToString());
    }
    if (in.dims[1] != in_channels) {
      return where.Field("in_channels", Str(in.dims[1]) + " (the input's channels)", Str(in_channels));
    }
    if (out_channels == 0 || out_channels > kMaxChannels) {
      return where.Field("out_channels", "1.." + Str(kMaxChannels), Str(out_channels));
    }
    TAXEL_RETURN_IF_ERROR(CheckPerTaxelWidth("out_channels", out_channels, in.time_steps));
    TAXEL_RETURN_IF_ERROR(CheckTensor(where, "weight", weight, {out_channels, in_channels}, true));
    TAXEL_RETURN_IF_ERROR(CheckTensor(where, "bias", bias, {out_channels}, false));
    TAXEL_RETURN_IF_ERROR(CheckEpilogue(epilogue, out_channels));
    return ValueShape{{n, out_channels / epilogue.pool_ratio}, in.time_steps, false};
  }
  Status CheckEpilogue(const Epilogue& epilogue, uint32_t channels) const {
    if (epilogue.pool_ratio == 0 || channels % epilogue.pool_ratio != 0) {
      return where.Field("fused pool ratio", "a divisor of " + Str(channels), Str(epilogue.pool_ratio));
    }
    return Status::Ok();
  }
  Expected<ValueShape> operator()(const HypergraphConv& conv) const {
    if (model.sensor.FindHypergraph(conv.hypergraph) == nullptr) {
      std::string known;
      for (const Hypergraph& h : model.sensor.hypergraphs) known += (known.empty() ? "" : ", ") + h.name;
      return where.Field("hypergraph", "one of the sensor's hypergraphs (" + (known.empty() ? "none" : known) + ")",
                         "'" + conv.hypergraph + "'");
    }
    if (conv.normalization == HypergraphNormalization::kUnspecified) {
      return where.Field("normalization", "SYMMETRIC or PYG", "none");
    }
    return GraphConvShape(conv.in_channels, conv.out_channels, conv.weight, conv.bias, conv.epilogue);
  }
  Expected<ValueShape> operator()(const GcnConv& conv) const {
    return GraphConvShape(conv.in_channels, conv.out_channels, conv.weight, conv.bias, conv.epilogue);
  }
  Expected<ValueShape> operator()(const Relu&) const { return ValueShape{in.dims, 0, in.binary}; }
  Expected<ValueShape> operator()(const Sigmoid&) const { return ValueShape{in.dims, 0, false}; }
  Expected<ValueShape> operator()(const FeatureMaxPool& pool) const {
    if (pool.ratio == 0) return where.Field("ratio", ">= 1", "0");
    if (in.dims.empty() || in.dims.back() % pool.ratio != 0) {
      return where.Field("ratio", "a divisor of the last axis of " + in.ToString(), Str(pool.ratio));
    }
    ValueShape out{in.dims, 0, in.binary};
    out.dims.back() /= pool.ratio;
    return out;
  }
  Expected<ValueShape> operator()(const Concat&) const {
    // Joined along the last axis: every input has the same leading axes (and, in spiking models,
    // the same time steps: SpikingClock). Spikes joined are spikes.
    bool binary = in.has_time();
    for (const ValueShape& s : ins) binary = binary && s.binary;
    ValueShape out{in.dims, in.time_steps, binary};
    uint64_t last = 0;
    for (size_t i = 0; i < ins.size(); ++i) {
      const ValueShape& s = ins[i];
      const bool same_lead = s.dims.size() == in.dims.size() &&
                             std::equal(s.dims.begin(), s.dims.end() - 1, in.dims.begin());
      if (!same_lead) {
        return where.Field("inputs[" + Str(i) + "]",
                           "the leading axes of inputs[0] " + in.ToString() + " (concat joins the last axis)",
                           s.ToString());
      }
      last += s.dims.back();
    }
    if (last > kMaxFeatures) return where.Field("inputs", "at most " + Str(kMaxFeatures) + " joined values", Str(last));
    out.dims.back() = static_cast<uint32_t>(last);
    if (out.elements() > kMaxStepValues || out.elements() * std::max(out.time_steps, 1u) > kMaxSampleValues) {
      return where.Field("inputs", "at most " + Str(kMaxStepValues) + " joined values per time step and " +
                                       Str(kMaxSampleValues) + " per sample",
                         out.ToString());
    }
    return out;
  }
};

// A spiking layer's clock, and the rules that keep branches joinable: only voting reads a
// readout's rates (values without time), and a concat joins values of one clock.
// The stream runs a step when its operands have all arrived, and the trainer joins rows of equal
// time steps.
Expected<uint32_t> SpikingClock(const Layer& layer, const std::vector<ValueShape>& ins,
                                const std::map<std::string, uint32_t>& clock_of, TimeClocks& clocks,
                                const Where& where) {
  const bool voting = std::holds_alternative<Voting>(layer.kind);
  for (size_t i = 0; i < ins.size(); ++i) {
    if (!voting && !ins[i].has_time()) {
      return where.Field(ins.size() > 1 ? "inputs[" + Str(i) + "]" : "input",
                         "values over time (a spiking value; only voting reads a readout's rates)",
                         "'" + layer.inputs[i] + "', " + ins[i].ToString() + " without time");
    }
  }
  const uint32_t clock = clock_of.at(layer.inputs[0]);
  for (size_t i = 1; i < ins.size(); ++i) {
    const uint32_t other = clock_of.at(layer.inputs[i]);
    if (other != clock) {
      return where.Field("inputs[" + Str(i) + "]",
                         "values arriving in the time bins of inputs[0] '" + layer.inputs[0] + "' (" +
                             clocks.Describe(clock) + ")",
                         "'" + layer.inputs[i] + "', with " + clocks.Describe(other));
    }
  }
  if (const auto* pool = std::get_if<TemporalMaxPool>(&layer.kind)) {
    return clocks.Pooled(clock, pool->window, pool->stride);
  }
  if (const auto* conv = std::get_if<TagConv>(&layer.kind); conv && conv->fused_input_pool) {
    return clocks.Pooled(clock, conv->fused_input_pool->window, conv->fused_input_pool->stride);
  }
  return clock;
}

bool ReadsSensorGraph(const LayerKind& kind) {
  if (const auto* defined = std::get_if<DefinedLayer>(&kind)) return ReadsSensorGraph(defined->op().Define(DefinitionTensors::kNone));
  const auto* conv = std::get_if<TagConv>(&kind);
  return (conv && conv->graph.empty()) || std::holds_alternative<GcnConv>(kind);
}

}  // namespace

Expected<ModelAnalysis> ValidateModel(const Model& model) {
  const std::string file = model.source_path.empty() ? "<model>" : model.source_path;
  bool graph_needed = false;  // the sensor's own graph
  for (const Layer& layer : model.layers) graph_needed = graph_needed || ReadsSensorGraph(layer.kind);
  TAXEL_RETURN_IF_ERROR(ValidateSensor(model.sensor, Where(file + ": sensor"), graph_needed));
  TAXEL_RETURN_IF_ERROR(ValidateInputs(model, file));

  ModelAnalysis analysis;
  for (const Input& input : model.inputs) analysis.input_shapes.push_back(InputShape(input));
  analysis.input_shape = analysis.input_shapes[0];
  TAXEL_ASSIGN_OR_RETURN(LayerOrder order, OrderLayers(model, file));
  analysis.order = order.order;
  analysis.output = order.output;
  analysis.shapes.resize(model.layers.size());
  std::map<std::string, const ValueShape*> shape_of;
  for (size_t i = 0; i < model.inputs.size(); ++i) shape_of[model.inputs[i].name] = &analysis.input_shapes[i];
  TimeClocks clocks;
  std::map<std::string, uint32_t> clock_of;  // spiking models: by input and layer name
  for (const Input& input : model.inputs) clock_of[input.name] = TimeClocks::kEveryBin;
  for (size_t index : analysis.order) {
    const Layer& layer = model.layers[index];
    const Where where(file + ": layer '" + layer.name + "' (" + LayerKindName(layer.kind) + ")");
    if (model.is_static() && IsSpikingOnly(layer.kind)) {
      return where.Plain("expected a layer a static model runs (execution: STATIC takes one frame per "
                         "sample), found a spiking-model layer");
    }
    if (!model.is_static() && IsStaticOnly(layer.kind)) {
      return where.Plain("expected a layer a spiking model runs, found a static-model layer "
                         "(set execution: STATIC, with inputs that have no time_bins)");
    }
    // Voting's scores have a rate vector's shape; only a spike_rate's output is one (the plan
    // checker refuses voting after voting too).
    if (std::holds_alternative<Voting>(layer.kind) && !model.FindInput(layer.inputs[0])) {
      const Layer* previous = nullptr;
      for (const Layer& l : model.layers) if (l.name == layer.inputs[0]) previous = &l;
      if (previous && std::holds_alternative<Voting>(previous->kind)) {
        return where.Field("input", "a rate vector (after spike_rate)",
                           "the scores of voting layer '" + previous->name + "'");
      }
    }
    std::vector<ValueShape> ins;
    for (const std::string& in : layer.inputs) ins.push_back(*shape_of.at(in));
    auto shape = std::visit(ShapeInference{where, ins, ins[0], model}, layer.kind);
    if (!shape.ok()) return shape.status();
    analysis.shapes[index] = std::move(shape).value();
    shape_of[layer.name] = &analysis.shapes[index];
    if (!model.is_static()) {
      TAXEL_ASSIGN_OR_RETURN(clock_of[layer.name], SpikingClock(layer, ins, clock_of, clocks, where));
    }
  }
  const Layer& last = model.layers[analysis.output];
  const ValueShape& out = analysis.shapes[analysis.output];
  if (!model.is_static() && (out.has_time() || out.dims.size() != 1)) {
    return Status::Error(file + ": layer '" + last.name +
                         "': expected the model to end in a readout (spike_rate or voting) giving "
                         "one score per class, found " + out.ToString());
  }
  if (model.is_static() && out.dims.size() != 1) {
    return Status::Error(file + ": layer '" + last.name +
                         "': expected the model output to be a vector of scores (flatten first), found " +
                         out.ToString());
  }
  if (model.num_classes != 0 && out.dims[0] != model.num_classes) {
    return Status::Error(file + ": field 'num_classes': expected " + Str(out.dims[0]) +
                         " (the output's size), found " + Str(model.num_classes));
  }
  return analysis;
}

}  // namespace taxel::ir
