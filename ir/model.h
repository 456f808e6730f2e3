// The in-memory IR: a tactile graph network with every tensor resolved. The protobuf schema is
// read into this once (model_import.cc) and written back once (model_export.cc); validation and
// every compiler pass work on these structs only.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "support/tensor_io.h"

namespace taxel::ir {

// The newest model-file version this build reads.
inline constexpr uint32_t kCurrentIrVersion = 3;

struct EdgeList {
  std::vector<uint32_t> source;
  std::vector<uint32_t> target;
};
struct KnnRule {
  uint32_t k = 0;
};
struct MstRule {
  uint32_t root = 0;
  double radius = 0.0;
};
using GraphSpec = std::variant<std::monostate, EdgeList, KnnRule, MstRule>;

// A graph over the taxels besides the sensor's own, which a TAGConv can name.
struct NamedGraph {
  std::string name;
  GraphSpec graph;
};

// A named group of taxels (a skin patch), row-major when rows x cols is given.
struct Patch {
  std::string name;
  std::vector<uint32_t> taxels;
  uint32_t rows = 0, cols = 0;
};

// A hyperedge: the union of `taxels` and of the taxels of `patches` (resolved into `taxels`,
// sorted and unique, by the materialize_hypergraphs pass).
struct Hyperedge {
  std::string name;
  std::string description;
  std::vector<uint32_t> taxels;
  std::vector<std::string> patches;
  float weight = 1.f;
};

struct Hypergraph {
  std::string name;
  std::string description;
  bool hyperedge_per_patch = false;
  std::vector<Hyperedge> hyperedges;

  // Whether every hyperedge is an explicit taxel list (after materialize_hypergraphs).
  bool patches_resolved() const {
    if (hyperedge_per_patch) return false;
    for (const Hyperedge& e : hyperedges) if (!e.patches.empty()) return false;
    return true;
  }
};

struct Sensor {
  std::string name;
  uint32_t num_taxels = 0;
  int position_dims = 0;  // 0 (no positions), 2 or 3
  std::vector<std::array<double, 3>> positions;
  GraphSpec graph;
  std::vector<Patch> patches;
  std::vector<Hypergraph> hypergraphs;
  std::vector<NamedGraph> graphs;

  const Hypergraph* FindHypergraph(const std::string& name) const {
    for (const Hypergraph& h : hypergraphs) if (h.name == name) return &h;
    return nullptr;
  }
  // The graph called `name`; the empty name is the sensor's own graph. Null when none is.
  const GraphSpec* FindGraph(const std::string& graph_name) const {
    if (graph_name.empty()) return &graph;
    for (const NamedGraph& g : graphs) if (g.name == graph_name) return &g.graph;
    return nullptr;
  }
  GraphSpec* FindGraph(const std::string& graph_name) {
    return const_cast<GraphSpec*>(static_cast<const Sensor*>(this)->FindGraph(graph_name));
  }
};

// A per-taxel input [taxels, channels] (per time bin for spiking models), or a feature vector
// [features] (taxels == 0), e.g. joint angles.
struct Input {
  std::string name;
  uint32_t taxels = 0;
  uint32_t channels = 0;
  uint32_t time_bins = 0;
  bool binary = false;
  bool kind_specified = false;
  uint32_t features = 0;
  std::vector<std::string> fields;  // data-folder fields joined into it; empty: {name}
};

// A tensor as it came from the file: declared shape and values (inline or loaded).
struct Tensor {
  std::vector<int64_t> shape;
  std::vector<float> values;
  std::string origin;  // "inline" or "weights.safetensors:fc1.weight", for messages
  bool present = false;
};

struct TemporalMaxPool {
  uint32_t window = 0;
  uint32_t stride = 0;

