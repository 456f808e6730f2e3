#include "plan/plan_io.h"

#include <cstring>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <deque>
#include <limits>
#include <string_view>

#include "support/overloaded.h"
#include "support/tensor_io.h"

namespace taxel::plan {
namespace {

// Op tags in the file; never renumber, only append.
enum class Tag : uint32_t {
  kTemporalMaxPool = 1, kGraphConv = 2, kChannelAffine = 3, kLif = 4, kLinear = 5,
  kSpikeRate = 6, kVoting = 7, kStaticGraphConv = 8, kFullyConnected = 9, kActivation = 10,
  kFeatureMaxPool = 11, kConcat = 12,
};

// Collects a plan's bytes as pieces: small fields in owned chunks, large vectors as views of the
// plan's own memory, so that writing a 500 MB plan never holds a second copy of its weights.
class Writer {
 public:
  void U32(uint32_t v) { Raw(&v, sizeof v); }
  void F32(float v) { Raw(&v, sizeof v); }
  void Str(const std::string& s) {
    U32(static_cast<uint32_t>(s.size()));
    Raw(s.data(), s.size());
  }
  template <class T>
  void Vec(const std::vector<T>& v) {
    static_assert(sizeof(T) == 4 || sizeof(T) == 2 || sizeof(T) == 1);
    U32(static_cast<uint32_t>(v.size()));
    const size_t n = v.size() * sizeof(T);
    if (n < kViewBytes) return Raw(v.data(), n);
    pieces_.push_back({-1, std::string_view(reinterpret_cast<const char*>(v.data()), n)});
  }
  // The pieces in order; valid while the plan and this writer live.
  std::vector<std::string_view> Pieces() const {
    std::vector<std::string_view> views;
    for (const Piece& p : pieces_) views.push_back(p.chunk >= 0 ? std::string_view(chunks_[p.chunk]) : p.view);
    return views;
  }
  std::string Take() const {
    std::string bytes;
    for (std::string_view v : Pieces()) bytes.append(v);
    return bytes;
  }

 private:
  static constexpr size_t kViewBytes = 4096;
  struct Piece {
    int64_t chunk;  // index into chunks_, or -1 for `view`
    std::string_view view;
  };
  void Raw(const void* p, size_t n) {
    if (pieces_.empty() || pieces_.back().chunk < 0) {
      chunks_.emplace_back();
      pieces_.push_back({static_cast<int64_t>(chunks_.size() - 1), {}});
    }
    chunks_.back().append(static_cast<const char*>(p), n);
  }
  std::deque<std::string> chunks_;
  std::vector<Piece> pieces_;
};

// Where a plan's bytes come from: a string in memory, or a file read straight into each vector
// (so a 500 MB plan is never held twice while it loads).
class ByteSource {
 public:
  virtual ~ByteSource() = default;
  virtual uint64_t size() const = 0;
  virtual bool Read(uint64_t pos, void* out, size_t n) = 0;  // within size(); false on an I/O error
};

class StringSource : public ByteSource {
 public:
  explicit StringSource(const std::string& bytes) : bytes_(bytes) {}
  uint64_t size() const override { return bytes_.size(); }
  bool Read(uint64_t pos, void* out, size_t n) override {
    if (n > 0) std::memcpy(out, bytes_.data() + pos, n);
    return true;
  }

 private:
  const std::string& bytes_;
};

class FileSource : public ByteSource {
 public:
  FileSource(int fd, uint64_t size) : fd_(fd), size_(size) {}
  ~FileSource() override { ::close(fd_); }
  uint64_t size() const override { return size_; }
  bool Read(uint64_t pos, void* out, size_t n) override { return ReadFileAt(fd_, pos, out, n); }

 private:
  int fd_;
  uint64_t size_;
};

// Reads fields in order; the first failure sticks and is reported with its byte offset.
class Reader {
 public:
  // `start`: where the fields begin (after the magic); offsets in messages count from the file start.
  Reader(ByteSource& source, const std::string& name, size_t start) : source_(source), name_(name), pos_(start) {}

