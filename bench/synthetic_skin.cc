#include "bench/synthetic_skin.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace taxel::bench {
namespace {

// Grid cell (column, row) of each taxel: patch p of the square arrangement holds taxels
// [p * side^2, (p + 1) * side^2), row-major inside the patch.
struct Layout {
  uint32_t side = 0, patches_per_row = 0, width = 0, height = 0;
  std::vector<uint32_t> column, row;
  std::vector<uint32_t> taxel_at;  // [height][width], UINT32_MAX where no taxel (last patch)

  Layout(uint32_t n, uint32_t patch_side) : side(patch_side), column(n), row(n) {
    const uint32_t per_patch = side * side;
    const uint32_t patches = (n + per_patch - 1) / per_patch;
    patches_per_row = static_cast<uint32_t>(std::ceil(std::sqrt(static_cast<double>(patches))));
    width = patches_per_row * side;
    height = ((patches + patches_per_row - 1) / patches_per_row) * side;
    taxel_at.assign(size_t{width} * height, UINT32_MAX);
    for (uint32_t t = 0; t < n; ++t) {
      const uint32_t p = t / per_patch, local = t % per_patch;
      column[t] = (p % patches_per_row) * side + local % side;
      row[t] = (p / patches_per_row) * side + local / side;
      taxel_at[size_t{row[t]} * width + column[t]] = t;
    }
  }
  uint32_t At(int64_t c, int64_t r) const {
    if (c < 0 || r < 0 || c >= int64_t{width} || r >= int64_t{height}) return UINT32_MAX;
    return taxel_at[static_cast<size_t>(r) * width + static_cast<size_t>(c)];
  }
};

ir::Tensor Uniform(std::vector<int64_t> shape, std::mt19937& rng, float lo, float hi) {
  size_t count = 1;
  for (int64_t d : shape) count *= static_cast<size_t>(d);
  std::uniform_real_distribution<float> dist(lo, hi);
  ir::Tensor t{std::move(shape), std::vector<float>(count), "synthetic", true};
  for (float& v : t.values) v = dist(rng);
  return t;
}

// Weights of order 1/sqrt(fan-in) so that a few events drive a neuron over threshold; biases
// below zero so that a neuron without input stays silent, as on a real skin at rest.
ir::TagConv Conv(uint32_t hops, uint32_t in, uint32_t out, std::mt19937& rng) {
  ir::TagConv conv;
  conv.k = hops;
  conv.in_channels = in;
  conv.out_channels = out;
  conv.symmetric_normalization = true;
  conv.normalization_specified = true;
  const float scale = 3.f / std::sqrt(static_cast<float>(in));
  for (uint32_t h = 0; h <= hops; ++h) conv.hop_weights.push_back(Uniform({out, in}, rng, -scale, scale));
  conv.bias = Uniform({out}, rng, -0.4f, 0.f);
  return conv;
}

}  // namespace

const char* SkinGraphName(SkinGraph graph) { return graph == SkinGraph::kKnn ? "knn" : "patch_grid"; }