  // Output steps from `steps` inputs: floor((T - window) / stride) + 1, no padding.
  uint32_t output_steps(uint32_t steps) const { return steps < window ? 0 : (steps - window) / stride + 1; }
};

// A sparse matrix in CSR form (double values), rows x cols, each row's columns ascending: the
// operators the compiler's passes compute (graph propagation P and its powers, hypergraph
// factors and G); lowering rounds them into plan::CsrMatrix.
struct SparseMatrix {
  uint32_t rows = 0, cols = 0;
  std::vector<uint32_t> row_begin;  // rows + 1
  std::vector<uint32_t> column;
  std::vector<double> value;
  size_t nonzeros() const { return column.size(); }
};

enum class ConvOrder {
  kUnchosen,
  kHopsOnInputs,   // Z_k = P^k X, out = sum_k Z_k W_k^T: cheap when in_channels is small
  kHopsOnOutputs,  // Y_k = X W_k^T, out = Y_0 + P(Y_1 + P(Y_2 + ...)): cheap when out < in
  kEventColumns,   // binary X: out = sum over active inputs of a precomputed operator column
};
const char* ConvOrderName(ConvOrder order);

struct TagConv {
  uint32_t k = 0;
  uint32_t in_channels = 0;
  uint32_t out_channels = 0;
  bool symmetric_normalization = true;
  bool normalization_specified = false;
  bool add_self_loops = false;
  // Self loops of the graph left out of A (PyG's ChebConv removes them; TAGConv keeps them). Set
  // only by a definition (ir/ops/cheb_conv.cc); the model format has no such field.
  bool drop_self_loops = false;
  std::string graph;                // a named graph of the sensor; empty: the sensor's graph
  std::vector<Tensor> hop_weights;  // K+1 of [out, in]
  Tensor bias;                      // [out] or absent

  // Filled in by compiler passes.
  std::optional<SparseMatrix> propagation;  // P (out = P x), n x n, rows = target taxels
  // P^2 .. P^K, for the dense per-event tables; empty when K < 2 or they would be too large.
  std::vector<SparseMatrix> propagation_powers;
  std::optional<TemporalMaxPool> fused_input_pool;  // fuse_pool_into_conv
  bool folded_batch_norm = false;                   // fold_batch_norm
  ConvOrder order = ConvOrder::kUnchosen;           // choose_conv_order
};

struct BatchNorm {
  uint32_t channels = 0;
  float eps = 0.f;
  float alpha = 0.f;
  float v_th = 0.f;
  Tensor gamma, beta, running_mean, running_var;

  // Inference-time y = scale(c) * (x - running_mean[c]) + beta[c], in double.
  double scale(uint32_t c) const {
    return double{alpha} * v_th * gamma.values[c] / std::sqrt(double{running_var.values[c]} + eps);
  }
};

enum class LifReset { kUnspecified, kToZero, kSubtract };
struct Lif {
  float decay = 0.f;
  float threshold = 0.f;
  LifReset reset = LifReset::kUnspecified;
};

// What a static producer (graph conv, linear) applies to its own output before writing it:
// bias is always part of the producer; then the activation, then a feature max-pool.
// Filled by the fuse_epilogue pass; authored layers have none.
enum class Activation { kNone, kRelu, kSigmoid };
const char* ActivationName(Activation activation);
struct Epilogue {
  Activation activation = Activation::kNone;
  uint32_t pool_ratio = 1;  // 1: no pooling
  std::vector<std::string> fused_layers;  // the layers it replaced, for messages
};

struct Linear {
  uint32_t in_features = 0;
  uint32_t out_features = 0;
  Tensor weight;  // [out, in]
  Tensor bias;    // [out] or absent
  Epilogue epilogue;  // static models only
};

struct Flatten {};
struct SpikeRate {};
struct Voting {
  uint32_t num_classes = 0;
  uint32_t group_size = 0;
};


// How a static graph conv propagates: G = left * right (two sparse products), G explicit and
// sparse, or G dense. Chosen by choose_propagation.
enum class PropagationForm { kUnchosen, kFactored, kSparse, kDense };
const char* PropagationFormName(PropagationForm form);

// The normalized operator of a static graph conv (build_graph_operators), and how to apply it.
struct GraphOperator {
  uint32_t nodes = 0;
  SparseMatrix left;   // factored: [nodes x hyperedges] (GCN: none, left is G)
  SparseMatrix right;  // factored: [hyperedges x nodes]
  SparseMatrix g;      // explicit G [nodes x nodes]
  bool factorable = false;  // a hypergraph operator (GCN has no factored form)
  PropagationForm form = PropagationForm::kUnchosen;
  bool theta_first = true;  // G (X Theta^T) rather than (G X) Theta^T
};

enum class HypergraphNormalization { kUnspecified, kSymmetric, kPyg };
struct HypergraphConv {
  std::string hypergraph;
  uint32_t in_channels = 0;
  uint32_t out_channels = 0;
  HypergraphNormalization normalization = HypergraphNormalization::kUnspecified;
  Tensor weight;  // [out, in]
  Tensor bias;    // [out] or absent
  // Filled in by compiler passes.
  std::optional<GraphOperator> op;
  Epilogue epilogue;
};

struct GcnConv {
  uint32_t in_channels = 0;
  uint32_t out_channels = 0;
  bool self_loops = true;
  Tensor weight;  // [out, in]
  Tensor bias;    // [out] or absent
  std::optional<GraphOperator> op;
  Epilogue epilogue;
};

struct Relu {};
struct Sigmoid {};
struct FeatureMaxPool {
  uint32_t ratio = 0;
};
struct Concat {};

// An op defined as another op of the set with mixed tensors (ir/defined_op.h), e.g. ChebConv.
class DefinedOp;
class DefinedLayer {
 public:
  explicit DefinedLayer(std::unique_ptr<DefinedOp> op);
  DefinedLayer(const DefinedLayer& other);
  DefinedLayer& operator=(const DefinedLayer& other);
  DefinedLayer(DefinedLayer&&) noexcept;
  DefinedLayer& operator=(DefinedLayer&&) noexcept;
  ~DefinedLayer();
  DefinedOp& op() { return *op_; }
  const DefinedOp& op() const { return *op_; }

