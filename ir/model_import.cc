#include "ir/model_import.h"

#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <memory>

#include "ir/defined_op.h"
#include "schemas/taxel_model.pb.h"

namespace taxel::ir {
namespace {

namespace pb = ::taxel::schema;

// Collects the text parser's complaints with line and column instead of printing them.
class ErrorCollector : public google::protobuf::io::ErrorCollector {
 public:
  void AddError(int line, int column, const std::string& message) override {
    if (first_.empty()) {
      first_ = "line " + std::to_string(line + 1) + ", column " + std::to_string(column + 1) +
               ": " + message;
    }
  }
  void AddWarning(int, int, const std::string&) override {}
  const std::string& first() const { return first_; }

 private:
  std::string first_;
};

// Safetensors files opened once per import, keyed by resolved path.
class WeightFiles {
 public:
  WeightFiles(std::filesystem::path base_dir, bool skip_external)
      : base_dir_(std::move(base_dir)), skip_external_(skip_external) {}
  bool skip_external() const { return skip_external_; }

  Expected<const SafetensorsFile*> Get(const std::string& relative) {
    std::filesystem::path path = relative;
    if (path.is_relative()) path = base_dir_ / path;
    const std::string key = path.lexically_normal().string();
    auto it = files_.find(key);
    if (it != files_.end()) return it->second.get();
    auto opened = SafetensorsFile::Open(key);
    if (!opened.ok()) return opened.status();
    auto owned = std::make_unique<SafetensorsFile>(std::move(opened).value());
    const SafetensorsFile* raw = owned.get();
    files_.emplace(key, std::move(owned));
    return raw;
  }

 private:
  std::filesystem::path base_dir_;
  bool skip_external_ = false;
  std::map<std::string, std::unique_ptr<SafetensorsFile>> files_;
};

Expected<Tensor> ImportTensor(const pb::Tensor& proto, const std::string& default_file,
                              WeightFiles& files) {
  Tensor tensor;
  tensor.present = true;
  for (uint32_t d : proto.shape()) tensor.shape.push_back(d);
  switch (proto.data_case()) {
    case pb::Tensor::kInline: {
      tensor.origin = "inline";
      tensor.values.assign(proto.inline_().values().begin(), proto.inline_().values().end());
      int64_t expected = 1;
      for (int64_t d : tensor.shape) {
        if (__builtin_mul_overflow(expected, d, &expected) || expected > kMaxTensorElements) {
          return Status::Error("inline tensor declares shape " + ShapeToString(tensor.shape) +
                               ", more than " + std::to_string(kMaxTensorElements) + " values");
        }
      }
      if (tensor.shape.empty()) expected = static_cast<int64_t>(tensor.values.size());
      if (static_cast<int64_t>(tensor.values.size()) != expected) {
        return Status::Error("inline tensor declares shape " + ShapeToString(tensor.shape) + " (" +
                             std::to_string(expected) + " values), found " +
                             std::to_string(tensor.values.size()) + " values");
      }
      if (tensor.shape.empty()) tensor.shape = {expected};
      break;
    }
    case pb::Tensor::kExternal: {
      const std::string& file =
          proto.external().file().empty() ? default_file : proto.external().file();
      if (file.empty()) {
        return Status::Error("external tensor '" + proto.external().key() +
                             "' names no file and the model has no weights_file");
      }
      if (proto.external().key().empty()) {
        return Status::Error("external tensor in '" + file + "' has an empty key");
      }
      tensor.origin = file + ":" + proto.external().key();
      if (files.skip_external()) {
        tensor.present = false;  // architecture only: the caller fills the tensor
        break;
      }
      auto weights = files.Get(file);
      if (!weights.ok()) return weights.status();
      auto loaded = (*weights)->Get(proto.external().key());
      if (!loaded.ok()) return loaded.status();
      if (!tensor.shape.empty() && tensor.shape != loaded->shape) {
        return Status::Error("tensor '" + tensor.origin + "' declared with shape " +
                             ShapeToString(tensor.shape) + ", file holds " +
                             ShapeToString(loaded->shape));
      }
      tensor.shape = loaded->shape;
      tensor.values = std::move(loaded->data);
      break;
    }
    default:
      return Status::Error("tensor has neither inline values nor an external reference");
  }
  for (size_t i = 0; i < tensor.values.size(); ++i) {
    if (!std::isfinite(tensor.values[i])) {
      return Status::Error("tensor '" + tensor.origin + "' holds a non-finite value at flat index " +
                           std::to_string(i));
    }
  }
  return tensor;
}

// Imports an optional tensor field: absent stays absent; errors name the field.
Status ImportField(bool has, const pb::Tensor& proto, const char* field, const std::string& file,
                   WeightFiles& files, Tensor& out) {
  if (!has) return Status::Ok();
  auto t = ImportTensor(proto, file, files);
  if (!t.ok()) return t.status().WithContext(std::string("field '") + field + "'");
  out = std::move(t).value();
  return Status::Ok();
}

// A defined op's scalar fields, read by name through protobuf reflection.
class ReflectedFields final : public FieldReader {
 public:
  explicit ReflectedFields(const google::protobuf::Message& message) : message_(message) {}
  uint32_t Uint32(const char* field) override {
    const auto* f = Find(field, google::protobuf::FieldDescriptor::CPPTYPE_UINT32);
    return f ? message_.GetReflection()->GetUInt32(message_, f) : 0;
  }
  bool Bool(const char* field) override {
    const auto* f = Find(field, google::protobuf::FieldDescriptor::CPPTYPE_BOOL);
    return f ? message_.GetReflection()->GetBool(message_, f) : false;
  }
  std::string String(const char* field) override {
    const auto* f = Find(field, google::protobuf::FieldDescriptor::CPPTYPE_STRING);
    return f ? message_.GetReflection()->GetString(message_, f) : std::string();
  }
  const Status& status() const { return status_; }