ir::Model MakeSyntheticSkinModel(const SyntheticSkin& skin) {
  const uint32_t n = skin.taxels;
  std::mt19937 rng(skin.seed);
  const Layout layout(n, skin.patch_side);
  ir::Model model;
  model.ir_version = 1;
  model.producer = "bench/synthetic_skin";
  model.name = std::string("synthetic_skin_") + SkinGraphName(skin.graph) + "_" + std::to_string(n);
  model.num_classes = skin.classes;

  ir::Sensor& sensor = model.sensor;
  sensor.name = "synthetic skin";
  sensor.num_taxels = n;
  sensor.position_dims = 2;
  sensor.positions.resize(n);
  // Jitter of +-0.2 spacing: irregular like a real skin, without collapsing neighbours.
  std::uniform_real_distribution<double> jitter(-0.2, 0.2);
  for (uint32_t t = 0; t < n; ++t) {
    sensor.positions[t] = {layout.column[t] + jitter(rng), layout.row[t] + jitter(rng), 0.0};
  }
  if (skin.graph == SkinGraph::kKnn) {
    sensor.graph = ir::KnnRule{skin.knn_k};
  } else {
    ir::EdgeList edges;
    auto join = [&](uint32_t a, uint32_t b) {
      edges.source.insert(edges.source.end(), {a, b});
      edges.target.insert(edges.target.end(), {b, a});
    };
    const uint32_t side = skin.patch_side, per_patch = side * side;
    for (uint32_t t = 0; t < n; ++t) {
      const uint32_t local = t % per_patch;
      if (local % side + 1 < side && t + 1 < n) join(t, t + 1);           // right, same patch
      if (local / side + 1 < side && t + side < n) join(t, t + side);     // down, same patch
    }
    sensor.graph = std::move(edges);
  }

  model.inputs = {ir::Input{"events", n, 2, skin.time_bins, true, true, 0, {}}};
  const ir::Lif lif{0.2f, 0.5f, ir::LifReset::kToZero};
  auto add = [&](const std::string& name, const std::string& input, ir::LayerKind kind) {
    model.layers.push_back(ir::Layer{name, {input}, std::move(kind)});
  };
  add("conv1", "events", Conv(skin.hops, 2, skin.channels, rng));
  add("spike1", "conv1", lif);
  add("conv2", "spike1", Conv(1, skin.channels, 2, rng));
  add("spike2", "conv2", lif);
  add("flatten", "spike2", ir::Flatten{});
  const uint32_t features = 2 * n;
  const float scale = 3.f / std::sqrt(static_cast<float>(features));
  add("fc", "flatten",
      ir::Linear{features, skin.classes, Uniform({skin.classes, features}, rng, -scale, scale),
                 Uniform({skin.classes}, rng, -0.1f, 0.1f), {}});
  add("spike3", "fc", lif);
  add("rate", "spike3", ir::SpikeRate{});
  model.output = "rate";
  return model;
}

std::vector<float> MakeSyntheticEvents(const SyntheticSkin& skin) {
  const uint32_t n = skin.taxels;
  const Layout layout(n, skin.patch_side);
  std::mt19937 rng(skin.seed + 1);
  // A contact of radius 2.5 spacings covers about 20 taxels, ~70% of which fire per bin.
  constexpr double kRadius = 2.5, kFiring = 0.7;
  const double per_contact = kFiring * M_PI * kRadius * kRadius;
  const uint32_t contacts = std::max<uint32_t>(1, static_cast<uint32_t>(std::lround(skin.active_fraction * n / per_contact)));
  std::uniform_real_distribution<double> across(0.0, layout.width), down(0.0, layout.height), step(-0.5, 0.5);
  std::vector<std::array<double, 2>> centre(contacts);
  for (auto& c : centre) c = {across(rng), down(rng)};
  std::bernoulli_distribution fires(kFiring), on(0.5);
  std::vector<float> bins(size_t{skin.time_bins} * n * 2, 0.f);
  const int r = static_cast<int>(std::ceil(kRadius));
  for (uint32_t t = 0; t < skin.time_bins; ++t) {
    float* bin = bins.data() + size_t{t} * n * 2;
    for (auto& c : centre) {
      for (int dr = -r; dr <= r; ++dr) {
        for (int dc = -r; dc <= r; ++dc) {
          if (dr * dr + dc * dc > kRadius * kRadius) continue;
          const uint32_t taxel = layout.At(std::lround(c[0]) + dc, std::lround(c[1]) + dr);
          if (taxel != UINT32_MAX && fires(rng)) bin[size_t{taxel} * 2 + (on(rng) ? 0 : 1)] = 1.f;
        }
      }
      // Contacts slide slowly (half a spacing per bin at most), staying on the skin.
      c[0] = std::clamp(c[0] + step(rng), 0.0, layout.width - 1.0);
      c[1] = std::clamp(c[1] + step(rng), 0.0, layout.height - 1.0);
    }
  }
  return bins;
}

}  // namespace taxel::bench
