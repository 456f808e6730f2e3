// The normalized operators of static graph convs, with CXSparse: a hypergraph's
// G = left * right (left = Dv^-1/2 H, right = W Be^-1 H^T Dv^-1/2, or PyG's D^-1 H and
// Be^-1 H^T), kept both factored and as the explicit product; GCN's D^-1/2 (A + I) D^-1/2.
#include <algorithm>
#include <cmath>
#include <tuple>
#include <map>
#include <memory>

#include "compiler/cxsparse.h"
#include "compiler/passes.h"

namespace taxel::compiler {
namespace {

// 1/x, with 1/0 -> 0: a taxel in no hyperedge (or an empty hyperedge) passes nothing on.
double InverseOrZero(double x) { return x > 0 ? 1.0 / x : 0.0; }

Expected<ir::GraphOperator> HypergraphOperator(const ir::Hypergraph& graph, uint32_t n,
                                               ir::HypergraphNormalization normalization) {
  const size_t e_count = graph.hyperedges.size();
  std::vector<double> node_degree(n, 0.0), edge_size(e_count, 0.0);
  for (size_t e = 0; e < e_count; ++e) {
    const ir::Hyperedge& edge = graph.hyperedges[e];
    edge_size[e] = static_cast<double>(edge.taxels.size());
    for (uint32_t v : edge.taxels) node_degree[v] += edge.weight;  // Dv = H w
  }
  // G has at most sum |e|^2 nonzeros (and never more than n^2); bounded before CXSparse
  // multiplies, since one hyperedge of every taxel would make G dense.
  constexpr double kMaxOperatorNonzeros = static_cast<double>(uint64_t{1} << 26);
  double bound = 0;
  for (double size : edge_size) bound += size * size;
  bound = std::min(bound, static_cast<double>(n) * n);
  if (bound > kMaxOperatorNonzeros) {
    return Status::Error("hypergraph '" + graph.name + "': its operator G could have " +
                         std::to_string(static_cast<uint64_t>(bound)) + " nonzeros, over the " +
                         std::to_string(static_cast<uint64_t>(kMaxOperatorNonzeros)) +
                         " limit (hyperedges too large for this many taxels)");
  }
  const bool symmetric = normalization == ir::HypergraphNormalization::kSymmetric;
  std::vector<std::tuple<uint32_t, uint32_t, double>> left, right;
  for (size_t e = 0; e < e_count; ++e) {
    const ir::Hyperedge& edge = graph.hyperedges[e];
    const double be = InverseOrZero(edge_size[e]);
    for (uint32_t v : edge.taxels) {
      const uint32_t col = static_cast<uint32_t>(e);
      if (symmetric) {
        const double dv = std::sqrt(InverseOrZero(node_degree[v]));
        left.emplace_back(v, col, dv);                          // Dv^-1/2 H
        right.emplace_back(col, v, double{edge.weight} * be * dv);  // W Be^-1 H^T Dv^-1/2
      } else {
        // What torch_geometric's HypergraphConv computes: w only in D, no W between the products.
        left.emplace_back(v, col, InverseOrZero(node_degree[v]));  // D^-1 H
        right.emplace_back(col, v, be);                             // Be^-1 H^T
      }
    }
  }
  const uint32_t e32 = static_cast<uint32_t>(e_count);
  TAXEL_ASSIGN_OR_RETURN(CsMatrix l, Compress(n, e32, left));
  TAXEL_ASSIGN_OR_RETURN(CsMatrix r, Compress(e32, n, right));
  CsMatrix g(cs_di_multiply(l.get(), r.get()));
  if (!g) return Status::Error("out of memory multiplying the hypergraph operator");
  ir::GraphOperator op;
  op.nodes = n;
  op.factorable = true;
  TAXEL_ASSIGN_OR_RETURN(op.left, ToRows(l.get()));
  TAXEL_ASSIGN_OR_RETURN(op.right, ToRows(r.get()));
  TAXEL_ASSIGN_OR_RETURN(op.g, ToRows(g.get()));
  return op;
}

// As torch_geometric's gcn_norm: self loops replace any in the list (add_remaining_self_loops),
// the degree counts incoming edges, duplicates add up; G[i][j] = d_i^-1/2 d_j^-1/2 per edge j -> i.
Expected<ir::GraphOperator> GcnOperator(const ir::EdgeList& edges, uint32_t n, bool self_loops) {
  std::vector<std::tuple<uint32_t, uint32_t, double>> entries;
  for (size_t e = 0; e < edges.source.size(); ++e) {
    if (self_loops && edges.source[e] == edges.target[e]) continue;
    entries.emplace_back(edges.target[e], edges.source[e], 1.0);
  }
  if (self_loops) for (uint32_t i = 0; i < n; ++i) entries.emplace_back(i, i, 1.0);
  std::vector<double> degree(n, 0.0);
  for (const auto& [target, source, w] : entries) degree[target] += w;
  for (auto& [target, source, w] : entries) {
    w = std::sqrt(InverseOrZero(degree[target])) * std::sqrt(InverseOrZero(degree[source]));
  }
  TAXEL_ASSIGN_OR_RETURN(CsMatrix g, Compress(n, n, entries));
  ir::GraphOperator op;
  op.nodes = n;
  op.factorable = false;
  TAXEL_ASSIGN_OR_RETURN(op.g, ToRows(g.get()));
  return op;
}

}  // namespace

Status BuildGraphOperators(ir::Model& model, PassLog& log) {
  const uint32_t n = model.sensor.num_taxels;
  std::map<std::pair<std::string, int>, ir::GraphOperator> hypergraph_ops;
  std::map<bool, ir::GraphOperator> gcn_ops;  // by self loops
  for (ir::Layer& layer : model.layers) {
    if (auto* conv = std::get_if<ir::HypergraphConv>(&layer.kind)) {
      if (conv->op) continue;
      const ir::Hypergraph* graph = model.sensor.FindHypergraph(conv->hypergraph);
      if (!graph || !graph->patches_resolved()) {
        return Status::Error("build_graph_operators: layer '" + layer.name + "': hypergraph '" +
                             conv->hypergraph + "' must be materialized first");
      }
      // Layers over the same hypergraph and normalization share one operator: built once.
      const auto key = std::make_pair(conv->hypergraph, static_cast<int>(conv->normalization));
      auto cached = hypergraph_ops.find(key);
      if (cached == hypergraph_ops.end()) {
        auto built = HypergraphOperator(*graph, n, conv->normalization);
        if (!built.ok()) return built.status().WithContext("layer '" + layer.name + "'");
        cached = hypergraph_ops.emplace(key, std::move(built).value()).first;
      }
      Expected<ir::GraphOperator> op = cached->second;
      log.push_back("build_graph_operators: " + layer.name + ": hypergraph " + graph->name + " (" +
                    std::to_string(graph->hyperedges.size()) + " hyperedges), " +
                    (conv->normalization == ir::HypergraphNormalization::kPyg ? "PyG D^-1 H Be^-1 H^T"
                                                                               : "Dv^-1/2 H W Be^-1 H^T Dv^-1/2") +
                    ": factors " + std::to_string(op->left.nonzeros()) + " + " +
                    std::to_string(op->right.nonzeros()) + " nonzeros, G " + std::to_string(op->g.nonzeros()) +
                    " nonzeros");
      conv->op = std::move(op).value();
    } else if (auto* gcn = std::get_if<ir::GcnConv>(&layer.kind)) {
      if (gcn->op) continue;
      const auto* edges = std::get_if<ir::EdgeList>(&model.sensor.graph);
      if (!edges) return Status::Error("build_graph_operators: the graph must be materialized first");
      auto cached = gcn_ops.find(gcn->self_loops);
      if (cached == gcn_ops.end()) {
        auto built = GcnOperator(*edges, n, gcn->self_loops);
        if (!built.ok()) return built.status().WithContext("layer '" + layer.name + "'");
        cached = gcn_ops.emplace(gcn->self_loops, std::move(built).value()).first;
      }
      Expected<ir::GraphOperator> op = cached->second;
      log.push_back("build_graph_operators: " + layer.name + ": GCN D^-1/2 (A" + (gcn->self_loops ? " + I" : "") +
                    ") D^-1/2: G " + std::to_string(op->g.nonzeros()) + " nonzeros");
      gcn->op = std::move(op).value();
    }
  }
  return Status::Ok();
}

}  // namespace taxel::compiler