 private:
  const google::protobuf::FieldDescriptor* Find(const char* field, google::protobuf::FieldDescriptor::CppType type) {
    const auto* f = message_.GetDescriptor()->FindFieldByName(field);
    if (f == nullptr || f->cpp_type() != type || f->is_repeated()) {
      if (status_.ok()) {
        status_ = Status::Error(std::string("internal: the op reads field '") + field + "', which " +
                                message_.GetDescriptor()->full_name() + " lacks or types differently");
      }
      return nullptr;
    }
    return f;
  }
  const google::protobuf::Message& message_;
  Status status_;
};

// A layer of a defined op (ir/defined_op.h): its scalar fields, then the tensors it declares.
Expected<LayerKind> ImportDefinedLayer(const google::protobuf::Message& message, const std::string& kind,
                                       const std::string& file, WeightFiles& files) {
  std::unique_ptr<DefinedOp> op = NewDefinedOp(kind);
  if (!op) return LayerKind(std::monostate{});  // rejected by validation as "no layer kind"
  ReflectedFields fields(message);
  op->ReadFields(fields);
  TAXEL_RETURN_IF_ERROR(fields.status());
  const std::vector<TensorSpec> specs = op->tensor_specs();
  op->tensors().assign(specs.size(), {});
  const google::protobuf::Reflection* reflection = message.GetReflection();
  for (size_t i = 0; i < specs.size(); ++i) {
    const auto* f = message.GetDescriptor()->FindFieldByName(specs[i].field);
    if (f == nullptr || f->message_type() != pb::Tensor::descriptor() || f->is_repeated() != specs[i].repeated) {
      return Status::Error("internal: the op declares tensor field '" + specs[i].field + "', which " +
                           message.GetDescriptor()->full_name() + " lacks or types differently");
    }
    const int count = f->is_repeated() ? reflection->FieldSize(message, f) : (reflection->HasField(message, f) ? 1 : 0);
    for (int t = 0; t < count; ++t) {
      const auto& proto = static_cast<const pb::Tensor&>(f->is_repeated() ? reflection->GetRepeatedMessage(message, f, t)
                                                                          : reflection->GetMessage(message, f));
      const std::string field = specs[i].field + (f->is_repeated() ? "[" + std::to_string(t) + "]" : "");
      Tensor tensor;
      TAXEL_RETURN_IF_ERROR(ImportField(true, proto, field.c_str(), file, files, tensor));
      op->tensors()[i].push_back(std::move(tensor));
    }
  }
  return LayerKind(DefinedLayer(std::move(op)));
}

Expected<LayerKind> ImportLayerKind(const pb::Layer& layer, const std::string& file,
                                    WeightFiles& files) {
  switch (layer.kind_case()) {
    case pb::Layer::kTemporalMaxPool:
      return LayerKind(TemporalMaxPool{layer.temporal_max_pool().window(),
                                       layer.temporal_max_pool().stride()});
    case pb::Layer::kTagConv: {
      const pb::TAGConv& p = layer.tag_conv();
      TagConv conv;
      conv.k = p.k();
      conv.in_channels = p.in_channels();
      conv.out_channels = p.out_channels();
      conv.normalization_specified = p.normalization() != pb::TAGConv::NORMALIZATION_UNSPECIFIED;
      conv.symmetric_normalization = p.normalization() == pb::TAGConv::SYMMETRIC;
      conv.add_self_loops = p.add_self_loops();
      conv.graph = p.graph();
      for (int i = 0; i < p.hop_weights_size(); ++i) {
        Tensor w;
        const std::string field = "hop_weights[" + std::to_string(i) + "]";
        TAXEL_RETURN_IF_ERROR(ImportField(true, p.hop_weights(i), field.c_str(), file, files, w));
        conv.hop_weights.push_back(std::move(w));
      }
      TAXEL_RETURN_IF_ERROR(ImportField(p.has_bias(), p.bias(), "bias", file, files, conv.bias));
      return LayerKind(std::move(conv));
    }
    case pb::Layer::kBatchNorm: {
      const pb::BatchNorm& p = layer.batch_norm();
      BatchNorm bn;
      bn.channels = p.channels();
      bn.eps = p.eps();
      bn.alpha = p.alpha();
      bn.v_th = p.v_th();
      TAXEL_RETURN_IF_ERROR(ImportField(p.has_gamma(), p.gamma(), "gamma", file, files, bn.gamma));
      TAXEL_RETURN_IF_ERROR(ImportField(p.has_beta(), p.beta(), "beta", file, files, bn.beta));
      TAXEL_RETURN_IF_ERROR(ImportField(p.has_running_mean(), p.running_mean(), "running_mean",
                                        file, files, bn.running_mean));
      TAXEL_RETURN_IF_ERROR(ImportField(p.has_running_var(), p.running_var(), "running_var", file,
                                        files, bn.running_var));
      return LayerKind(std::move(bn));
    }
    case pb::Layer::kLif: {
      Lif lif;
      lif.decay = layer.lif().decay();
      lif.threshold = layer.lif().threshold();
      switch (layer.lif().reset()) {
        case pb::LIF::TO_ZERO: lif.reset = LifReset::kToZero; break;
        case pb::LIF::SUBTRACT: lif.reset = LifReset::kSubtract; break;
        default: lif.reset = LifReset::kUnspecified; break;
      }
      return LayerKind(lif);
    }
    case pb::Layer::kLinear: {
      const pb::Linear& p = layer.linear();
      Linear linear;
      linear.in_features = p.in_features();
      linear.out_features = p.out_features();
      TAXEL_RETURN_IF_ERROR(
          ImportField(p.has_weight(), p.weight(), "weight", file, files, linear.weight));
      TAXEL_RETURN_IF_ERROR(ImportField(p.has_bias(), p.bias(), "bias", file, files, linear.bias));
      return LayerKind(std::move(linear));
    }
    case pb::Layer::kFlatten:
      return LayerKind(Flatten{});
    case pb::Layer::kSpikeRate:
      return LayerKind(SpikeRate{});
    case pb::Layer::kVoting:
      return LayerKind(Voting{layer.voting().num_classes(), layer.voting().group_size()});
    case pb::Layer::kHypergraphConv: {
      const pb::HypergraphConv& p = layer.hypergraph_conv();
      HypergraphConv conv;
      conv.hypergraph = p.hypergraph();
      conv.in_channels = p.in_channels();
      conv.out_channels = p.out_channels();
      switch (p.normalization()) {
        case pb::HypergraphConv::SYMMETRIC: conv.normalization = HypergraphNormalization::kSymmetric; break;
        case pb::HypergraphConv::PYG: conv.normalization = HypergraphNormalization::kPyg; break;
        default: conv.normalization = HypergraphNormalization::kUnspecified; break;
      }
      TAXEL_RETURN_IF_ERROR(ImportField(p.has_weight(), p.weight(), "weight", file, files, conv.weight));
      TAXEL_RETURN_IF_ERROR(ImportField(p.has_bias(), p.bias(), "bias", file, files, conv.bias));
      return LayerKind(std::move(conv));
    }
    case pb::Layer::kGcnConv: {
      const pb::GCNConv& p = layer.gcn_conv();
      GcnConv conv;
      conv.in_channels = p.in_channels();
      conv.out_channels = p.out_channels();
      conv.self_loops = !p.no_self_loops();
      TAXEL_RETURN_IF_ERROR(ImportField(p.has_weight(), p.weight(), "weight", file, files, conv.weight));
      TAXEL_RETURN_IF_ERROR(ImportField(p.has_bias(), p.bias(), "bias", file, files, conv.bias));
      return LayerKind(std::move(conv));
    }
    case pb::Layer::kRelu:
      return LayerKind(Relu{});
    case pb::Layer::kSigmoid:
      return LayerKind(Sigmoid{});
    case pb::Layer::kFeatureMaxPool:
      return LayerKind(FeatureMaxPool{layer.feature_max_pool().ratio()});
    case pb::Layer::kConcat:
      return LayerKind(Concat{});
    case pb::Layer::KIND_NOT_SET:
      return LayerKind(std::monostate{});  // rejected by validation as "no layer kind"
    default: {  // every other kind is a defined op, read by its field name
      const google::protobuf::FieldDescriptor* f = pb::Layer::descriptor()->FindFieldByNumber(layer.kind_case());
      if (f == nullptr || f->cpp_type() != google::protobuf::FieldDescriptor::CPPTYPE_MESSAGE) {
        return LayerKind(std::monostate{});
      }
      return ImportDefinedLayer(layer.GetReflection()->GetMessage(layer, f), f->name(), file, files);
    }
  }
}

template <class Proto>
GraphSpec ImportGraphRule(const Proto& p, bool has_edges, bool has_knn, bool has_mst) {
  if (has_edges) {
    return EdgeList{{p.edges().source().begin(), p.edges().source().end()},
                    {p.edges().target().begin(), p.edges().target().end()}};
  }
  if (has_knn) return KnnRule{p.knn().k()};
  if (has_mst) return MstRule{p.mst().root(), p.mst().radius()};
  return std::monostate{};
}

Sensor ImportSensor(const pb::Sensor& p) {
  Sensor sensor;
  sensor.name = p.name();
  sensor.num_taxels = p.num_taxels();
  bool any_z = false, all_z = true;
  for (const pb::Position& pos : p.positions()) {
    sensor.positions.push_back({pos.x(), pos.y(), pos.has_z() ? pos.z() : 0.0});
    any_z = any_z || pos.has_z();
    all_z = all_z && pos.has_z();
  }
  if (!sensor.positions.empty()) sensor.position_dims = all_z ? 3 : (any_z ? -1 : 2);
  sensor.graph = ImportGraphRule(p, p.has_edges(), p.has_knn(), p.has_mst());
  for (const pb::NamedGraph& g : p.graphs()) {
    sensor.graphs.push_back(NamedGraph{g.name(), ImportGraphRule(g, g.has_edges(), g.has_knn(), g.has_mst())});
  }
  for (const pb::Patch& patch : p.patches()) {
    sensor.patches.push_back(Patch{patch.name(), {patch.taxels().begin(), patch.taxels().end()},
                                   patch.rows(), patch.cols()});
  }
  for (const pb::Hypergraph& h : p.hypergraphs()) {
    Hypergraph graph{h.name(), h.description(), h.hyperedge_per_patch(), {}};
    for (const pb::Hyperedge& e : h.hyperedges()) {
      graph.hyperedges.push_back(Hyperedge{e.name(), e.description(),
                                           {e.taxels().begin(), e.taxels().end()},
                                           {e.patches().begin(), e.patches().end()},
                                           e.has_weight() ? e.weight() : 1.f});
    }
    sensor.hypergraphs.push_back(std::move(graph));
  }
  return sensor;
}

Input ImportInput(const pb::Input& p) {
  Input input;
  input.name = p.name();
  input.taxels = p.taxels();
  input.channels = p.channels();
  input.time_bins = p.time_bins();
  input.features = p.features();
  input.fields.assign(p.fields().begin(), p.fields().end());
  input.binary = p.kind() == pb::Input::BINARY_SPIKES;
  input.kind_specified = p.kind() == pb::Input::BINARY_SPIKES || p.kind() == pb::Input::REAL_VALUES;
  return input;
}

// Proto3 enums are open: a model file may carry any number (`kind: 3`), which would otherwise
// read as some valid value. Every enum field set anywhere in the message must name a value.
Status CheckEnumValues(const google::protobuf::Message& message, const std::string& path) {
  using google::protobuf::FieldDescriptor;
  const google::protobuf::Reflection* reflection = message.GetReflection();
  std::vector<const FieldDescriptor*> fields;
  reflection->ListFields(message, &fields);
  for (const FieldDescriptor* field : fields) {
    // Scalars (inline tensor values, edge lists) hold no enum: only enums and messages are walked.
    const bool is_enum = field->type() == FieldDescriptor::TYPE_ENUM;
    if (!is_enum && field->type() != FieldDescriptor::TYPE_MESSAGE) continue;
    const std::string name = path.empty() ? field->name() : path + "." + field->name();
    const int count = field->is_repeated() ? reflection->FieldSize(message, field) : 1;
    auto at = [&](int i) { return field->is_repeated() ? name + "[" + std::to_string(i) + "]" : name; };
    for (int i = 0; i < count; ++i) {
      if (is_enum) {
        const int value = field->is_repeated() ? reflection->GetRepeatedEnumValue(message, field, i)
                                               : reflection->GetEnumValue(message, field);
        if (field->enum_type()->FindValueByNumber(value) != nullptr) continue;
        std::string names;
        for (int v = 0; v < field->enum_type()->value_count(); ++v) {
          names += (v ? ", " : "") + field->enum_type()->value(v)->name();
        }
        return Status::Error("field '" + at(i) + "': expected one of " + names + ", found enum value " +
                             std::to_string(value));
      }
      const google::protobuf::Message& child = field->is_repeated() ? reflection->GetRepeatedMessage(message, field, i)
                                                                    : reflection->GetMessage(message, field);
      TAXEL_RETURN_IF_ERROR(CheckEnumValues(child, at(i)));
    }
  }
  return Status::Ok();
}

// A sensor_file: a text-format Sensor beside the model file.
Expected<Sensor> ImportSensorFile(const std::string& relative, const std::string& model_path) {
  std::filesystem::path path = relative;
  if (path.is_relative()) path = std::filesystem::path(model_path).parent_path() / path;
  auto text = ReadFileToString(path.string());
  if (!text.ok()) return text.status().WithContext("field 'sensor_file'");
  pb::Sensor proto;
  google::protobuf::TextFormat::Parser parser;
  ErrorCollector errors;
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(*text, &proto)) {
    return Status::Error("field 'sensor_file': " + path.string() + ": " +
                         (errors.first().empty() ? "not a taxel sensor" : errors.first()));
  }
  TAXEL_RETURN_IF_ERROR(CheckEnumValues(proto, "").WithContext("field 'sensor_file': " + path.string()));
  return ImportSensor(proto);
}

Expected<Model> ImportProto(const pb::Model& proto, const std::string& path,
                            const ImportOptions& options) {
  TAXEL_RETURN_IF_ERROR(CheckEnumValues(proto, ""));
  if (proto.ir_version() == 0) {
    return Status::Error("field 'ir_version': expected a version (1.." +
                         std::to_string(kCurrentIrVersion) + "), found none");
  }
  if (proto.ir_version() > kCurrentIrVersion) {
    return Status::Error("field 'ir_version': file is version " +
                         std::to_string(proto.ir_version()) + ", this taxel reads up to version " +
                         std::to_string(kCurrentIrVersion) + "; upgrade taxel");
  }
  Model model;
  model.source_path = path;
  model.ir_version = proto.ir_version();
  model.producer = proto.producer();
  model.name = proto.name();
  model.description = proto.description();
  model.output = proto.output();
  model.num_classes = proto.num_classes();
  switch (proto.execution()) {
    case pb::Model::EXECUTION_UNSPECIFIED:
    case pb::Model::SPIKING: model.execution = Execution::kSpiking; break;
    case pb::Model::STATIC: model.execution = Execution::kStatic; break;
    default:
      return Status::Error("field 'execution': expected SPIKING or STATIC, found enum value " +
                           std::to_string(proto.execution()));
  }
  if (!proto.sensor_file().empty()) {
    if (proto.has_sensor()) {
      return Status::Error("fields 'sensor' and 'sensor_file': expected one of them, found both");
    }
    TAXEL_ASSIGN_OR_RETURN(model.sensor, ImportSensorFile(proto.sensor_file(), path));
  } else {
    model.sensor = ImportSensor(proto.sensor());
  }
  if (proto.has_input() && proto.inputs_size() > 0) {
    return Status::Error("fields 'input' and 'inputs': expected one of them, found both");
  }
  if (proto.has_input()) model.inputs.push_back(ImportInput(proto.input()));
  for (const pb::Input& input : proto.inputs()) model.inputs.push_back(ImportInput(input));

  WeightFiles files(std::filesystem::path(path).parent_path(), options.architecture_only);
  for (int i = 0; i < proto.layers_size(); ++i) {
    const pb::Layer& p = proto.layers(i);
    const std::string& weights = options.weights_file_override.empty()
                                     ? proto.weights_file()
                                     : options.weights_file_override;
    auto kind = ImportLayerKind(p, weights, files);
    if (!kind.ok()) {
      return kind.status().WithContext("layer " + std::to_string(i) + " '" + p.name() + "'");
    }
    if (!p.input().empty() && p.inputs_size() > 0) {
      return Status::Error("layer " + std::to_string(i) + " '" + p.name() +
                           "', fields 'input' and 'inputs': expected one of them, found both");
    }
    std::vector<std::string> inputs(p.inputs().begin(), p.inputs().end());
    if (inputs.empty()) inputs.push_back(p.input());  // empty names are refused by validation
    model.layers.push_back(Layer{p.name(), std::move(inputs), std::move(kind).value()});
  }
  return model;
}

}  // namespace

Expected<Model> ImportModelText(const std::string& text, const std::string& path,
                                const ImportOptions& options) {
  pb::Model proto;
  google::protobuf::TextFormat::Parser parser;
  ErrorCollector errors;
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(text, &proto)) {
    return Status::Error(path + ": " + (errors.first().empty() ? "not a taxel model" : errors.first()));
  }
  auto model = ImportProto(proto, path, options);
  if (!model.ok()) return model.status().WithContext(path);
  return model;
}

Expected<Model> ImportModelFile(const std::string& path, const ImportOptions& options) {
  auto bytes = ReadFileToString(path);
  if (!bytes.ok()) return bytes.status();
  if (std::filesystem::path(path).extension() == ".pb") {
    pb::Model proto;
    if (!proto.ParseFromString(*bytes)) {
      return Status::Error(path + ": not a binary taxel model (protobuf parse failed)");
    }
    auto model = ImportProto(proto, path, options);
    if (!model.ok()) return model.status().WithContext(path);
    return model;
  }
  return ImportModelText(*bytes, path, options);
}

}  // namespace taxel::ir
