// Small models built in code for the compiler and executor tests, with random weights from a
// fixed seed, and helpers to compile and run them.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "compiler/pipeline.h"
#include "executor/executor.h"
#include "ir/defined_op.h"
#include "ir/model.h"

namespace taxel::testing {

// The value of an Expected, or a test failure (thrown, so the test stops) naming the error.
template <class T>
T Must(Expected<T> e, const std::string& what = "") {
  if (!e.ok()) {
    ADD_FAILURE() << what << (what.empty() ? "" : ": ") << e.status().message();
    throw std::runtime_error(e.status().message());
  }
  return std::move(e).value();
}

inline ir::Tensor MakeTensor(std::vector<int64_t> shape, std::vector<float> values) {
  return ir::Tensor{std::move(shape), std::move(values), "inline", true};
}

inline std::vector<float> RandomValues(size_t n, std::mt19937& rng, float lo, float hi) {
  std::uniform_real_distribution<float> dist(lo, hi);
  std::vector<float> v(n);
  for (float& x : v) x = dist(rng);
  return v;
}

inline std::vector<float> RandomBinary(size_t n, std::mt19937& rng, double p) {
  std::bernoulli_distribution dist(p);
  std::vector<float> v(n);
  for (float& x : v) x = dist(rng) ? 1.f : 0.f;
  return v;
}

inline ir::Tensor RandomTensor(std::vector<int64_t> shape, std::mt19937& rng, float scale) {
  size_t n = 1;
  for (int64_t d : shape) n *= static_cast<size_t>(d);
  return MakeTensor(std::move(shape), RandomValues(n, rng, -scale, scale));
}

// Both directions of every undirected pair.
inline ir::EdgeList Undirected(const std::vector<std::pair<uint32_t, uint32_t>>& pairs) {
  ir::EdgeList edges;
  for (auto [a, b] : pairs) {
    edges.source.insert(edges.source.end(), {a, b});
    edges.target.insert(edges.target.end(), {b, a});
  }
  return edges;
}

// A ring over n taxels plus chords i - i+3: connected, with unequal degrees.
inline ir::EdgeList RingWithChords(uint32_t n) {
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
  for (uint32_t i = 0; i < n; ++i) pairs.push_back({i, (i + 1) % n});
  for (uint32_t i = 0; i + 3 < n; i += 2) pairs.push_back({i, i + 3});
  return Undirected(pairs);
}

// A defined op's scalar fields from a table, for building defined ops in code.
class TableFields final : public ir::FieldReader {
 public:
  TableFields(std::map<std::string, uint32_t> numbers, std::map<std::string, std::string> strings = {})
      : numbers_(std::move(numbers)), strings_(std::move(strings)) {}
  uint32_t Uint32(const char* field) override { return numbers_.count(field) ? numbers_.at(field) : 0; }
  bool Bool(const char* field) override { return Uint32(field) != 0; }
  std::string String(const char* field) override { return strings_.count(field) ? strings_.at(field) : ""; }

 private:
  std::map<std::string, uint32_t> numbers_;
  std::map<std::string, std::string> strings_;
};

// A ChebConv (PyG's ChebConv(in, out, K)) with random Theta_k and bias, on the sensor's graph
// or a named one.
inline ir::LayerKind RandomChebConv(uint32_t k, uint32_t in, uint32_t out, std::mt19937& rng,
                                    const std::string& graph = "", bool bias = true) {
  std::unique_ptr<ir::DefinedOp> op = ir::NewDefinedOp("cheb_conv");
  TableFields fields({{"k", k}, {"in_channels", in}, {"out_channels", out}}, {{"graph", graph}});
  op->ReadFields(fields);
  std::vector<ir::Tensor>& lins = op->tensors_of("lins");
  for (uint32_t i = 0; i < k; ++i) lins.push_back(RandomTensor({out, in}, rng, 1.f));
  if (bias) op->tensors_of("bias").push_back(RandomTensor({out}, rng, 0.5f));
  return ir::DefinedLayer(std::move(op));
}

// Builds a chain of layers, each reading the previous one (the first reads the input).
class ModelBuilder {
 public:
  ModelBuilder(uint32_t taxels, uint32_t channels, uint32_t time_bins, bool binary, uint32_t seed = 1)
      : rng_(seed), channels_(channels) {
    model_.ir_version = 1;
    model_.producer = "test";
    model_.name = "test_model";
    model_.sensor.name = "test sensor";
    model_.sensor.num_taxels = taxels;
    model_.sensor.graph = RingWithChords(taxels);
    model_.inputs = {ir::Input{"events", taxels, channels, time_bins, binary, true, 0, {}}};
    last_ = "events";
  }

