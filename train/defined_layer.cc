// A defined op in training: its definition's layer runs with mixed tensors; the op's own
// tensors are the parameters. Forward mixes them into the definition's parameters (the
// compiler's MixTensorBlocks, so training and the plan see the same bits); Backward sends the
// definition's gradients back through the transposed mix.
#include <algorithm>
#include <cassert>

#include "ir/defined_op.h"
#include "train/layers.h"

namespace taxel::train {
namespace {

class DefinedOpLayer final : public TrainLayer {
 public:
  DefinedOpLayer(const std::string& name, const ir::DefinedOp& op, std::unique_ptr<TrainLayer> definition)
      : TrainLayer(name), definition_(std::move(definition)) {
    for (const ir::TensorMix& mix : op.mixes()) {
      Mixed m;
      m.coefficients = mix.coefficients;
      for (Parameter* p : definition_->parameters()) {
        if (p->name == name + "." + mix.defined_parameter) m.defined = p;
      }
      assert(m.defined != nullptr && "the mix names a parameter the definition's layer lacks");
      // The definition was built unmixed: its parameter holds the op's own tensors, in its layout.
      m.own.name = name + "." + mix.own_field;
      m.own.value = m.defined->value;
      m.own.grad.assign(m.own.value.size(), 0.f);
      m.own.decays = m.defined->decays;
      assert(!m.coefficients.empty() && m.own.value.size() % m.coefficients.size() == 0);
      m.block = m.coefficients.empty() ? 0 : m.own.value.size() / m.coefficients.size();
      // The transposed mix takes the definition's gradients back to the op's tensors.
      const size_t own_count = m.coefficients.empty() ? 0 : m.coefficients[0].size();
      m.transposed.assign(own_count, std::vector<double>(m.coefficients.size()));
      for (size_t j = 0; j < m.coefficients.size(); ++j) {
        for (size_t k = 0; k < own_count; ++k) m.transposed[k][j] = m.coefficients[j][k];
      }
      m.own_grad.resize(m.own.value.size());
      mixed_.push_back(std::move(m));
    }
  }

  void Forward(const Activation& in, Activation& out, Mode mode) override {
    for (Mixed& m : mixed_) ir::MixTensorBlocks(m.coefficients, m.own.value.data(), m.block, m.defined->value.data());
    definition_->set_pool(pool_);
    definition_->Forward(in, out, mode);
  }

  void Backward(const Activation& in, const Activation& out, const float* grad_out, float* grad_in,
                const RowBits* grad_in_needed) override {
    definition_->set_pool(pool_);
    for (Mixed& m : mixed_) std::fill(m.defined->grad.begin(), m.defined->grad.end(), 0.f);
    definition_->Backward(in, out, grad_out, grad_in, grad_in_needed);
    for (Mixed& m : mixed_) {
      ir::MixTensorBlocks(m.transposed, m.defined->grad.data(), m.block, m.own_grad.data());
      for (size_t i = 0; i < m.own_grad.size(); ++i) m.own.grad[i] += m.own_grad[i];
    }
  }

  std::vector<Parameter*> parameters() override {
    std::vector<Parameter*> out;
    for (Parameter* p : definition_->parameters()) {
      Parameter* own = p;
      for (Mixed& m : mixed_) {
        if (m.defined == p) own = &m.own;
      }
      out.push_back(own);
    }
    return out;
  }
  std::vector<Parameter*> buffers() override { return definition_->buffers(); }
  const RowBits* output_gradient_needed() const override { return definition_->output_gradient_needed(); }

  // The op's own tensors, through its unmixed definition.
  void WriteBack(ir::LayerKind& kind) const override {
    auto* defined = std::get_if<ir::DefinedLayer>(&kind);
    assert(defined != nullptr);
    ir::LayerKind unmixed = defined->op().Define(ir::DefinitionTensors::kOwn);
    std::vector<std::vector<float>> mixed_values;
    for (const Mixed& m : mixed_) {
      mixed_values.push_back(m.defined->value);
      m.defined->value = m.own.value;
    }
    definition_->WriteBack(unmixed);
    for (size_t i = 0; i < mixed_.size(); ++i) mixed_[i].defined->value = std::move(mixed_values[i]);
    defined->op().Undefine(unmixed);
  }

 private:
  struct Mixed {
    std::vector<std::vector<double>> coefficients, transposed;  // [definition][own], [own][definition]
    std::vector<float> own_grad;                                // this backward's share of own.grad
    Parameter* defined = nullptr;  // the definition's parameter: the mixed tensors
    Parameter own;                 // the op's tensors, trained
    size_t block = 0;
  };
  std::unique_ptr<TrainLayer> definition_;
  std::vector<Mixed> mixed_;
};

}  // namespace

std::unique_ptr<TrainLayer> MakeDefinedLayer(const std::string& name, const ir::DefinedOp& op,
                                             std::unique_ptr<TrainLayer> definition) {
  return std::make_unique<DefinedOpLayer>(name, op, std::move(definition));
}

}  // namespace taxel::train
