// The defined ops this build knows, and what every defined op shares.
#include <cassert>

#include "ir/defined_op.h"

namespace taxel::ir {

// Each defined op's factory (ir/ops/<op>.cc), and one line of the table below per op.
std::unique_ptr<DefinedOp> NewChebConv();

namespace {

struct DefinedOpEntry {
  const char* kind;
  std::unique_ptr<DefinedOp> (*make)();
};
const std::vector<DefinedOpEntry> kDefinedOps = {
    {"cheb_conv", NewChebConv},
};

}  // namespace

std::unique_ptr<DefinedOp> NewDefinedOp(const std::string& kind) {
  for (const DefinedOpEntry& entry : kDefinedOps) {
    if (kind == entry.kind) return entry.make();
  }
  return nullptr;
}

std::vector<std::string> DefinedOpKinds() {
  std::vector<std::string> kinds;
  for (const DefinedOpEntry& entry : kDefinedOps) kinds.push_back(entry.kind);
  return kinds;
}

void MixTensorBlocks(const std::vector<std::vector<double>>& coefficients, const float* own, size_t block,
                     float* out) {
  for (size_t j = 0; j < coefficients.size(); ++j) {
    const std::vector<double>& c = coefficients[j];
    for (size_t e = 0; e < block; ++e) {
      double sum = 0.0;
      for (size_t k = 0; k < c.size(); ++k) sum += c[k] * own[k * block + e];
      out[j * block + e] = static_cast<float>(sum);
    }
  }
}

const std::vector<Tensor>& DefinedOp::tensors_of(const std::string& field) const {
  static const std::vector<Tensor> kNone;
  const std::vector<TensorSpec> specs = tensor_specs();
  for (size_t i = 0; i < specs.size(); ++i) {
    if (specs[i].field == field) return i < tensors_.size() ? tensors_[i] : kNone;
  }
  return kNone;
}

std::vector<Tensor>& DefinedOp::tensors_of(const std::string& field) {
  const std::vector<TensorSpec> specs = tensor_specs();
  if (tensors_.size() < specs.size()) tensors_.resize(specs.size());
  for (size_t i = 0; i < specs.size(); ++i) {
    if (specs[i].field == field) return tensors_[i];
  }
  assert(false && "an op asked for a tensor field it does not declare");
  static std::vector<Tensor> none;
  return none;
}

DefinedLayer::DefinedLayer(std::unique_ptr<DefinedOp> op) : op_(std::move(op)) {}
DefinedLayer::DefinedLayer(const DefinedLayer& other) : op_(other.op_->Clone()) {}
DefinedLayer& DefinedLayer::operator=(const DefinedLayer& other) {
  if (this != &other) op_ = other.op_->Clone();
  return *this;
}
DefinedLayer::DefinedLayer(DefinedLayer&&) noexcept = default;
DefinedLayer& DefinedLayer::operator=(DefinedLayer&&) noexcept = default;
DefinedLayer::~DefinedLayer() = default;

}  // namespace taxel::ir