  ModelBuilder& Graph(ir::GraphSpec graph) {
    model_.sensor.graph = std::move(graph);
    return *this;
  }
  ModelBuilder& Positions(std::vector<std::array<double, 3>> positions, int dims = 2) {
    model_.sensor.positions = std::move(positions);
    model_.sensor.position_dims = dims;
    return *this;
  }
  ModelBuilder& Cheb(const std::string& name, uint32_t k, uint32_t out) {
    ir::LayerKind conv = RandomChebConv(k, channels_, out, rng_);
    channels_ = out;
    return Add(name, std::move(conv));
  }
  ModelBuilder& Pool(const std::string& name, uint32_t window, uint32_t stride) {
    return Add(name, ir::TemporalMaxPool{window, stride});
  }
  ModelBuilder& Conv(const std::string& name, uint32_t k, uint32_t out, bool bias = true,
                     bool symmetric = true, bool self_loops = false) {
    ir::TagConv conv;
    conv.k = k;
    conv.in_channels = channels_;
    conv.out_channels = out;
    conv.symmetric_normalization = symmetric;
    conv.normalization_specified = true;
    conv.add_self_loops = self_loops;
    for (uint32_t h = 0; h <= k; ++h) conv.hop_weights.push_back(RandomTensor({out, channels_}, rng_, 1.f));
    if (bias) conv.bias = RandomTensor({out}, rng_, 0.5f);
    channels_ = out;
    return Add(name, std::move(conv));
  }
  // tdBN with alpha = 1, v_th = 0.5 and random statistics.
  ModelBuilder& BatchNorm(const std::string& name) {
    ir::BatchNorm bn;
    bn.channels = channels_;
    bn.eps = 1e-5f;
    bn.alpha = 1.f;
    bn.v_th = 0.5f;
    bn.gamma = MakeTensor({channels_}, RandomValues(channels_, rng_, 0.5f, 2.f));
    bn.beta = MakeTensor({channels_}, RandomValues(channels_, rng_, -0.3f, 0.5f));
    bn.running_mean = MakeTensor({channels_}, RandomValues(channels_, rng_, -0.5f, 0.5f));
    bn.running_var = MakeTensor({channels_}, RandomValues(channels_, rng_, 0.2f, 2.f));
    return Add(name, std::move(bn));
  }
  ModelBuilder& Lif(const std::string& name, ir::LifReset reset = ir::LifReset::kToZero,
                    float decay = 0.2f, float threshold = 0.5f) {
    return Add(name, ir::Lif{decay, threshold, reset});
  }
  ModelBuilder& Flatten(const std::string& name) {
    features_ = model_.inputs[0].taxels * channels_;
    return Add(name, ir::Flatten{});
  }
  // Weights uniform in +-2/sqrt(in): currents of order 1 for inputs of order 1.
  ModelBuilder& Linear(const std::string& name, uint32_t out) {
    const float scale = 2.f / std::sqrt(static_cast<float>(features_));
    ir::Linear linear{features_, out, RandomTensor({out, features_}, rng_, scale),
                      RandomTensor({out}, rng_, 0.5f), {}};
    features_ = out;
    return Add(name, std::move(linear));
  }
  ModelBuilder& SpikeRate(const std::string& name = "rate") { return Add(name, ir::SpikeRate{}); }
  ModelBuilder& Voting(const std::string& name, uint32_t classes, uint32_t group) {
    return Add(name, ir::Voting{classes, group});
  }

  // Starts a branch: the next layer reads `from`, which has `channels` per taxel (before a
  // flatten) or `features` values (after one).
  ModelBuilder& From(const std::string& from, uint32_t channels, uint32_t features = 0) {
    last_ = from;
    channels_ = channels;
    features_ = features;
    return *this;
  }
  // Joins `inputs` along the last axis; `channels` and `features` are what it emits.
  ModelBuilder& Concat(const std::string& name, std::vector<std::string> inputs, uint32_t channels,
                       uint32_t features = 0) {
    model_.layers.push_back(ir::Layer{name, std::move(inputs), ir::Concat{}});
    last_ = name;
    channels_ = channels;
    features_ = features;
    return *this;
  }

  ir::Model Build() const {
    ir::Model m = model_;
    m.output = last_;
    return m;
  }
  std::mt19937& rng() { return rng_; }

 private:
  ModelBuilder& Add(const std::string& name, ir::LayerKind kind) {
    model_.layers.push_back(ir::Layer{name, {last_}, std::move(kind)});
    last_ = name;
    return *this;
  }

  ir::Model model_;
  std::string last_;
  std::mt19937 rng_;
  uint32_t channels_ = 0;  // per taxel, before flatten
  uint32_t features_ = 0;  // after flatten
};

// A small SGCN-like network: [pool] -> TAGConv K=3 -> [tdBN] -> LIF -> FC -> LIF -> FC -> LIF -> rate.
struct SmallNetwork {
  uint32_t taxels = 10;
  uint32_t channels = 2;
  uint32_t time_bins = 20;
  bool binary = true;
  bool pool = false;
  uint32_t pool_window = 5, pool_stride = 2;
  bool batch_norm = false;
  uint32_t conv_out = 8;
  uint32_t classes = 6;
  ir::LifReset reset = ir::LifReset::kToZero;
  uint32_t seed = 7;

