#include <cstdio>
#include <string>

#include "ir/defined_op.h"
#include "ir/model.h"
#include "support/overloaded.h"

namespace taxel::ir {

uint64_t ValueShape::elements() const {
  uint64_t n = 1;
  for (uint32_t d : dims) n *= d;
  return n;
}

std::string ValueShape::ToString() const {
  std::string s = "[";
  for (size_t i = 0; i < dims.size(); ++i) s += (i ? ", " : "") + std::to_string(dims[i]);
  s += "]";
  if (has_time()) s += " x " + std::to_string(time_steps) + " steps";
  if (binary) s += " binary";
  return s;
}

const char* ConvOrderName(ConvOrder order) {
  switch (order) {
    case ConvOrder::kUnchosen: return "unchosen";
    case ConvOrder::kHopsOnInputs: return "hops-on-inputs";
    case ConvOrder::kHopsOnOutputs: return "hops-on-outputs";
    case ConvOrder::kEventColumns: return "event-columns";
  }
  return "?";
}

const char* LayerKindName(const LayerKind& kind) {
  struct Namer {
    const char* operator()(const std::monostate&) const { return "(none)"; }
    const char* operator()(const TemporalMaxPool&) const { return "temporal_max_pool"; }
    const char* operator()(const TagConv&) const { return "tag_conv"; }
    const char* operator()(const BatchNorm&) const { return "batch_norm"; }
    const char* operator()(const Lif&) const { return "lif"; }
    const char* operator()(const Linear&) const { return "linear"; }
    const char* operator()(const Flatten&) const { return "flatten"; }
    const char* operator()(const SpikeRate&) const { return "spike_rate"; }
    const char* operator()(const Voting&) const { return "voting"; }
    const char* operator()(const HypergraphConv&) const { return "hypergraph_conv"; }
    const char* operator()(const GcnConv&) const { return "gcn_conv"; }
    const char* operator()(const Relu&) const { return "relu"; }
    const char* operator()(const Sigmoid&) const { return "sigmoid"; }
    const char* operator()(const FeatureMaxPool&) const { return "feature_max_pool"; }
    const char* operator()(const Concat&) const { return "concat"; }
    const char* operator()(const DefinedLayer& defined) const { return defined.op().kind(); }
  };
  return std::visit(Namer{}, kind);
}

namespace {

enum class Family { kSpiking, kStatic, kBoth, kNone };

// Which models a layer kind belongs to, one case per kind.
Family FamilyOf(const LayerKind& kind) {
  return std::visit(Overloaded{
                        [](const std::monostate&) { return Family::kNone; },
                        [](const TemporalMaxPool&) { return Family::kSpiking; },
                        [](const TagConv&) { return Family::kBoth; },
                        [](const BatchNorm&) { return Family::kSpiking; },
                        [](const Lif&) { return Family::kSpiking; },
                        [](const SpikeRate&) { return Family::kSpiking; },
                        [](const Voting&) { return Family::kSpiking; },
                        [](const Linear&) { return Family::kBoth; },
                        [](const Flatten&) { return Family::kBoth; },
                        [](const HypergraphConv&) { return Family::kBoth; },
                        [](const GcnConv&) { return Family::kBoth; },
                        [](const Relu&) { return Family::kStatic; },
                        [](const Sigmoid&) { return Family::kStatic; },
                        [](const FeatureMaxPool&) { return Family::kStatic; },
                        [](const Concat&) { return Family::kBoth; },
                        [](const DefinedLayer& defined) { return FamilyOf(defined.op().Define(DefinitionTensors::kNone)); },
                    },
                    kind);
}

}  // namespace

const Epilogue* EpilogueOf(const LayerKind& kind) {
  return std::visit(Overloaded{
                        [](const HypergraphConv& h) -> const Epilogue* { return &h.epilogue; },
                        [](const GcnConv& g) -> const Epilogue* { return &g.epilogue; },
                        [](const Linear& l) -> const Epilogue* { return &l.epilogue; },
                        [](const std::monostate&) -> const Epilogue* { return nullptr; },
                        [](const TemporalMaxPool&) -> const Epilogue* { return nullptr; },
                        [](const TagConv&) -> const Epilogue* { return nullptr; },
                        [](const BatchNorm&) -> const Epilogue* { return nullptr; },
                        [](const Lif&) -> const Epilogue* { return nullptr; },
                        [](const Flatten&) -> const Epilogue* { return nullptr; },
                        [](const SpikeRate&) -> const Epilogue* { return nullptr; },
                        [](const Voting&) -> const Epilogue* { return nullptr; },
                        [](const Relu&) -> const Epilogue* { return nullptr; },
                        [](const Sigmoid&) -> const Epilogue* { return nullptr; },
                        [](const FeatureMaxPool&) -> const Epilogue* { return nullptr; },
                        [](const Concat&) -> const Epilogue* { return nullptr; },
                        [](const DefinedLayer&) -> const Epilogue* { return nullptr; },
                    },
                    kind);
}

const char* CompilerResultIn(const LayerKind& kind) {
  if (const auto* conv = std::get_if<TagConv>(&kind)) {
    if (conv->fused_input_pool) return "a temporal pool is fused into it";
    if (conv->folded_batch_norm) return "a batch norm is folded into it";
  }
  const Epilogue* epilogue = EpilogueOf(kind);
  if (epilogue != nullptr && !epilogue->fused_layers.empty()) return "an epilogue is fused into it";
  return nullptr;
}

void ForEachTensor(LayerKind& kind, const std::function<void(Tensor&)>& fn) {
  std::visit(Overloaded{
                 [&](TagConv& c) {
                   for (Tensor& w : c.hop_weights) fn(w);
                   fn(c.bias);
                 },
                 [&](BatchNorm& b) { fn(b.gamma), fn(b.beta), fn(b.running_mean), fn(b.running_var); },
                 [&](Linear& l) { fn(l.weight), fn(l.bias); },
                 [&](HypergraphConv& h) { fn(h.weight), fn(h.bias); },
                 [&](GcnConv& g) { fn(g.weight), fn(g.bias); },
                 [&](DefinedLayer& d) {
                   for (std::vector<Tensor>& field : d.op().tensors()) {
                     for (Tensor& t : field) fn(t);
                   }
                 },
                 // No tensors.
                 [](std::monostate&) {}, [](TemporalMaxPool&) {}, [](Lif&) {}, [](Flatten&) {},
                 [](SpikeRate&) {}, [](Voting&) {}, [](Relu&) {}, [](Sigmoid&) {}, [](FeatureMaxPool&) {},
                 [](Concat&) {},
             },
             kind);
}

void ForEachTensor(const LayerKind& kind, const std::function<void(const Tensor&)>& fn) {
  ForEachTensor(const_cast<LayerKind&>(kind), [&](Tensor& t) { fn(t); });
}

Epilogue* EpilogueOf(LayerKind& kind) {
  return const_cast<Epilogue*>(EpilogueOf(static_cast<const LayerKind&>(kind)));
}

bool IsStaticOnly(const LayerKind& kind) { return FamilyOf(kind) == Family::kStatic; }

bool IsSpikingOnly(const LayerKind& kind) { return FamilyOf(kind) == Family::kSpiking; }

const char* ActivationName(Activation activation) {
  switch (activation) {
    case Activation::kNone: return "none";
    case Activation::kRelu: return "relu";
    case Activation::kSigmoid: return "sigmoid";
  }
  return "?";
}

const char* PropagationFormName(PropagationForm form) {
  switch (form) {
    case PropagationForm::kUnchosen: return "unchosen";
    case PropagationForm::kFactored: return "factored";
    case PropagationForm::kSparse: return "sparse";
    case PropagationForm::kDense: return "dense";
  }
  return "?";
}

}  // namespace taxel::ir
