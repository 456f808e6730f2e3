// Validation of a model's sensor: its taxels, patches, hypergraphs and graphs.
#include <cmath>
#include <set>
#include <string>

#include "ir/validate.h"
#include "ir/validation_messages.h"

namespace taxel::ir::validation {
namespace {

// `graph` is the sensor's own or one of its named graphs; `prefix` names it in fields ("" or
// "graphs[1] 'knn6'.").
Status ValidateGraph(const Sensor& sensor, const GraphSpec& graph, const std::string& prefix, const Where& where,
                     bool graph_needed) {
  const uint32_t n = sensor.num_taxels;
  if (std::holds_alternative<std::monostate>(graph)) {
    if (!graph_needed) return Status::Ok();
    return where.Field(prefix.empty() ? "graph" : prefix + "rule",
                       "one of edges, knn or mst (a tag_conv or gcn_conv layer uses it)", "none");
  }
  if (const auto* edges = std::get_if<EdgeList>(&graph)) {
    if (edges->source.size() != edges->target.size()) {
      return where.Field(prefix + "edges", "as many targets as sources (" + Str(edges->source.size()) + ")",
                         Str(edges->target.size()) + " targets");
    }
    if (uint64_t{edges->source.size()} + n > kMaxGraphNonzeros) {
      return where.Field(prefix + "edges", "at most " + Str(kMaxGraphNonzeros) +
                                      " directed edges and taxels together (the graph operator's nonzeros, "
                                      "a self loop per taxel)",
                         Str(edges->source.size()) + " edges on " + Str(n) + " taxels");
    }
    for (size_t e = 0; e < edges->source.size(); ++e) {
      for (auto [name, v] : {std::pair{"source", edges->source[e]}, {"target", edges->target[e]}}) {
        if (v >= n) {
          return where.Field(prefix + "edges." + name + "[" + Str(e) + "]",
                             "a taxel index below " + Str(n), Str(v));
        }
      }
    }
    return Status::Ok();
  }
  if (sensor.positions.empty()) {
    return where.Field("positions", "taxel positions for a knn or mst graph rule" + (prefix.empty() ? "" : " (" + prefix.substr(0, prefix.size() - 1) + ")"), "none");
  }
  if (const auto* knn = std::get_if<KnnRule>(&graph)) {
    if (knn->k == 0 || knn->k >= n) {
      return where.Field(prefix + "knn.k", "1.." + Str(n - 1), Str(knn->k));
    }
    // Each taxel adds up to k pairs, two directed edges each: bounded like an edge list.
    const uint64_t max_k = (kMaxGraphNonzeros - n) / (uint64_t{2} * n);
    if (knn->k > max_k) {
      return where.Field(prefix + "knn.k", "at most " + Str(max_k) + " on " + Str(n) + " taxels (2 x taxels x k directed "
                         "edges and the taxels together at most " + Str(kMaxGraphNonzeros) + ")", Str(knn->k));
    }
  }
  if (const auto* mst = std::get_if<MstRule>(&graph)) {
    if (mst->root >= n) return where.Field(prefix + "mst.root", "a taxel index below " + Str(n), Str(mst->root));
    if (!(mst->radius >= 0.0) || !std::isfinite(mst->radius)) {
      return where.Field(prefix + "mst.radius", "a finite distance >= 0", Str(mst->radius));
    }
  }
  return Status::Ok();
}

Status ValidatePatches(const Sensor& sensor, const Where& where) {
  std::set<std::string> names;
  for (size_t p = 0; p < sensor.patches.size(); ++p) {
    const Patch& patch = sensor.patches[p];
    const std::string field = "patches[" + Str(p) + "]";
    if (patch.name.empty()) return where.Field(field + ".name", "a patch name", "an empty name");
    if (!names.insert(patch.name).second) {
      return where.Field(field + ".name", "a unique patch name", "'" + patch.name + "' used twice");
    }
    if (patch.taxels.empty()) return where.Field(field + " '" + patch.name + "'", "at least one taxel", "none");
    std::set<uint32_t> seen;
    for (size_t i = 0; i < patch.taxels.size(); ++i) {
      if (patch.taxels[i] >= sensor.num_taxels) {
        return where.Field(field + " '" + patch.name + "'.taxels[" + Str(i) + "]",
                           "a taxel index below " + Str(sensor.num_taxels), Str(patch.taxels[i]));
      }
      if (!seen.insert(patch.taxels[i]).second) {
        return where.Field(field + " '" + patch.name + "'.taxels[" + Str(i) + "]",
                           "each taxel once", "taxel " + Str(patch.taxels[i]) + " twice");
      }
    }
    if ((patch.rows != 0 || patch.cols != 0) && uint64_t{patch.rows} * patch.cols != patch.taxels.size()) {
      return where.Field(field + " '" + patch.name + "'.rows x cols",
                         Str(patch.taxels.size()) + " (its taxels)", Str(uint64_t{patch.rows} * patch.cols));
    }
  }
  return Status::Ok();
}

Status ValidateHypergraphs(const Sensor& sensor, const Where& where) {
  std::set<std::string> names;
  std::map<std::string, size_t> patch_size;
  for (const Patch& patch : sensor.patches) patch_size[patch.name] = patch.taxels.size();
  uint64_t incidence = 0;
  for (size_t g = 0; g < sensor.hypergraphs.size(); ++g) {
    const Hypergraph& graph = sensor.hypergraphs[g];
    const std::string field = "hypergraphs[" + Str(g) + "]";
    if (graph.name.empty()) return where.Field(field + ".name", "a hypergraph name", "an empty name");
    if (!names.insert(graph.name).second) {
      return where.Field(field + ".name", "a unique hypergraph name", "'" + graph.name + "' used twice");
    }
    const std::string at = "hypergraph '" + graph.name + "'";
    if (graph.hyperedge_per_patch && sensor.patches.empty()) {
      return where.Field(at + ".hyperedge_per_patch", "a sensor with patches", "no patches");
    }
    if (!graph.hyperedge_per_patch && graph.hyperedges.empty()) {
      return where.Field(at + ".hyperedges", "at least one hyperedge", "none");
    }
    if (graph.hyperedges.size() > kMaxHyperedges) {
      return where.Field(at + ".hyperedges", "at most " + Str(kMaxHyperedges), Str(graph.hyperedges.size()));
    }
    // hyperedge_per_patch adds one hyperedge per patch, named after it.
    std::set<std::string> edge_names;
    if (graph.hyperedge_per_patch) {
      for (const Patch& patch : sensor.patches) edge_names.insert(patch.name);
    }
    for (size_t e = 0; e < graph.hyperedges.size(); ++e) {
      const Hyperedge& edge = graph.hyperedges[e];
      const std::string he = at + ", hyperedges[" + Str(e) + "]" + (edge.name.empty() ? "" : " '" + edge.name + "'");
      if (!edge.name.empty() && !edge_names.insert(edge.name).second) {
        return where.Field(at + ", hyperedges[" + Str(e) + "].name",
                           graph.hyperedge_per_patch ? "a unique hyperedge name (or none), other than the patches'"
                                                     : "a unique hyperedge name (or none)",
                           "'" + edge.name + "' used twice");
      }
      if (!(edge.weight > 0.f) || !std::isfinite(edge.weight)) {
        return where.Field(he + ".weight", "a finite weight > 0", Str(double{edge.weight}));
      }
      std::set<uint32_t> listed;
      for (size_t i = 0; i < edge.taxels.size(); ++i) {
        if (edge.taxels[i] >= sensor.num_taxels) {
          return where.Field(he + ".taxels[" + Str(i) + "]", "a taxel index below " + Str(sensor.num_taxels),
                             Str(edge.taxels[i]) + " (no such taxel)");
        }
        if (!listed.insert(edge.taxels[i]).second) {
          return where.Field(he + ".taxels[" + Str(i) + "]", "each taxel once",
                             "taxel " + Str(edge.taxels[i]) + " twice");
        }
      }
      incidence += edge.taxels.size();
      std::set<std::string> listed_patches;
      for (const std::string& patch : edge.patches) {
        auto it = patch_size.find(patch);
        if (it == patch_size.end()) {
          return where.Field(he + ".patches", "the name of one of the sensor's patches", "'" + patch + "'");
        }
        if (!listed_patches.insert(patch).second) {
          return where.Field(he + ".patches", "each patch once", "'" + patch + "' twice");
        }
        incidence += it->second;
      }
      if (edge.taxels.empty() && edge.patches.empty()) {
        return where.Field(he, "at least one taxel or patch", "an empty hyperedge");
      }
    }
    if (incidence > kMaxIncidence) {
      return where.Field("hypergraphs", "at most " + Str(kMaxIncidence) + " (taxel, hyperedge) pairs in all",
                         "more");
    }
  }
  return Status::Ok();
}

}  // namespace

Status ValidateSensor(const Sensor& sensor, const Where& where, bool graph_needed) {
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
  TAXEL_RETURN_IF_ERROR(ValidatePatches(sensor, where));
  TAXEL_RETURN_IF_ERROR(ValidateHypergraphs(sensor, where));
  if (sensor.graphs.size() > kMaxNamedGraphs) {
    return where.Field("graphs", "at most " + Str(kMaxNamedGraphs) + " named graphs", Str(sensor.graphs.size()));
  }
  // Directed edges each graph will have (a rule's before it is built: 2 x taxels x k for knn, 2 x
  // (taxels - 1) for an MST, whose radius pairs the compiler bounds), plus a self loop per taxel.
  const auto nonzeros = [&](const GraphSpec& graph) -> uint64_t {
    const uint64_t n = sensor.num_taxels;
    if (const auto* edges = std::get_if<EdgeList>(&graph)) return edges->source.size() + n;
    if (const auto* knn = std::get_if<KnnRule>(&graph)) return 2 * n * knn->k + n;
    if (std::holds_alternative<MstRule>(graph)) return 3 * n;
    return 0;
  };
  uint64_t total = nonzeros(sensor.graph);
  for (const NamedGraph& graph : sensor.graphs) total += nonzeros(graph.graph);
  if (!sensor.graphs.empty() && total > kMaxGraphNonzeros) {
    return where.Field("graphs", "at most " + Str(kMaxGraphNonzeros) +
                                     " graph-operator nonzeros in all graphs together (directed edges and a self "
                                     "loop per taxel each)",
                       Str(total));
  }
  std::set<std::string> names;
  for (size_t g = 0; g < sensor.graphs.size(); ++g) {
    const NamedGraph& graph = sensor.graphs[g];
    const std::string field = "graphs[" + Str(g) + "]";
    if (graph.name.empty()) return where.Field(field + ".name", "a graph name", "an empty name");
    if (!names.insert(graph.name).second) {
      return where.Field(field + ".name", "a unique graph name", "'" + graph.name + "' used twice");
    }
    TAXEL_RETURN_IF_ERROR(ValidateGraph(sensor, graph.graph, field + " '" + graph.name + "'.", where, true));
  }
  return ValidateGraph(sensor, sensor.graph, "", where, graph_needed);
}

}  // namespace taxel::ir::validation
