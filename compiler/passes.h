// The compiler's passes, one per file, each a function from IR to IR. pipeline.cc is the one
// place that orders them.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "ir/defined_op.h"
#include "ir/model.h"
#include "ir/validate.h"
#include "plan/plan.h"
#include "support/status.h"

namespace taxel::compiler {

// What the passes print (evaluation-order costs, folds, fusions) for `taxel compile -v`.
using PassLog = std::vector<std::string>;

// expand_defined_ops.cc: replaces each defined op (ir/defined_op.h) by its definition, first
// of all passes, carrying `tensors` (kMixed for inference; kOwn for the trainers, which mix them
// themselves).
Status ExpandDefinedOps(ir::Model& model, ir::DefinitionTensors tensors, PassLog& log);

// materialize_graph.cc: replaces a knn or mst rule by the explicit edge list it builds.
Status MaterializeGraph(ir::Model& model, PassLog& log);
Expected<ir::EdgeList> BuildKnnEdges(const ir::Sensor& sensor, uint32_t k);
Expected<ir::EdgeList> BuildMstEdges(const ir::Sensor& sensor, uint32_t root, double radius);

// normalize_graph.cc: precomputes each TAGConv's propagation operator P with CXSparse.
Status NormalizeGraph(ir::Model& model, PassLog& log);

// fold_batch_norm.cc: an inference-time (t)dBN right after a TAGConv becomes part of its
// weights and bias.
Status FoldBatchNorm(ir::Model& model, PassLog& log);

// fuse_pool_into_conv.cc: a temporal max-pool feeding a TAGConv is read through by the conv.
Status FusePoolIntoConv(ir::Model& model, PassLog& log);

// choose_conv_order.cc: picks each TAGConv's evaluation order by an operation-count cost.
struct ConvCostModel {
  double expected_input_density = 0.08;  // fraction of input bins with an event (EvTouch: ~0.076)
  uint64_t max_event_column_bytes = uint64_t{64} << 20;
  uint64_t l1_bytes = uint64_t{32} << 10;  // tables larger than this stream from L2 or beyond
};
struct ConvCosts {
  // Operations per time step (multiply-adds, adds, and floats streamed from beyond L1); -1: n/a.
  double hops_on_inputs = 0, hops_on_outputs = 0, event_columns = -1;
};
ConvCosts EstimateConvCosts(const ir::TagConv& conv, uint32_t nodes, bool binary_input,
                            const ConvCostModel& model);
// Dense tables the compiler builds (P^k in double while lowering, P^k columns, event columns)
// stay below this.
inline constexpr double kMaxDenseTableBytes = double{uint64_t{256} << 20};
// Whether normalize_graph kept every power P^2..P^K that a dense per-event table is built from.
bool HasAllPowers(const ir::TagConv& conv);
// Bytes of the dense P^0..P^K in double that lowering builds those tables from.
double PowersBytes(const ir::TagConv& conv, uint32_t nodes);
// Whether lowering gives a hops-on-inputs conv the dense P^k columns its event-driven kernel
// reads (binary input); without them it propagates through the sparse P on every step.
bool HopColumnsFit(const ir::TagConv& conv, uint32_t nodes);
Status ChooseConvOrder(ir::Model& model, const ConvCostModel& costs, PassLog& log);

// materialize_hypergraphs.cc: every hyperedge becomes an explicit, sorted taxel list (patch
// membership and one-hyperedge-per-patch rules resolved).
Status MaterializeHypergraphs(ir::Model& model, PassLog& log);

// build_graph_operators.cc: each hypergraph or GCN conv's normalized operator, with CXSparse.
Status BuildGraphOperators(ir::Model& model, PassLog& log);

// choose_propagation.cc: each static graph conv's operator form and Theta order by cost.
struct PropagationCostModel {
  // Relative cost of one multiply-add: a dense GEMM runs several per cycle, a sparse row
  // gathers an index and a value per entry and adds one channel row.
  double dense_multiply_add = 1.0;
  double sparse_multiply_add = 3.0;
  uint32_t max_dense_nodes = 8192;  // a dense G of more nodes is never built
};
struct PropagationCosts {
  uint32_t channels = 0;  // propagated: min(in, out)
  double gemm = 0;        // X Theta^T, the same for every choice
  double factored = -1, sparse = 0, dense = -1;  // -1: not available
};
PropagationCosts EstimatePropagationCosts(const ir::GraphOperator& op, uint32_t in_channels,
                                          uint32_t out_channels, const PropagationCostModel& model);
Status ChoosePropagation(ir::Model& model, const PropagationCostModel& cost_model,
                         std::optional<ir::PropagationForm> force_form, std::optional<bool> force_theta_first,
                         PassLog& log);

// fuse_epilogue.cc: ReLU / sigmoid and feature max-pool become the producer's epilogue.
Status FuseEpilogue(ir::Model& model, PassLog& log);

// lint_model.cc: warnings about what is legal but almost surely a mistake (K = 0, a sensor
// without edges under a graph conv, a pool stride longer than its input), on the validated model
// with `graph_edges` directed edges once its graph is materialized.
std::vector<std::string> LintModel(const ir::Model& model, const ir::ModelAnalysis& analysis, size_t graph_edges);

// quantize_weights.cc, on the lowered plan: linear and fully connected weights in bf16 or int8
// (plan/plan.h, LowPrecisionWeights). `all` applies to every such layer whose f32 weights exceed
// `min_bytes`: a smaller matrix stays in cache, so narrowing it saves little time and costs
// agreement (a spiking net's narrow late layers decide which neurons fire). `layers` name
// layers outright, whatever their size.
struct PrecisionChoice {
  plan::WeightPrecision all = plan::WeightPrecision::kF32;
  uint64_t min_bytes = uint64_t{256} << 10;
  std::vector<std::pair<std::string, plan::WeightPrecision>> layers;
  bool all_f32() const { return all == plan::WeightPrecision::kF32 && layers.empty(); }
};
// "int8", "bf16,fc3=f32": a precision for every layer, then LAYER=PRECISION overrides.
Expected<PrecisionChoice> ParsePrecisionChoice(const std::string& text);
// Names a layer that is not in the plan, or holds no weight matrix: an error, the plan unchanged.
Status QuantizeWeights(plan::Plan& plan, const PrecisionChoice& choice, PassLog& log);

}  // namespace taxel::compiler
