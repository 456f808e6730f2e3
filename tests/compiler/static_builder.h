// Building small static models in code, and matrix checks, for the static-pass tests.
#pragma once

#include <gtest/gtest.h>

#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "compiler/passes.h"
#include "ir/model.h"
#include "tests/test_models.h"

namespace taxel::static_test {

using Dense = std::vector<std::vector<double>>;
using testing::MakeTensor;
using testing::Must;
using testing::RandomTensor;

// ---------------------------------------------------------------------------------------------
// Building static models in code.

class StaticBuilder {
 public:
  // Inputs x [taxels, channels] and, when features > 0, joints [features].
  StaticBuilder(uint32_t taxels, uint32_t channels, uint32_t features = 0, uint32_t seed = 1) : rng_(seed) {
    model_.ir_version = 2;
    model_.producer = "test";
    model_.name = "static_test";
    model_.source_path = "/taxel-test/static.pbtxt";
    model_.execution = ir::Execution::kStatic;
    model_.sensor.name = "test sensor";
    model_.sensor.num_taxels = taxels;
    ir::Input x;
    x.name = "x", x.taxels = taxels, x.channels = channels, x.kind_specified = true;
    model_.inputs.push_back(x);
    if (features > 0) {
      ir::Input j;
      j.name = "joints", j.features = features, j.kind_specified = true;
      model_.inputs.push_back(j);
    }
  }
  ir::Sensor& sensor() { return model_.sensor; }
  StaticBuilder& Patch(const std::string& name, std::vector<uint32_t> taxels) {
    model_.sensor.patches.push_back(ir::Patch{name, std::move(taxels), 0, 0});
    return *this;
  }
  StaticBuilder& Hypergraph(const std::string& name, std::vector<ir::Hyperedge> edges, bool per_patch = false) {
    model_.sensor.hypergraphs.push_back(ir::Hypergraph{name, "", per_patch, std::move(edges)});
    return *this;
  }
  StaticBuilder& Edges(ir::EdgeList edges) {
    model_.sensor.graph = std::move(edges);
    return *this;
  }
  StaticBuilder& HConv(const std::string& name, const std::string& input, const std::string& graph, uint32_t in,
                       uint32_t out, ir::HypergraphNormalization norm = ir::HypergraphNormalization::kSymmetric,
                       bool bias = true) {
    ir::HypergraphConv c;
    c.hypergraph = graph, c.in_channels = in, c.out_channels = out, c.normalization = norm;
    c.weight = RandomTensor({out, in}, rng_, 1.f);
    if (bias) c.bias = RandomTensor({out}, rng_, 0.5f);
    return Add(name, {input}, std::move(c));
  }
  StaticBuilder& Gcn(const std::string& name, const std::string& input, uint32_t in, uint32_t out,
                     bool self_loops = true) {
    ir::GcnConv c;
    c.in_channels = in, c.out_channels = out, c.self_loops = self_loops;
    c.weight = RandomTensor({out, in}, rng_, 1.f);
    c.bias = RandomTensor({out}, rng_, 0.5f);
    return Add(name, {input}, std::move(c));
  }
  StaticBuilder& Tag(const std::string& name, const std::string& input, uint32_t k, uint32_t in, uint32_t out) {
    ir::TagConv c;
    c.k = k, c.in_channels = in, c.out_channels = out;
    c.symmetric_normalization = true, c.normalization_specified = true;
    for (uint32_t h = 0; h <= k; ++h) c.hop_weights.push_back(RandomTensor({out, in}, rng_, 1.f));
    c.bias = RandomTensor({out}, rng_, 0.5f);
    return Add(name, {input}, std::move(c));
  }
  StaticBuilder& Fc(const std::string& name, const std::string& input, uint32_t in, uint32_t out) {
    const float scale = 2.f / std::sqrt(static_cast<float>(in));
    ir::Linear l{in, out, RandomTensor({out, in}, rng_, scale), RandomTensor({out}, rng_, 0.5f), {}};
    return Add(name, {input}, std::move(l));
  }
  StaticBuilder& Add(const std::string& name, std::vector<std::string> inputs, ir::LayerKind kind) {
    model_.layers.push_back(ir::Layer{name, std::move(inputs), std::move(kind)});
    return *this;
  }
  StaticBuilder& Output(const std::string& name) {
    model_.output = name;
    return *this;
  }
  ir::Model Build() const { return model_; }

 private:
  ir::Model model_;
  std::mt19937 rng_;
};

inline ir::Hyperedge Edge(std::vector<uint32_t> taxels, float weight = 1.f, std::vector<std::string> patches = {}) {
  return ir::Hyperedge{"", "", std::move(taxels), std::move(patches), weight};
}

inline Dense ToDense(const ir::SparseMatrix& m) {
  Dense d(m.rows, std::vector<double>(m.cols, 0.0));
  for (uint32_t i = 0; i < m.rows; ++i) {
    for (uint32_t e = m.row_begin[i]; e < m.row_begin[i + 1]; ++e) d[i][m.column[e]] += m.value[e];
  }
  return d;
}

// CSR consistency: rows + 1 row starts spanning the entries, columns in range and strictly
// ascending within a row (no duplicate entries).
inline void ExpectValidCsr(const ir::SparseMatrix& m, uint32_t rows, uint32_t cols, const std::string& what) {
  EXPECT_EQ(m.rows, rows) << what;
  EXPECT_EQ(m.cols, cols) << what;
  ASSERT_EQ(m.row_begin.size(), rows + 1u) << what;
  EXPECT_EQ(m.row_begin.front(), 0u) << what;
  EXPECT_EQ(m.row_begin.back(), m.column.size()) << what;
  EXPECT_EQ(m.column.size(), m.value.size()) << what;
  for (uint32_t i = 0; i < rows; ++i) {
    ASSERT_LE(m.row_begin[i], m.row_begin[i + 1]) << what;
    for (uint32_t e = m.row_begin[i]; e < m.row_begin[i + 1]; ++e) {
      EXPECT_LT(m.column[e], cols) << what;
      if (e > m.row_begin[i]) {
        EXPECT_LT(m.column[e - 1], m.column[e]) << what << " row " << i;
      }
    }
  }
}

inline void ExpectDenseNear(const Dense& got, const Dense& want, const std::string& what, double tol = 1e-15) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got[i].size(), want[i].size()) << what;
    for (size_t j = 0; j < got[i].size(); ++j) {
      EXPECT_NEAR(got[i][j], want[i][j], tol) << what << "[" << i << "][" << j << "]";
    }
  }
}

// Runs the two passes that give a static graph conv its operator.
inline void BuildOperators(ir::Model& model) {
  compiler::PassLog log;
  const Status materialized = compiler::MaterializeHypergraphs(model, log);
  ASSERT_TRUE(materialized.ok()) << materialized.message();
  const Status built = compiler::BuildGraphOperators(model, log);
  ASSERT_TRUE(built.ok()) << built.message();
}

template <class Conv>
const ir::GraphOperator& OperatorOf(const ir::Model& model, size_t layer = 0) {
  const auto& conv = std::get<Conv>(model.layers[layer].kind);
  if (!conv.op) throw std::runtime_error("no operator built");
  return *conv.op;
}


}  // namespace taxel::static_test