 private:
  std::unique_ptr<DefinedOp> op_;
};

using LayerKind = std::variant<std::monostate, TemporalMaxPool, TagConv, BatchNorm, Lif, Linear,
                               Flatten, SpikeRate, Voting, HypergraphConv, GcnConv, Relu, Sigmoid,
                               FeatureMaxPool, Concat, DefinedLayer>;
const char* LayerKindName(const LayerKind& kind);
// Layers that only static (one frame per sample) models have.
bool IsStaticOnly(const LayerKind& kind);
// Layers that only spiking (time-stepped) models have.
bool IsSpikingOnly(const LayerKind& kind);
// The epilogue of a layer that has one (hypergraph conv, GCN conv, linear), else null.
Epilogue* EpilogueOf(LayerKind& kind);
const Epilogue* EpilogueOf(const LayerKind& kind);
// Calls fn on every tensor a layer holds: weights, biases, statistics, a defined op's own.
void ForEachTensor(LayerKind& kind, const std::function<void(Tensor&)>& fn);
void ForEachTensor(const LayerKind& kind, const std::function<void(const Tensor&)>& fn);
// What the compiler put into a layer, as a phrase ("a temporal pool is fused into it"), or null
// for an authored layer: the fields the passes fill that an authored model never has.
const char* CompilerResultIn(const LayerKind& kind);

struct Layer {
  std::string name;
  std::vector<std::string> inputs;  // layer or model-input names, in order
  LayerKind kind;
};

enum class Execution { kSpiking, kStatic };

struct Model {
  std::string source_path;  // the file it was read from, for messages
  uint32_t ir_version = 0;
  std::string producer;
  std::string name;
  std::string description;
  Execution execution = Execution::kSpiking;
  Sensor sensor;
  std::vector<Input> inputs;
  std::vector<Layer> layers;
  std::string output;
  uint32_t num_classes = 0;

  bool is_static() const { return execution == Execution::kStatic; }
  const Input* FindInput(const std::string& input_name) const {
    for (const Input& i : inputs) if (i.name == input_name) return &i;
    return nullptr;
  }
};

// The shape of what a layer emits at each time step, and over how many steps.
struct ValueShape {
  std::vector<uint32_t> dims;  // per step: [taxels, channels] or [features]
  uint32_t time_steps = 0;     // 0 once time is reduced (SpikeRate, Voting)
  bool binary = false;         // every value is 0 or 1 (spikes)

  bool has_time() const { return time_steps > 0; }
  uint64_t elements() const;
  std::string ToString() const;
};

}  // namespace taxel::ir
