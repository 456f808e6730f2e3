#include "ir/model_export.h"

#include <google/protobuf/text_format.h>

#include <filesystem>
#include <map>

#include "ir/defined_op.h"
#include "schemas/taxel_model.pb.h"

namespace taxel::ir {
namespace {

namespace pb = ::taxel::schema;

class TensorSink {
 public:
  explicit TensorSink(std::map<std::string, FloatTensorView>* out) : out_(out) {}

  void Put(const Tensor& tensor, const std::string& key, pb::Tensor* proto) {
    for (int64_t d : tensor.shape) proto->add_shape(static_cast<uint32_t>(d));
    proto->mutable_external()->set_key(key);
    if (out_ != nullptr) (*out_)[key] = FloatTensorView{tensor.shape, tensor.values.data(), tensor.values.size()};
  }
  void PutIfPresent(const Tensor& tensor, const std::string& key, pb::Tensor* proto) {
    if (tensor.present) Put(tensor, key, proto);
  }

 private:
  std::map<std::string, FloatTensorView>* out_;
};

// A defined op's scalar fields, written by name through protobuf reflection.
class ReflectedFieldWriter final : public FieldWriter {
 public:
  explicit ReflectedFieldWriter(google::protobuf::Message* message) : message_(message) {}
  void SetUint32(const char* field, uint32_t value) override {
    if (const auto* f = Find(field, google::protobuf::FieldDescriptor::CPPTYPE_UINT32)) {
      message_->GetReflection()->SetUInt32(message_, f, value);
    }
  }
  void SetBool(const char* field, bool value) override {
    if (const auto* f = Find(field, google::protobuf::FieldDescriptor::CPPTYPE_BOOL)) {
      message_->GetReflection()->SetBool(message_, f, value);
    }
  }
  void SetString(const char* field, const std::string& value) override {
    if (const auto* f = Find(field, google::protobuf::FieldDescriptor::CPPTYPE_STRING)) {
      message_->GetReflection()->SetString(message_, f, value);
    }
  }
  const Status& status() const { return status_; }