  bool U32(uint32_t& v, const char* what) { return Raw(&v, sizeof v, what); }
  bool F32(float& v, const char* what) { return Raw(&v, sizeof v, what); }
  bool Str(std::string& s, const char* what) {
    uint32_t n = 0;
    if (!U32(n, what) || !Fits(n, what)) return false;
    s.resize(n);
    return Raw(s.data(), n, what);
  }
  template <class T>
  bool Vec(std::vector<T>& v, const char* what) {
    uint32_t n = 0;
    if (!U32(n, what) || !Fits(uint64_t{n} * sizeof(T), what)) return false;
    v.resize(n);
    return Raw(v.data(), n * sizeof(T), what);  // data() may be null when n == 0
  }
  bool Fail(const std::string& message) {
    if (error_.empty()) error_ = name_ + ": at byte " + std::to_string(pos_) + ": " + message;
    return false;
  }
  const std::string& error() const { return error_; }
  bool at_end() const { return pos_ == source_.size(); }

 private:
  bool Fits(uint64_t n, const char* what) {
    if (n > source_.size() - pos_) {
      return Fail(std::string("truncated plan: ") + what + " needs " + std::to_string(n) +
                  " bytes, " + std::to_string(source_.size() - pos_) + " remain");
    }
    return true;
  }
  bool Raw(void* p, size_t n, const char* what) {
    if (!Fits(n, what)) return false;
    if (n > 0 && !source_.Read(pos_, p, n)) return Fail(std::string("read failed at ") + what);
    pos_ += n;
    return true;
  }
  ByteSource& source_;
  const std::string& name_;
  uint64_t pos_ = 0;
  std::string error_;
};

void WriteEpilogue(Writer& w, const Epilogue& e) {
  w.U32(static_cast<uint32_t>(e.activation));
  w.U32(e.pool_ratio);
}
void WriteCsr(Writer& w, const CsrMatrix& m) {
  w.U32(m.rows);
  w.U32(m.cols);
  w.Vec(m.row_begin);
  w.Vec(m.column);
  w.Vec(m.value);
}
bool ReadActivation(Reader& r, Activation& a) {
  uint32_t v = 0;
  if (!r.U32(v, "activation")) return false;
  if (v > 2) return r.Fail("expected an activation 0..2, found " + std::to_string(v));
  a = static_cast<Activation>(v);
  return true;
}
bool ReadEpilogue(Reader& r, Epilogue& e) {
  return ReadActivation(r, e.activation) && r.U32(e.pool_ratio, "pool ratio");
}
void WriteLowPrecision(Writer& w, WeightPrecision precision, const LowPrecisionWeights& low) {
  w.U32(static_cast<uint32_t>(precision));
  w.Vec(low.bf16);
  w.Vec(low.int8);
  w.Vec(low.scale);
}
bool ReadLowPrecision(Reader& r, WeightPrecision& precision, LowPrecisionWeights& low) {
  uint32_t v = 0;
  if (!r.U32(v, "weight precision")) return false;
  if (v > 2) return r.Fail("expected a weight precision 0..2 (f32, bf16, int8), found " + std::to_string(v));
  precision = static_cast<WeightPrecision>(v);
  return r.Vec(low.bf16, "bf16 weights") && r.Vec(low.int8, "int8 weights") && r.Vec(low.scale, "int8 scales");
}
bool ReadCsr(Reader& r, CsrMatrix& m) {
  return r.U32(m.rows, "rows") && r.U32(m.cols, "cols") && r.Vec(m.row_begin, "row_begin") &&
         r.Vec(m.column, "column") && r.Vec(m.value, "value");
}

struct OpWriter {
  Writer& w;
  void operator()(const StaticGraphConvOp& op) {
    w.U32(static_cast<uint32_t>(Tag::kStaticGraphConv));
    for (uint32_t v : {op.nodes, op.in_channels, op.out_channels, static_cast<uint32_t>(op.form),
                       op.theta_first ? 1u : 0u}) {
      w.U32(v);
    }
    WriteCsr(w, op.left);
    WriteCsr(w, op.right);
    WriteCsr(w, op.g);
    w.Vec(op.dense_g);
    w.Vec(op.weight);
    w.Vec(op.bias);
    WriteEpilogue(w, op.epilogue);
  }
  void operator()(const FullyConnectedOp& op) {
    w.U32(static_cast<uint32_t>(Tag::kFullyConnected));
    w.U32(op.in_features);
    w.U32(op.out_features);
    w.Vec(op.weight);
    w.Vec(op.bias);
    WriteEpilogue(w, op.epilogue);
    WriteLowPrecision(w, op.precision, op.low);
  }
  void operator()(const ActivationOp& op) {
    w.U32(static_cast<uint32_t>(Tag::kActivation));
    w.U32(static_cast<uint32_t>(op.activation));
  }
  void operator()(const FeatureMaxPoolOp& op) {
    w.U32(static_cast<uint32_t>(Tag::kFeatureMaxPool));
    w.U32(op.channels);
    w.U32(op.ratio);
  }
  void operator()(const ConcatOp& op) {
    w.U32(static_cast<uint32_t>(Tag::kConcat));
    w.U32(op.rows);
  }
  void operator()(const TemporalMaxPoolOp& op) {
    w.U32(static_cast<uint32_t>(Tag::kTemporalMaxPool));
    w.U32(op.window);
    w.U32(op.stride);
  }
  void operator()(const GraphConvOp& op) {
    w.U32(static_cast<uint32_t>(Tag::kGraphConv));
    for (uint32_t v : {op.nodes, op.in_channels, op.out_channels, op.hops, op.pool_window,
                       op.pool_stride, static_cast<uint32_t>(op.strategy)}) {
      w.U32(v);
    }
    w.Vec(op.propagation.row_begin);
    w.Vec(op.propagation.column);
    w.Vec(op.propagation.value);
    w.Vec(op.hop_weights);
    w.Vec(op.hop_columns);
    w.Vec(op.bias);
    w.Vec(op.event_columns);
  }
  void operator()(const ChannelAffineOp& op) {
    w.U32(static_cast<uint32_t>(Tag::kChannelAffine));
    w.U32(op.channels);
    w.Vec(op.scale);
    w.Vec(op.shift);
  }
  void operator()(const LifOp& op) {
    w.U32(static_cast<uint32_t>(Tag::kLif));
    w.F32(op.decay);
    w.F32(op.threshold);
    w.U32(static_cast<uint32_t>(op.reset));
  }
  void operator()(const LinearOp& op) {
    w.U32(static_cast<uint32_t>(Tag::kLinear));
    w.U32(op.in_features);
    w.U32(op.out_features);
    w.Vec(op.weight_by_input);
    w.Vec(op.bias);
    WriteLowPrecision(w, op.precision, op.low);
  }
  void operator()(const SpikeRateOp&) { w.U32(static_cast<uint32_t>(Tag::kSpikeRate)); }
  void operator()(const VotingOp& op) {
    w.U32(static_cast<uint32_t>(Tag::kVoting));
    w.U32(op.num_classes);
    w.U32(op.group_size);
  }
};

bool ReadOp(Reader& r, Op& op) {
  uint32_t tag = 0;
  if (!r.U32(tag, "op tag")) return false;
  switch (static_cast<Tag>(tag)) {
    case Tag::kTemporalMaxPool: {
      TemporalMaxPoolOp p;
      if (!r.U32(p.window, "window") || !r.U32(p.stride, "stride")) return false;
      op = p;
      return true;
    }
    case Tag::kGraphConv: {
      GraphConvOp c;
      uint32_t strategy = 0;
      if (!r.U32(c.nodes, "nodes") || !r.U32(c.in_channels, "in_channels") ||
          !r.U32(c.out_channels, "out_channels") || !r.U32(c.hops, "hops") ||
          !r.U32(c.pool_window, "pool_window") || !r.U32(c.pool_stride, "pool_stride") ||
          !r.U32(strategy, "strategy") || !r.Vec(c.propagation.row_begin, "row_begin") ||
          !r.Vec(c.propagation.column, "column") || !r.Vec(c.propagation.value, "value") ||
          !r.Vec(c.hop_weights, "hop_weights") || !r.Vec(c.hop_columns, "hop_columns") ||
          !r.Vec(c.bias, "bias") ||
          !r.Vec(c.event_columns, "event_columns")) {
        return false;
      }
      if (strategy < 1 || strategy > 3) {
        return r.Fail("expected a conv strategy 1..3, found " + std::to_string(strategy));
      }
      c.strategy = static_cast<ConvStrategy>(strategy);
      // P is nodes x nodes where it is stored (the event-columns order stores none).
      if (!c.propagation.row_begin.empty()) c.propagation.rows = c.propagation.cols = c.nodes;
      op = std::move(c);
      return true;
    }
    case Tag::kChannelAffine: {
      ChannelAffineOp a;
      if (!r.U32(a.channels, "channels") || !r.Vec(a.scale, "scale") || !r.Vec(a.shift, "shift")) {
        return false;
      }
      op = std::move(a);
      return true;
    }
    case Tag::kLif: {
      LifOp l;
      uint32_t reset = 0;
      if (!r.F32(l.decay, "decay") || !r.F32(l.threshold, "threshold") || !r.U32(reset, "reset")) {
        return false;
      }
      if (reset < 1 || reset > 2) return r.Fail("expected a LIF reset 1..2, found " + std::to_string(reset));
      l.reset = static_cast<LifReset>(reset);
      op = l;
      return true;
    }
    case Tag::kLinear: {
      LinearOp l;
      if (!r.U32(l.in_features, "in_features") || !r.U32(l.out_features, "out_features") ||
          !r.Vec(l.weight_by_input, "weight") || !r.Vec(l.bias, "bias") ||
          !ReadLowPrecision(r, l.precision, l.low)) {
        return false;
      }
      op = std::move(l);
      return true;
    }
    case Tag::kSpikeRate:
      op = SpikeRateOp{};
      return true;
    case Tag::kVoting: {
      VotingOp v;
      if (!r.U32(v.num_classes, "num_classes") || !r.U32(v.group_size, "group_size")) return false;
      op = v;
      return true;
    }
    case Tag::kStaticGraphConv: {
      StaticGraphConvOp c;
      uint32_t form = 0, theta_first = 0;
      if (!r.U32(c.nodes, "nodes") || !r.U32(c.in_channels, "in_channels") ||
          !r.U32(c.out_channels, "out_channels") || !r.U32(form, "propagation form") ||
          !r.U32(theta_first, "theta_first") || !ReadCsr(r, c.left) || !ReadCsr(r, c.right) ||
          !ReadCsr(r, c.g) || !r.Vec(c.dense_g, "dense_g") || !r.Vec(c.weight, "weight") ||
          !r.Vec(c.bias, "bias") || !ReadEpilogue(r, c.epilogue)) {
        return false;
      }
      if (form < 1 || form > 3) return r.Fail("expected a propagation form 1..3, found " + std::to_string(form));
      c.form = static_cast<PropagationForm>(form);
      c.theta_first = theta_first != 0;
      op = std::move(c);
      return true;
    }
    case Tag::kFullyConnected: {
      FullyConnectedOp f;
      if (!r.U32(f.in_features, "in_features") || !r.U32(f.out_features, "out_features") ||
          !r.Vec(f.weight, "weight") || !r.Vec(f.bias, "bias") || !ReadEpilogue(r, f.epilogue) ||
          !ReadLowPrecision(r, f.precision, f.low)) {
        return false;
      }
      op = std::move(f);
      return true;
    }
    case Tag::kActivation: {
      ActivationOp a;
      if (!ReadActivation(r, a.activation)) return false;
      op = a;
      return true;
    }
    case Tag::kFeatureMaxPool: {
      FeatureMaxPoolOp f;
      if (!r.U32(f.channels, "channels") || !r.U32(f.ratio, "ratio")) return false;
      op = f;
      return true;
    }
    case Tag::kConcat: {
      ConcatOp c;
      if (!r.U32(c.rows, "rows")) return false;
      op = c;
      return true;
    }
  }
  return r.Fail("expected an op tag 1..12, found " + std::to_string(tag));
}

}  // namespace

const char* ConvStrategyName(ConvStrategy strategy) {
  switch (strategy) {
    case ConvStrategy::kHopsOnInputs: return "hops-on-inputs";
    case ConvStrategy::kHopsOnOutputs: return "hops-on-outputs";
    case ConvStrategy::kEventColumns: return "event-columns";
  }
  return "?";
}

const char* OpName(const Op& op) {
  struct Namer {
    const char* operator()(const TemporalMaxPoolOp&) const { return "temporal_max_pool"; }
    const char* operator()(const GraphConvOp& c) const {
      return c.pool_window > 1 || c.pool_stride > 1 ? "pool+graph_conv" : "graph_conv";
    }
    const char* operator()(const ChannelAffineOp&) const { return "batch_norm"; }
    const char* operator()(const LifOp&) const { return "lif"; }
    const char* operator()(const LinearOp&) const { return "linear"; }
    const char* operator()(const SpikeRateOp&) const { return "spike_rate"; }
    const char* operator()(const VotingOp&) const { return "voting"; }
    const char* operator()(const StaticGraphConvOp&) const { return "static_graph_conv"; }
    const char* operator()(const FullyConnectedOp&) const { return "fully_connected"; }
    const char* operator()(const ActivationOp& a) const {
      return a.activation == Activation::kSigmoid ? "sigmoid" : a.activation == Activation::kRelu ? "relu" : "identity";
    }
    const char* operator()(const FeatureMaxPoolOp&) const { return "feature_max_pool"; }
    const char* operator()(const ConcatOp&) const { return "concat"; }
  };
  return std::visit(Namer{}, op);
}

OpFamily FamilyOf(const Op& op) {
  return std::visit(Overloaded{
                        [](const TemporalMaxPoolOp&) { return OpFamily::kSpiking; },
                        [](const GraphConvOp&) { return OpFamily::kBoth; },
                        [](const ChannelAffineOp&) { return OpFamily::kSpiking; },
                        [](const LifOp&) { return OpFamily::kSpiking; },
                        [](const LinearOp&) { return OpFamily::kSpiking; },
                        [](const SpikeRateOp&) { return OpFamily::kSpiking; },
                        [](const VotingOp&) { return OpFamily::kSpiking; },
                        [](const StaticGraphConvOp&) { return OpFamily::kBoth; },
                        [](const FullyConnectedOp&) { return OpFamily::kStatic; },
                        [](const ActivationOp&) { return OpFamily::kStatic; },
                        [](const FeatureMaxPoolOp&) { return OpFamily::kStatic; },
                        [](const ConcatOp&) { return OpFamily::kBoth; },
                    },
                    op);
}

const char* WeightPrecisionName(WeightPrecision precision) {
  switch (precision) {
    case WeightPrecision::kF32: return "f32";
    case WeightPrecision::kBf16: return "bf16";
    case WeightPrecision::kInt8: return "int8";
  }
  return "?";
}

const char* PropagationFormName(PropagationForm form) {
  switch (form) {
    case PropagationForm::kFactored: return "factored";
    case PropagationForm::kSparse: return "sparse";
    case PropagationForm::kDense: return "dense";
  }
  return "?";
}

namespace {

// Writes `plan` after the magic bytes into `w`.
void WritePlan(const Plan& plan, Writer& w) {
  w.U32(plan.version);
  w.Str(plan.model_name);
  w.Str(plan.producer);
  w.U32(plan.is_static ? 1 : 0);
  w.U32(static_cast<uint32_t>(plan.inputs.size()));
  for (const InputSpec& in : plan.inputs) {
    w.Str(in.name);
    w.U32(in.taxels);
    w.U32(in.channels);
    w.U32(in.time_bins);
    w.U32(in.features);
    w.U32(in.binary ? 1 : 0);
    w.U32(static_cast<uint32_t>(in.fields.size()));
    for (const std::string& field : in.fields) w.Str(field);
  }
  w.U32(static_cast<uint32_t>(plan.steps.size()));
  for (const Step& step : plan.steps) {
    w.Str(step.name);
    w.Vec(step.operands);
    w.U32(step.in_width);
    w.U32(step.out_width);
    w.U32(step.binary_input ? 1 : 0);
    w.U32(step.time_steps_out);
    w.U32(step.buffer);
    std::visit(OpWriter{w}, step.op);
  }
  w.U32(plan.output);
  w.Vec(plan.buffer_floats);
}

}  // namespace

std::string SerializePlan(const Plan& plan) {
  Writer w;
  WritePlan(plan, w);
  return std::string(kPlanMagic) + w.Take();
}

namespace {

Expected<Plan> ReadPlan(ByteSource& source, const std::string& name) {
  char magic[kPlanMagic.size()] = {};
  if (source.size() < kPlanMagic.size() || !source.Read(0, magic, sizeof magic) ||
      std::string_view(magic, sizeof magic) != kPlanMagic) {
    return Status::Error(name + ": not a taxel plan (expected the magic bytes TAXELPLN)");
  }
  Reader r(source, name, kPlanMagic.size());
  Plan plan;
  if (!r.U32(plan.version, "version")) return Status::Error(r.error());
  if (plan.version != kPlanVersion) {
    return Status::Error(name + ": plan version " + std::to_string(plan.version) +
                         ", this executor reads version " + std::to_string(kPlanVersion) +
                         "; compile the model again with this taxel");
  }
  uint32_t is_static = 0, input_count = 0, count = 0;
  if (!r.Str(plan.model_name, "model name") || !r.Str(plan.producer, "producer") ||
      !r.U32(is_static, "static flag") || !r.U32(input_count, "input count")) {
    return Status::Error(r.error());
  }
  plan.is_static = is_static != 0;
  if (input_count > 16) return Status::Error(name + ": expected at most 16 inputs, found " + std::to_string(input_count));
  for (uint32_t i = 0; i < input_count; ++i) {
    InputSpec in;
    uint32_t binary = 0;
    if (!r.Str(in.name, "input name") || !r.U32(in.taxels, "taxels") || !r.U32(in.channels, "channels") ||
        !r.U32(in.time_bins, "time bins") || !r.U32(in.features, "features") || !r.U32(binary, "input kind")) {
      return Status::Error(r.error());
    }
    in.binary = binary != 0;
    uint32_t fields = 0;
    if (!r.U32(fields, "field count")) return Status::Error(r.error());
    if (fields > 16) return Status::Error(name + ": input '" + in.name + "': expected at most 16 fields, found " + std::to_string(fields));
    in.fields.resize(fields);
    for (std::string& field : in.fields) {
      if (!r.Str(field, "field name")) return Status::Error(r.error());
    }
    plan.inputs.push_back(std::move(in));
  }
  if (!r.U32(count, "step count")) return Status::Error(r.error());
  if (count > 4096) return Status::Error(name + ": expected at most 4096 steps, found " + std::to_string(count));
  for (uint32_t i = 0; i < count; ++i) {
    Step step;
    uint32_t step_binary = 0;
    if (!r.Str(step.name, "step name") || !r.Vec(step.operands, "operands") || !r.U32(step.in_width, "in width") ||
        !r.U32(step.out_width, "out width") || !r.U32(step_binary, "binary flag") ||
        !r.U32(step.time_steps_out, "time steps") || !r.U32(step.buffer, "buffer") || !ReadOp(r, step.op)) {
      return Status::Error(r.error());
    }
    step.binary_input = step_binary != 0;
    plan.steps.push_back(std::move(step));
  }
  if (!r.U32(plan.output, "output value") || !r.Vec(plan.buffer_floats, "buffer sizes")) {
    return Status::Error(r.error());
  }
  if (!r.at_end()) return Status::Error(name + ": unexpected bytes after the buffer sizes");
  return plan;
}

}  // namespace

Expected<Plan> DeserializePlan(const std::string& bytes, const std::string& name) {
  StringSource source(bytes);
  return ReadPlan(source, name);
}

Status WritePlanFile(const Plan& plan, const std::string& path) {
  Writer w;
  WritePlan(plan, w);
  std::vector<std::string_view> pieces = {kPlanMagic};
  for (std::string_view piece : w.Pieces()) pieces.push_back(piece);
  return WriteFilesAtomically({{path, std::move(pieces)}});
}

Expected<Plan> ReadPlanFile(const std::string& path) {
  TAXEL_ASSIGN_OR_RETURN(const OpenedFile file, OpenRegularFile(path));
  FileSource source(file.fd, file.size);  // closes fd
  return ReadPlan(source, path);
}

}  // namespace taxel::plan
