#include "ir/validate.h"

#include <cmath>
#include <map>
#include <set>
#include <string>
#include <type_traits>

namespace taxel::ir {
namespace {

template <class T, std::enable_if_t<std::is_integral_v<T>, int> = 0>
std::string Str(T v) {
  return std::to_string(v);
}
std::string Str(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// Builds "field 'x': expected E, found F" errors for one place of the model.
class Where {
 public:
  explicit Where(std::string place) : place_(std::move(place)) {}
  Status Field(const std::string& field, const std::string& expected,
               const std::string& found) const {
    return Status::Error(place_ + ", field '" + field + "': expected " + expected + ", found " +
                         found);
  }
  Status Plain(const std::string& message) const { return Status::Error(place_ + ": " + message); }

 private:
  std::string place_;
};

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

Status ValidateGraph(const Sensor& sensor, const Where& where) {
  const uint32_t n = sensor.num_taxels;
  if (std::holds_alternative<std::monostate>(sensor.graph)) {
    return where.Field("graph", "one of edges, knn or mst", "none");
  }
  if (const auto* edges = std::get_if<EdgeList>(&sensor.graph)) {
    if (edges->source.size() != edges->target.size()) {
      return where.Field("edges", "as many targets as sources (" + Str(edges->source.size()) + ")",
                         Str(edges->target.size()) + " targets");
    }
    for (size_t e = 0; e < edges->source.size(); ++e) {
      for (auto [name, v] : {std::pair{"source", edges->source[e]}, {"target", edges->target[e]}}) {
        if (v >= n) {
          return where.Field(std::string("edges.") + name + "[" + Str(e) + "]",
                             "a taxel index below " + Str(n), Str(v));
        }
      }
    }
    return Status::Ok();
  }
  if (sensor.positions.empty()) {
    return where.Field("positions", "taxel positions for a knn or mst graph rule", "none");
  }
  if (const auto* knn = std::get_if<KnnRule>(&sensor.graph)) {
    if (knn->k == 0 || knn->k >= n) {
      return where.Field("knn.k", "1.." + Str(n - 1), Str(knn->k));
    }
  }
  if (const auto* mst = std::get_if<MstRule>(&sensor.graph)) {
    if (mst->root >= n) return where.Field("mst.root", "a taxel index below " + Str(n), Str(mst->root));
    if (!(mst->radius >= 0.0) || !std::isfinite(mst->radius)) {
      return where.Field("mst.radius", "a finite distance >= 0", Str(mst->radius));
    }
  }
  return Status::Ok();
}

Status ValidateSensor(const Sensor& sensor, const Where& where) {
  if (sensor.num_taxels == 0 || sensor.num_taxels > kMaxTaxels) {
    return where.Field("num_taxels", "1.." + Str(kMaxTaxels), Str(sensor.num_taxels));
  }
  if (!sensor.positions.empty() && sensor.positions.size() != sensor.num_taxels) {
    return where.Field("positions", Str(sensor.num_taxels) + " positions (one per taxel)",
                       Str(sensor.positions.size()));
  }
  if (sensor.position_dims < 0) {
    return where.Field("positions", "z on every taxel (3-D) or on none (2-D)", "a mix");
  }
  for (size_t i = 0; i < sensor.positions.size(); ++i) {
    for (double c : sensor.positions[i]) {
      // Bounded so that distances between taxels (squares of differences) stay finite.
      if (!std::isfinite(c) || std::fabs(c) > kMaxCoordinate) {
        return where.Field("positions[" + Str(i) + "]", "finite coordinates within +-1e15",
                           std::isfinite(c) ? Str(c) : "a non-finite value");
      }
    }
  }
  return ValidateGraph(sensor, where);
}

Status ValidateInput(const Input& input, const Sensor& sensor, const Where& where) {
  if (input.name.empty()) return where.Field("name", "a name for the input", "an empty name");
  if (input.taxels != sensor.num_taxels) {
    return where.Field("taxels", Str(sensor.num_taxels) + " (sensor.num_taxels)", Str(input.taxels));
  }
  if (input.channels == 0 || input.channels > kMaxChannels) {
    return where.Field("channels", "1.." + Str(kMaxChannels), Str(input.channels));
  }
  if (input.time_bins == 0 || input.time_bins > kMaxTimeBins) {
    return where.Field("time_bins", "1.." + Str(kMaxTimeBins), Str(input.time_bins));
  }
  if (!input.kind_specified) return where.Field("kind", "BINARY_SPIKES or REAL_VALUES", "none");
  return Status::Ok();
}

// Orders the layers from the input to the output and checks the graph is a single chain.
Expected<std::vector<size_t>> OrderLayers(const Model& model, const std::string& file) {
  std::map<std::string, size_t> by_name;
  for (size_t i = 0; i < model.layers.size(); ++i) {
    const Layer& layer = model.layers[i];
    const Where where(file + ": layer " + Str(i));
    if (layer.name.empty()) return where.Field("name", "a layer name", "an empty name");
    if (layer.name == model.input.name) {
      return where.Field("name", "a name other than the input's", "'" + layer.name + "'");
    }
    if (!by_name.emplace(layer.name, i).second) {
      return where.Field("name", "a unique name", "'" + layer.name + "' used twice");
    }
  }
  std::map<std::string, std::vector<size_t>> consumers;
  for (size_t i = 0; i < model.layers.size(); ++i) {
    const Layer& layer = model.layers[i];
    const Where where(file + ": layer '" + layer.name + "'");
    if (layer.input != model.input.name && !by_name.count(layer.input)) {
      return where.Field("input", "the model input '" + model.input.name + "' or a layer name",
                         "'" + layer.input + "', which is neither (dangling input)");
    }
    consumers[layer.input].push_back(i);
  }
  // A cycle never reaches the input: walk each layer's inputs back, bounded by the layer count.
  for (size_t i = 0; i < model.layers.size(); ++i) {
    std::string at = model.layers[i].name;
    for (size_t steps = 0; at != model.input.name; ++steps) {
      if (steps > model.layers.size()) {
        return Status::Error(file + ": layer '" + model.layers[i].name +
                             "', field 'input': expected a path back to the model input, found "
                             "a cycle through '" + at + "'");
      }
      at = model.layers[by_name[at]].input;
    }
  }
  std::vector<size_t> order;
  std::string at = model.input.name;
  while (consumers.count(at)) {
    const std::vector<size_t>& next = consumers[at];
    if (next.size() > 1) {
      return Status::Error(file + ": '" + at + "' feeds " + Str(next.size()) + " layers ('" +
                           model.layers[next[0]].name + "', '" + model.layers[next[1]].name +
                           "'); this version runs chains of layers only, expected 1 consumer");
    }
    order.push_back(next[0]);
    at = model.layers[next[0]].name;
  }
  if (order.empty()) return Status::Error(file + ": field 'layers': expected at least one layer, found none");
  return order;
}

struct ShapeInference {
  const Where& where;
  const ValueShape& in;

  Status NeedNodeMatrix(uint32_t channels, const char* field) const {
    if (!in.has_time() || in.dims.size() != 2) {
      return where.Field("input", "per-step values [taxels, channels] over time", in.ToString());
    }
    if (in.dims[1] != channels) {
      return where.Field(field, Str(in.dims[1]) + " (the input's channels)", Str(channels));
    }
    return Status::Ok();
  }

  Expected<ValueShape> operator()(const std::monostate&) const {
    return where.Plain("expected a layer kind (temporal_max_pool, tag_conv, batch_norm, lif, "
                       "linear, flatten, spike_rate, voting), found none");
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
    if (conv.k > kMaxHops) return where.Field("k", "0.." + Str(kMaxHops), Str(conv.k));
    if (conv.out_channels == 0 || conv.out_channels > kMaxChannels) {
      return where.Field("out_channels", "1.." + Str(kMaxChannels), Str(conv.out_channels));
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
    if (!in.has_time() || in.dims.size() != 1) {
      return where.Field("input", "per-step feature vectors over time (flatten first)", in.ToString());
    }
    if (linear.in_features != in.dims[0]) {
      return where.Field("in_features", Str(in.dims[0]) + " (the input's features)",
                         Str(linear.in_features));
    }
    if (linear.out_features == 0 || linear.out_features > kMaxFeatures) {
      return where.Field("out_features", "1.." + Str(kMaxFeatures), Str(linear.out_features));
    }
    TAXEL_RETURN_IF_ERROR(CheckTensor(where, "weight", linear.weight,
                                      {linear.out_features, linear.in_features}, true));
    TAXEL_RETURN_IF_ERROR(CheckTensor(where, "bias", linear.bias, {linear.out_features}, false));
    return ValueShape{{linear.out_features}, in.time_steps, false};
  }
  Expected<ValueShape> operator()(const Flatten&) const {
    if (!in.has_time()) return where.Field("input", "values over time", in.ToString());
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
};

}  // namespace

Expected<ModelAnalysis> ValidateModel(const Model& model) {
  const std::string file = model.source_path.empty() ? "<model>" : model.source_path;
  TAXEL_RETURN_IF_ERROR(ValidateSensor(model.sensor, Where(file + ": sensor")));
  TAXEL_RETURN_IF_ERROR(ValidateInput(model.input, model.sensor, Where(file + ": input")));

  ModelAnalysis analysis;
  analysis.input_shape = ValueShape{{model.input.taxels, model.input.channels},
                                    model.input.time_bins, model.input.binary};
  TAXEL_ASSIGN_OR_RETURN(analysis.order, OrderLayers(model, file));
  analysis.shapes.resize(model.layers.size());
  ValueShape current = analysis.input_shape;
  const Layer* previous = nullptr;
  for (size_t index : analysis.order) {
    const Layer& layer = model.layers[index];
    const Where where(file + ": layer '" + layer.name + "' (" + LayerKindName(layer.kind) + ")");
    // Voting's scores have a rate vector's shape; only a spike_rate's output is one (the plan
    // checker refuses voting after voting too).
    if (previous && std::holds_alternative<Voting>(layer.kind) &&
        std::holds_alternative<Voting>(previous->kind)) {
      return where.Field("input", "a rate vector (after spike_rate)",
                         "the scores of voting layer '" + previous->name + "'");
    }
    previous = &layer;
    auto shape = std::visit(ShapeInference{where, current}, layer.kind);
    if (!shape.ok()) return shape.status();
    current = analysis.shapes[index] = std::move(shape).value();
  }
  const size_t last = analysis.order.back();
  if (!model.output.empty() && model.output != model.layers[last].name) {
    return Status::Error(file + ": field 'output': expected the last layer of the chain '" +
                         model.layers[last].name + "', found '" + model.output + "'");
  }
  if (current.has_time() || current.dims.size() != 1) {
    return Status::Error(file + ": layer '" + model.layers[last].name +
                         "': expected the model to end in a readout (spike_rate or voting) giving "
                         "one score per class, found " + current.ToString());
  }
  if (model.num_classes != 0 && current.dims[0] != model.num_classes) {
    return Status::Error(file + ": field 'num_classes': expected " + Str(current.dims[0]) +
                         " (the output's size), found " + Str(model.num_classes));
  }
  return analysis;
}

}  // namespace taxel::ir