  ir::Model Build() const {
    ModelBuilder b(taxels, channels, time_bins, binary, seed);
    if (pool) b.Pool("compress", pool_window, pool_stride);
    b.Conv("conv1", 3, conv_out);
    if (batch_norm) b.BatchNorm("bn1");
    b.Lif("spike1", reset).Flatten("flatten").Linear("fc1", 16).Lif("spike2", reset);
    b.Linear("fc2", classes).Lif("spike3", reset).SpikeRate("rate");
    return b.Build();
  }
};

// Two branches joined before the readout, the shape of the SGCN paper's hybrid baselines: a
// TAGConv branch (conv -> LIF -> flatten -> fc -> LIF) and a fully connected branch on the
// flattened events (fc -> LIF), joined, then fc -> LIF -> rate. `pool` compresses the input
// first (both branches read the pooled events).
struct TwoBranchNetwork {
  uint32_t taxels = 8;
  uint32_t channels = 2;
  uint32_t time_bins = 16;
  bool binary = true;
  bool pool = false;
  uint32_t classes = 4;
  uint32_t seed = 5;

  ir::Model Build() const {
    ModelBuilder b(taxels, channels, time_bins, binary, seed);
    std::string source = "events";
    if (pool) {
      b.Pool("compress", 3, 2);
      source = "compress";
    }
    b.Conv("conv", 2, 4).Lif("conv_spike").Flatten("conv_flat").Linear("conv_fc", 12).Lif("conv_fc_spike");
    b.From(source, channels).Flatten("event_flat").Linear("event_fc", 10).Lif("event_fc_spike");
    b.Concat("join", {"conv_fc_spike", "event_fc_spike"}, 0, 22).Linear("fc_out", classes).Lif("out_spike");
    b.SpikeRate("rate");
    return b.Build();
  }
};

inline compiler::CompileResult Compile(const ir::Model& model, const compiler::CompileOptions& options = {}) {
  return Must(compiler::CompileModel(model, options), "compile");
}

inline executor::Executor MakeExecutor(const ir::Model& model, const compiler::CompileOptions& options = {}) {
  return Must(executor::Executor::Create(Compile(model, options).plan), "executor");
}

// [batch, taxels, channels, T]: 0/1 with probability p of an event, or uniform in [0, 1).
inline std::vector<float> RandomInput(const plan::InputSpec& in, uint32_t batch, uint32_t seed,
                                      double p = 0.3) {
  std::mt19937 rng(seed);
  const size_t n = size_t{batch} * in.width() * in.time_bins;
  return in.binary ? RandomBinary(n, rng, p) : RandomValues(n, rng, 0.f, 1.f);
}

inline std::vector<int64_t> BatchShape(const plan::InputSpec& in, uint32_t batch) {
  return {batch, in.taxels, in.channels, in.time_bins};
}

inline executor::BatchResult RunTraced(const executor::Executor& exec, const std::vector<float>& input,
                                       uint32_t batch, int threads = 1) {
  executor::BatchOptions options;
  options.trace = true;
  options.threads = threads;
  return Must(exec.RunBatch(input.data(), BatchShape(exec.plan().inputs[0], batch), options), "run");
}

inline std::vector<size_t> LifSteps(const plan::Plan& plan) {
  std::vector<size_t> steps;
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    if (std::holds_alternative<plan::LifOp>(plan.steps[i].op)) steps.push_back(i);
  }
  return steps;
}

template <class Op>
size_t FirstStep(const plan::Plan& plan) {
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    if (std::holds_alternative<Op>(plan.steps[i].op)) return i;
  }
  ADD_FAILURE() << "no such step in the plan";
  return 0;
}

// The first layer of kind T in the model (nullptr when there is none).
template <class T>
const T* FindLayer(const ir::Model& model, std::string* name = nullptr) {
  for (const ir::Layer& l : model.layers) {
    if (const auto* k = std::get_if<T>(&l.kind)) {
      if (name) *name = l.name;
      return k;
    }
  }
  return nullptr;
}

inline const ir::Layer* LayerNamed(const ir::Model& model, const std::string& name) {
  for (const ir::Layer& l : model.layers) {
    if (l.name == name) return &l;
  }
  return nullptr;
}

// Largest |a - b| over two equally long vectors (fails on a size mismatch).
inline double MaxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  double worst = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
    worst = std::max(worst, std::fabs(double{a[i]} - double{b[i]}));
  }
  return worst;
}

// Total spikes of a traced LIF step, to check a comparison is not vacuous.
inline uint64_t TotalSpikes(const executor::StepTrace& trace) {
  uint64_t total = 0;
  for (uint32_t c : trace.spike_counts) total += c;
  return total;
}

}  // namespace taxel::testing
