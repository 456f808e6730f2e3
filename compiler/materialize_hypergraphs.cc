#include <algorithm>
#include <map>

#include "compiler/passes.h"

namespace taxel::compiler {

Status MaterializeHypergraphs(ir::Model& model, PassLog& log) {
  std::map<std::string, const ir::Patch*> patches;
  for (const ir::Patch& patch : model.sensor.patches) patches[patch.name] = &patch;
  for (ir::Hypergraph& graph : model.sensor.hypergraphs) {
    std::vector<ir::Hyperedge> edges;
    if (graph.hyperedge_per_patch) {
      for (const ir::Patch& patch : model.sensor.patches) {
        edges.push_back(ir::Hyperedge{patch.name, "patch " + patch.name, {}, {patch.name}, 1.f});
      }
    }
    edges.insert(edges.end(), graph.hyperedges.begin(), graph.hyperedges.end());
    size_t incidence = 0;
    for (ir::Hyperedge& edge : edges) {
      for (const std::string& name : edge.patches) {
        auto it = patches.find(name);
        if (it == patches.end()) {
          return Status::Error("materialize_hypergraphs: hypergraph '" + graph.name + "': no patch '" + name + "'");
        }
        edge.taxels.insert(edge.taxels.end(), it->second->taxels.begin(), it->second->taxels.end());
      }
      edge.patches.clear();
      // A taxel listed twice (or in two listed patches) is in the hyperedge once.
      std::sort(edge.taxels.begin(), edge.taxels.end());
      edge.taxels.erase(std::unique(edge.taxels.begin(), edge.taxels.end()), edge.taxels.end());
      incidence += edge.taxels.size();
    }
    graph.hyperedges = std::move(edges);
    graph.hyperedge_per_patch = false;
    log.push_back("materialize_hypergraphs: " + graph.name + ": " + std::to_string(graph.hyperedges.size()) +
                  " hyperedges, " + std::to_string(incidence) + " (taxel, hyperedge) pairs");
  }
  return Status::Ok();
}

}  // namespace taxel::compiler
