#include "ir/model_export.h"

#include <google/protobuf/text_format.h>

#include <filesystem>
#include <map>

#include "schemas/taxel_model.pb.h"

namespace taxel::ir {
namespace {

namespace pb = ::taxel::schema;

class TensorSink {
 public:
  explicit TensorSink(std::map<std::string, FloatTensor>* out) : out_(out) {}

  void Put(const Tensor& tensor, const std::string& key, pb::Tensor* proto) {
    for (int64_t d : tensor.shape) proto->add_shape(static_cast<uint32_t>(d));
    proto->mutable_external()->set_key(key);
    (*out_)[key] = FloatTensor{tensor.shape, tensor.values};
  }
  void PutIfPresent(const Tensor& tensor, const std::string& key, pb::Tensor* proto) {
    if (tensor.present) Put(tensor, key, proto);
  }

 private:
  std::map<std::string, FloatTensor>* out_;
};

Status ExportLayer(const Layer& layer, TensorSink& sink, pb::Layer* p) {
  p->set_name(layer.name);
  p->set_input(layer.input);
  const std::string& n = layer.name;
  if (const auto* pool = std::get_if<TemporalMaxPool>(&layer.kind)) {
    p->mutable_temporal_max_pool()->set_window(pool->window);
    p->mutable_temporal_max_pool()->set_stride(pool->stride);
  } else if (const auto* conv = std::get_if<TagConv>(&layer.kind)) {
    if (conv->propagation || conv->fused_input_pool || conv->folded_batch_norm) {
      return Status::Error("layer '" + n + "': compiled layers cannot be exported as a model file");
    }
    pb::TAGConv* c = p->mutable_tag_conv();
    c->set_k(conv->k);
    c->set_in_channels(conv->in_channels);
    c->set_out_channels(conv->out_channels);
    c->set_normalization(conv->symmetric_normalization ? pb::TAGConv::SYMMETRIC : pb::TAGConv::NONE);
    c->set_add_self_loops(conv->add_self_loops);
    for (size_t h = 0; h < conv->hop_weights.size(); ++h) {
      sink.Put(conv->hop_weights[h], n + ".lins." + std::to_string(h) + ".weight", c->add_hop_weights());
    }
    if (conv->bias.present) sink.Put(conv->bias, n + ".bias", c->mutable_bias());
  } else if (const auto* bn = std::get_if<BatchNorm>(&layer.kind)) {
    pb::BatchNorm* b = p->mutable_batch_norm();
    b->set_channels(bn->channels);
    b->set_eps(bn->eps);
    b->set_alpha(bn->alpha);
    b->set_v_th(bn->v_th);
    sink.Put(bn->gamma, n + ".weight", b->mutable_gamma());
    sink.Put(bn->beta, n + ".bias", b->mutable_beta());
    sink.Put(bn->running_mean, n + ".running_mean", b->mutable_running_mean());
    sink.Put(bn->running_var, n + ".running_var", b->mutable_running_var());
  } else if (const auto* lif = std::get_if<Lif>(&layer.kind)) {
    pb::LIF* l = p->mutable_lif();
    l->set_decay(lif->decay);
    l->set_threshold(lif->threshold);
    l->set_reset(lif->reset == LifReset::kSubtract ? pb::LIF::SUBTRACT : pb::LIF::TO_ZERO);
  } else if (const auto* linear = std::get_if<Linear>(&layer.kind)) {
    pb::Linear* l = p->mutable_linear();
    l->set_in_features(linear->in_features);
    l->set_out_features(linear->out_features);
    sink.Put(linear->weight, n + ".weight", l->mutable_weight());
    if (linear->bias.present) sink.Put(linear->bias, n + ".bias", l->mutable_bias());
  } else if (std::holds_alternative<Flatten>(layer.kind)) {
    p->mutable_flatten();
  } else if (std::holds_alternative<SpikeRate>(layer.kind)) {
    p->mutable_spike_rate();
  } else if (const auto* voting = std::get_if<Voting>(&layer.kind)) {
    p->mutable_voting()->set_num_classes(voting->num_classes);
    p->mutable_voting()->set_group_size(voting->group_size);
  } else {
    return Status::Error("layer '" + n + "' has no kind");
  }
  return Status::Ok();
}

void ExportSensor(const Sensor& sensor, pb::Sensor* p) {
  p->set_name(sensor.name);
  p->set_num_taxels(sensor.num_taxels);
  for (const auto& pos : sensor.positions) {
    pb::Position* q = p->add_positions();
    q->set_x(pos[0]);
    q->set_y(pos[1]);
    if (sensor.position_dims == 3) q->set_z(pos[2]);
  }
  if (const auto* edges = std::get_if<EdgeList>(&sensor.graph)) {
    for (uint32_t s : edges->source) p->mutable_edges()->add_source(s);
    for (uint32_t t : edges->target) p->mutable_edges()->add_target(t);
  } else if (const auto* knn = std::get_if<KnnRule>(&sensor.graph)) {
    p->mutable_knn()->set_k(knn->k);
  } else if (const auto* mst = std::get_if<MstRule>(&sensor.graph)) {
    p->mutable_mst()->set_root(mst->root);
    p->mutable_mst()->set_radius(mst->radius);
  }
}

}  // namespace

Expected<std::string> ModelToText(const Model& model, const std::string& weights_name,
                                  std::map<std::string, FloatTensor>* tensors_out) {
  pb::Model proto;
  proto.set_ir_version(kCurrentIrVersion);
  proto.set_producer(model.producer.empty() ? "taxel" : model.producer);
  proto.set_name(model.name);
  proto.set_description(model.description);
  proto.set_output(model.output);
  proto.set_num_classes(model.num_classes);
  proto.set_weights_file(weights_name);
  ExportSensor(model.sensor, proto.mutable_sensor());
  pb::Input* in = proto.mutable_input();
  in->set_name(model.input.name);
  in->set_taxels(model.input.taxels);
  in->set_channels(model.input.channels);
  in->set_time_bins(model.input.time_bins);
  in->set_kind(model.input.binary ? pb::Input::BINARY_SPIKES : pb::Input::REAL_VALUES);
  TensorSink sink(tensors_out);
  for (const Layer& layer : model.layers) {
    TAXEL_RETURN_IF_ERROR(ExportLayer(layer, sink, proto.add_layers()));
  }
  std::string text;
  if (!google::protobuf::TextFormat::PrintToString(proto, &text)) {
    return Status::Error("could not print the model as text format");
  }
  return text;
}

Status ExportModel(const Model& model, const std::string& model_path, const std::string& weights_name) {
  std::map<std::string, FloatTensor> tensors;
  auto text = ModelToText(model, weights_name, &tensors);
  if (!text.ok()) return text.status().WithContext(model_path);
  const auto weights_path = std::filesystem::path(model_path).parent_path() / weights_name;
  TAXEL_RETURN_IF_ERROR(WriteSafetensors(weights_path.string(), tensors));
  Status written = WriteFileAtomically(model_path, *text);
  if (!written.ok()) {
    std::error_code ignored;  // a failed export leaves no file behind
    std::filesystem::remove(weights_path, ignored);
  }
  return written;
}

}  // namespace taxel::ir
