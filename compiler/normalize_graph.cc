#include <cmath>
#include <memory>

#include "compiler/cxsparse.h"
#include "compiler/passes.h"

namespace taxel::compiler {
namespace {

// P = D^-1/2 A D^-1/2 (or A), rows = targets, as PyG's gcn_norm: the degree of a taxel counts
// its incoming edges (with self loops when asked), duplicate edges add up, and a taxel of
// degree 0 gets no messages.
Expected<ir::SparseMatrix> BuildOperator(const ir::EdgeList& edges, uint32_t n, bool symmetric,
                                         bool self_loops, bool drop_self_loops) {
  const size_t nnz = edges.source.size() + (self_loops ? n : 0);
  CsMatrix triplets(cs_di_spalloc(n, n, static_cast<int>(nnz), 1, 1));
  if (!triplets) return Status::Error("out of memory building the adjacency matrix");
  for (size_t e = 0; e < edges.source.size(); ++e) {
    // Replaced by the loop below, or dropped.
    if ((self_loops || drop_self_loops) && edges.source[e] == edges.target[e]) continue;
    cs_di_entry(triplets.get(), static_cast<int>(edges.target[e]), static_cast<int>(edges.source[e]), 1.0);
  }
  if (self_loops) {
    for (uint32_t i = 0; i < n; ++i) cs_di_entry(triplets.get(), static_cast<int>(i), static_cast<int>(i), 1.0);
  }
  CsMatrix adjacency(cs_di_compress(triplets.get()));
  if (!adjacency || !cs_di_dupl(adjacency.get())) return Status::Error("out of memory compressing the adjacency matrix");

  cs_di* a = adjacency.get();  // compressed columns: column = source, row index = target
  std::vector<double> degree(n, 0.0);
  for (int j = 0; j < a->n; ++j) {
    for (int p = a->p[j]; p < a->p[j + 1]; ++p) degree[a->i[p]] += a->x[p];
  }
  if (symmetric) {
    for (int j = 0; j < a->n; ++j) {
      for (int p = a->p[j]; p < a->p[j + 1]; ++p) {
        const double dj = degree[j], di = degree[a->i[p]];
        a->x[p] = (dj > 0 && di > 0) ? a->x[p] / std::sqrt(dj) / std::sqrt(di) : 0.0;
      }
    }
  }
  return ToRows(a);
}

// P^2 .. P^K by repeated sparse products, while their nonzeros stay within a budget (on a
// large, well-connected skin P^K fills in towards n^2, and then nothing downstream wants it).
std::vector<ir::SparseMatrix> BuildPowers(const ir::SparseMatrix& p, uint32_t hops) {
  constexpr uint64_t kMaxPowerNonzeros = uint64_t{1} << 24;
  std::vector<ir::SparseMatrix> powers;
  if (hops < 2) return powers;
  const uint32_t n = p.rows;
  CsMatrix base = ToColumns(p);
  if (!base) return powers;
  CsMatrix current(cs_di_multiply(base.get(), base.get()));
  uint64_t nonzeros = 0;
  for (uint32_t k = 2; k <= hops && current; ++k) {
    nonzeros += static_cast<uint64_t>(current->p[n]);
    if (nonzeros > kMaxPowerNonzeros) return {};
    auto power = ToRows(current.get());
    if (!power.ok()) return {};
    powers.push_back(std::move(power).value());
    if (k < hops) current.reset(cs_di_multiply(current.get(), base.get()));
  }
  if (powers.size() != hops - 1) return {};  // out of memory on the way
  return powers;
}

}  // namespace

Status NormalizeGraph(ir::Model& model, PassLog& log) {
  for (ir::Layer& layer : model.layers) {
    auto* conv = std::get_if<ir::TagConv>(&layer.kind);
    if (!conv || conv->propagation) continue;
    const ir::GraphSpec* graph = model.sensor.FindGraph(conv->graph);  // validation: it exists
    const auto* edges = graph ? std::get_if<ir::EdgeList>(graph) : nullptr;
    if (!edges) return Status::Error("normalize_graph: the graph must be materialized first");
    auto op = BuildOperator(*edges, model.sensor.num_taxels, conv->symmetric_normalization,
                            conv->add_self_loops, conv->drop_self_loops);
    if (!op.ok()) return op.status().WithContext("layer '" + layer.name + "'");
    log.push_back("normalize_graph: " + layer.name + (conv->graph.empty() ? "" : " on graph '" + conv->graph + "'") +
                  ": P " + std::to_string(op->rows) + "x" +
                  std::to_string(op->cols) + ", " + std::to_string(op->column.size()) +
                  " nonzeros" + (conv->symmetric_normalization ? ", D^-1/2 A D^-1/2" : ", A") +
                  (conv->add_self_loops ? " with self loops" : ""));
    conv->propagation_powers = BuildPowers(*op, conv->k);
    if (conv->k >= 2) {
      size_t nonzeros = 0;
      for (const ir::SparseMatrix& power : conv->propagation_powers) nonzeros += power.column.size();
      log.back() += conv->propagation_powers.empty()
                        ? "; P^2..P^K not kept (over the size budget)"
                        : "; P^2..P^" + std::to_string(conv->k) + ": " + std::to_string(nonzeros) + " nonzeros";
    }
    conv->propagation = std::move(op).value();
  }
  return Status::Ok();
}

}  // namespace taxel::compiler