 private:
  const google::protobuf::FieldDescriptor* Find(const char* field, google::protobuf::FieldDescriptor::CppType type) {
    const auto* f = message_->GetDescriptor()->FindFieldByName(field);
    if (f == nullptr || f->cpp_type() != type || f->is_repeated()) {
      if (status_.ok()) {
        status_ = Status::Error(std::string("internal: the op writes field '") + field + "', which " +
                                message_->GetDescriptor()->full_name() + " lacks or types differently");
      }
      return nullptr;
    }
    return f;
  }
  google::protobuf::Message* message_;
  Status status_;
};

// A layer of a defined op: the schema's field of its kind name, its scalar fields, its tensors
// under "<layer>.<key>".
Status ExportDefinedLayer(const Layer& layer, const DefinedOp& op, TensorSink& sink, pb::Layer* p) {
  const google::protobuf::FieldDescriptor* kind = pb::Layer::descriptor()->FindFieldByName(op.kind());
  if (kind == nullptr || kind->containing_oneof() == nullptr ||
      kind->cpp_type() != google::protobuf::FieldDescriptor::CPPTYPE_MESSAGE) {
    return Status::Error(std::string("internal: the schema has no layer kind '") + op.kind() + "'");
  }
  google::protobuf::Message* message = p->GetReflection()->MutableMessage(p, kind);
  ReflectedFieldWriter fields(message);
  op.WriteFields(fields);
  TAXEL_RETURN_IF_ERROR(fields.status());
  const std::vector<TensorSpec> specs = op.tensor_specs();
  const google::protobuf::Reflection* reflection = message->GetReflection();
  for (size_t i = 0; i < specs.size() && i < op.tensors().size(); ++i) {
    const auto* f = message->GetDescriptor()->FindFieldByName(specs[i].field);
    if (f == nullptr || f->message_type() != pb::Tensor::descriptor() || f->is_repeated() != specs[i].repeated) {
      return Status::Error("internal: the op declares tensor field '" + specs[i].field + "', which " +
                           message->GetDescriptor()->full_name() + " lacks or types differently");
    }
    const std::vector<Tensor>& tensors = op.tensors()[i];
    for (size_t t = 0; t < tensors.size(); ++t) {
      if (!tensors[t].present && tensors[t].origin.empty()) continue;  // an optional tensor left out
      std::string key = specs[i].key;
      if (const size_t at = key.find("{}"); at != std::string::npos) key.replace(at, 2, std::to_string(t));
      auto* proto = static_cast<pb::Tensor*>(f->is_repeated() ? reflection->AddMessage(message, f)
                                                              : reflection->MutableMessage(message, f));
      sink.Put(tensors[t], layer.name + "." + key, proto);
    }
  }
  return Status::Ok();
}

Status ExportLayer(const Layer& layer, TensorSink& sink, pb::Layer* p) {
  p->set_name(layer.name);
  if (layer.inputs.size() == 1) {
    p->set_input(layer.inputs[0]);
  } else {
    for (const std::string& in : layer.inputs) p->add_inputs(in);
  }
  const std::string& n = layer.name;
  if (const auto* pool = std::get_if<TemporalMaxPool>(&layer.kind)) {
    p->mutable_temporal_max_pool()->set_window(pool->window);
    p->mutable_temporal_max_pool()->set_stride(pool->stride);
  } else if (const auto* conv = std::get_if<TagConv>(&layer.kind)) {
    if (conv->propagation || conv->fused_input_pool || conv->folded_batch_norm || conv->drop_self_loops) {
      return Status::Error("layer '" + n + "': compiled layers cannot be exported as a model file");
    }
    pb::TAGConv* c = p->mutable_tag_conv();
    c->set_k(conv->k);
    c->set_in_channels(conv->in_channels);
    c->set_out_channels(conv->out_channels);
    c->set_normalization(conv->symmetric_normalization ? pb::TAGConv::SYMMETRIC : pb::TAGConv::NONE);
    c->set_add_self_loops(conv->add_self_loops);
    c->set_graph(conv->graph);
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
    if (linear->epilogue.activation != Activation::kNone || linear->epilogue.pool_ratio != 1) {
      return Status::Error("layer '" + n + "': compiled layers cannot be exported as a model file");
    }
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
  } else if (const auto* hconv = std::get_if<HypergraphConv>(&layer.kind)) {
    if (hconv->op || hconv->epilogue.activation != Activation::kNone || hconv->epilogue.pool_ratio != 1) {
      return Status::Error("layer '" + n + "': compiled layers cannot be exported as a model file");
    }
    pb::HypergraphConv* c = p->mutable_hypergraph_conv();
    c->set_hypergraph(hconv->hypergraph);
    c->set_in_channels(hconv->in_channels);
    c->set_out_channels(hconv->out_channels);
    c->set_normalization(hconv->normalization == HypergraphNormalization::kPyg ? pb::HypergraphConv::PYG
                                                                               : pb::HypergraphConv::SYMMETRIC);
    sink.Put(hconv->weight, n + ".weight", c->mutable_weight());
    if (hconv->bias.present) sink.Put(hconv->bias, n + ".bias", c->mutable_bias());
  } else if (const auto* gconv = std::get_if<GcnConv>(&layer.kind)) {
    if (gconv->op || gconv->epilogue.activation != Activation::kNone || gconv->epilogue.pool_ratio != 1) {
      return Status::Error("layer '" + n + "': compiled layers cannot be exported as a model file");
    }
    pb::GCNConv* c = p->mutable_gcn_conv();
    c->set_in_channels(gconv->in_channels);
    c->set_out_channels(gconv->out_channels);
    c->set_no_self_loops(!gconv->self_loops);
    sink.Put(gconv->weight, n + ".lin.weight", c->mutable_weight());
    if (gconv->bias.present) sink.Put(gconv->bias, n + ".bias", c->mutable_bias());
  } else if (std::holds_alternative<Relu>(layer.kind)) {
    p->mutable_relu();
  } else if (std::holds_alternative<Sigmoid>(layer.kind)) {
    p->mutable_sigmoid();
  } else if (const auto* fpool = std::get_if<FeatureMaxPool>(&layer.kind)) {
    p->mutable_feature_max_pool()->set_ratio(fpool->ratio);
  } else if (std::holds_alternative<Concat>(layer.kind)) {
    p->mutable_concat();
  } else if (const auto* defined = std::get_if<DefinedLayer>(&layer.kind)) {
    return ExportDefinedLayer(layer, defined->op(), sink, p);
  } else {
    return Status::Error("layer '" + n + "' has no kind");
  }
  return Status::Ok();
}

// The sensor's graph or a named graph (both messages have the same three rule fields).
template <class Proto>
void ExportGraphRule(const GraphSpec& graph, Proto* p) {
  if (const auto* edges = std::get_if<EdgeList>(&graph)) {
    for (uint32_t s : edges->source) p->mutable_edges()->add_source(s);
    for (uint32_t t : edges->target) p->mutable_edges()->add_target(t);
  } else if (const auto* knn = std::get_if<KnnRule>(&graph)) {
    p->mutable_knn()->set_k(knn->k);
  } else if (const auto* mst = std::get_if<MstRule>(&graph)) {
    p->mutable_mst()->set_root(mst->root);
    p->mutable_mst()->set_radius(mst->radius);
  }
}

// The oldest version that has everything the model uses, so that older readers still read
// models that need nothing newer: 3 for named graphs; 2 for static models, patches,
// hypergraphs, the graph convs and layers of version 2 (which a spiking model may now hold)
// and layers with several inputs; else 1.
uint32_t OldestVersionFor(const Model& model) {
  if (!model.sensor.graphs.empty()) return 3;
  for (const Layer& layer : model.layers) {
    if (std::holds_alternative<DefinedLayer>(layer.kind)) return 3;
  }
  if (model.is_static() || !model.sensor.patches.empty() || !model.sensor.hypergraphs.empty()) return 2;
  for (const Layer& layer : model.layers) {
    if (layer.inputs.size() > 1 || IsStaticOnly(layer.kind) || std::holds_alternative<HypergraphConv>(layer.kind) ||
        std::holds_alternative<GcnConv>(layer.kind) || std::holds_alternative<Concat>(layer.kind)) {
      return 2;
    }
  }
  return 1;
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
  ExportGraphRule(sensor.graph, p);
  for (const NamedGraph& graph : sensor.graphs) {
    pb::NamedGraph* g = p->add_graphs();
    g->set_name(graph.name);
    ExportGraphRule(graph.graph, g);
  }
  for (const Patch& patch : sensor.patches) {
    pb::Patch* q = p->add_patches();
    q->set_name(patch.name);
    for (uint32_t t : patch.taxels) q->add_taxels(t);
    q->set_rows(patch.rows);
    q->set_cols(patch.cols);
  }
  for (const Hypergraph& graph : sensor.hypergraphs) {
    pb::Hypergraph* h = p->add_hypergraphs();
    h->set_name(graph.name);
    h->set_description(graph.description);
    h->set_hyperedge_per_patch(graph.hyperedge_per_patch);
    for (const Hyperedge& edge : graph.hyperedges) {
      pb::Hyperedge* e = h->add_hyperedges();
      e->set_name(edge.name);
      e->set_description(edge.description);
      for (uint32_t t : edge.taxels) e->add_taxels(t);
      for (const std::string& patch : edge.patches) e->add_patches(patch);
      if (edge.weight != 1.f) e->set_weight(edge.weight);
    }
  }
}

void ExportInput(const Input& input, pb::Input* in) {
  in->set_name(input.name);
  in->set_taxels(input.taxels);
  in->set_channels(input.channels);
  in->set_time_bins(input.time_bins);
  in->set_features(input.features);
  for (const std::string& field : input.fields) in->add_fields(field);
  in->set_kind(input.binary ? pb::Input::BINARY_SPIKES : pb::Input::REAL_VALUES);
}

}  // namespace

namespace {

// The text, and views of every tensor (into `model`) under its weights-file key.
Expected<std::string> ModelToTextWithViews(const Model& model, const std::string& weights_name,
                                           std::map<std::string, FloatTensorView>* tensors_out) {
  pb::Model proto;
  proto.set_ir_version(OldestVersionFor(model));
  proto.set_producer(model.producer.empty() ? "taxel" : model.producer);
  proto.set_name(model.name);
  proto.set_description(model.description);
  proto.set_output(model.output);
  proto.set_num_classes(model.num_classes);
  proto.set_weights_file(weights_name);
  ExportSensor(model.sensor, proto.mutable_sensor());
  if (model.is_static()) {
    proto.set_execution(pb::Model::STATIC);
    for (const Input& input : model.inputs) ExportInput(input, proto.add_inputs());
  } else {
    for (const Input& input : model.inputs) ExportInput(input, proto.mutable_input());
  }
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

}  // namespace

Expected<std::string> ModelToText(const Model& model, const std::string& weights_name,
                                  std::map<std::string, FloatTensor>* tensors_out) {
  std::map<std::string, FloatTensorView> views;
  auto text = ModelToTextWithViews(model, weights_name, tensors_out ? &views : nullptr);
  if (!text.ok() || tensors_out == nullptr) return text;
  for (const auto& [key, view] : views) (*tensors_out)[key] = FloatTensor{view.shape, {view.data, view.data + view.size}};
  return text;
}

Status ExportModel(const Model& model, const std::string& model_path, const std::string& weights_name) {
  std::map<std::string, FloatTensorView> tensors;
  auto text = ModelToTextWithViews(model, weights_name, &tensors);
  if (!text.ok()) return text.status().WithContext(model_path);
  const auto weights_path = std::filesystem::path(model_path).parent_path() / weights_name;
  // The weights go to the file from where they are, without a serialized copy.
  std::vector<std::string> storage;
  auto weights = SafetensorsPieces(tensors, {}, storage);
  if (!weights.ok()) return weights.status().WithContext(weights_path.string());
  // Both files are written before either replaces an older one: a failure leaves the old pair.
  return WriteFilesAtomically(std::vector<std::pair<std::string, std::vector<std::string_view>>>{
      {weights_path.string(), *weights}, {model_path, {*text}}});
}

}  // namespace taxel::ir
