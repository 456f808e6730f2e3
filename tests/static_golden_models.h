// The static golden cases as models: the shipped HGCN and GCN model files with the reference's
// weights (and, for the GCN, the reference's graph), for the parity and gradient tests.
#pragma once

#include <nlohmann/json.hpp>

#include <fstream>
#include <string>

#include "ir/model_import.h"
#include "tests/test_paths.h"

namespace taxel::static_golden {

inline nlohmann::json ReadConfig(const std::string& golden) {
  std::ifstream in(testing::GoldenDir(golden) + "/config.json");
  return nlohmann::json::parse(in, nullptr, false);
}

inline std::string Weights(const std::string& golden) { return testing::GoldenDir(golden) + "/weights.safetensors.gz"; }

inline Expected<ir::Model> HgcnModel() {
  return ir::ImportModelFile(testing::ModelPath("hgcn_A_tacpos.pbtxt"), {Weights("hgcn_22patches")});
}

// The GCN baseline file over the reference's graph (grid neighbours inside each patch only).
inline Expected<ir::Model> GcnModel() {
  auto model = ir::ImportModelFile(testing::ModelPath("gcn_tacpos.pbtxt"), {Weights("gcn_allegro_patchgrid")});
  if (!model.ok()) return model;
  const nlohmann::json config = ReadConfig("gcn_allegro_patchgrid");
  ir::EdgeList edges;
  edges.source = config["graph"]["edge_index"][0].get<std::vector<uint32_t>>();
  edges.target = config["graph"]["edge_index"][1].get<std::vector<uint32_t>>();
  model->sensor.graph = std::move(edges);
  return model;
}

}  // namespace taxel::static_golden
