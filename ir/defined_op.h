// Defined ops: an op of the model format that is another op of the set (its definition) whose
// tensors are fixed linear mixes of its own. A Chebyshev conv is a TAGConv whose hop weights are
// sums of its Chebyshev weights, for example. Such an op is one unit (ir/ops/<op>.cc): its
// fields, its rules, its definition and its mix. Every stage handles `DefinedLayer` once for all
// of them: import and export through the schema's field names, validation (its own rules, then
// its definition's), `taxel init`, the compiler (which replaces it by its definition before any
// other pass), the executor (which never sees it) and the trainers (which train its own tensors
// through its definition's layer and the mix).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "ir/model.h"

namespace taxel::ir {

// Reads an op's scalar fields by their schema names (model_import.cc implements it over the
// protobuf message, which stays out of the op). A name the schema lacks is an error of the op,
// kept in status().
class FieldReader {
 public:
  virtual ~FieldReader() = default;
  virtual uint32_t Uint32(const char* field) = 0;
  virtual bool Bool(const char* field) = 0;
  virtual std::string String(const char* field) = 0;
};

class FieldWriter {
 public:
  virtual ~FieldWriter() = default;
  virtual void SetUint32(const char* field, uint32_t value) = 0;
  virtual void SetBool(const char* field, bool value) = 0;
  virtual void SetString(const char* field, const std::string& value) = 0;
};

// How `taxel init` fills a tensor.
enum class TensorInit {
  kZeros,
  kGlorotUniform,  // U(+-sqrt(6 / (fan_in + fan_out))) over a [out, in] matrix
};

// One tensor field of an op: `count` tensors of `shape` (a repeated field), or one (count 1,
// repeated false). Declared from the op's scalar fields, so only after they are read.
struct TensorSpec {
  std::string field;           // the schema's field name
  bool repeated = false;
  uint32_t count = 1;
  std::vector<int64_t> shape;
  bool required = true;        // an optional one may be absent (a bias)
  TensorInit init = TensorInit::kZeros;
  // The weights-file key after "<layer>.", "{}" standing for the index in a repeated field.
  std::string key;
};

// A rule an op's own fields break: "field 'k': expected 1..6, found 9".
struct FieldProblem {
  std::string field, expected, found;
};

// definition tensor j of `defined_field` = sum_k coefficients[j][k] * own tensor k of
// `own_field`, element by element (so in any layout the two share). The trainer mixes its
// parameters with it: `defined_parameter` names the parameter of the definition's training
// layer that holds the definition's tensors ("<layer>.<defined_parameter>"), tensor by tensor.
struct TensorMix {
  std::string own_field;
  std::string defined_parameter;
  std::vector<std::vector<double>> coefficients;  // [definition tensors][own tensors]
};

// The one mixing both the compiler and the trainer use, so that they give the same bits:
// out[j] = float(sum_k c[j][k] * own[k]) over blocks of `block` floats, summed in double.
void MixTensorBlocks(const std::vector<std::vector<double>>& coefficients, const float* own, size_t block,
                     float* out);

// Which tensors a definition carries: the mixed ones inference runs (the compiler), the op's own
// unmixed (the trainers and validation), or none (questions about the layer kind alone: its
// family, the graph it reads), which copies no weights.
enum class DefinitionTensors { kMixed, kOwn, kNone };

class DefinedOp {
 public:
  virtual ~DefinedOp() = default;
  // The schema's field name of the op in `Layer.kind`, e.g. "cheb_conv".
  virtual const char* kind() const = 0;
  virtual std::unique_ptr<DefinedOp> Clone() const = 0;

  virtual void ReadFields(FieldReader& in) = 0;
  virtual void WriteFields(FieldWriter& out) const = 0;
  // Its tensor fields, as its scalar fields declare them.
  virtual std::vector<TensorSpec> tensor_specs() const = 0;
  // The rules on its scalar fields that its definition does not check, or none. Checked before
  // its tensors are (against tensor_specs) and before Define is called.
  virtual std::optional<FieldProblem> CheckFields() const = 0;

  // The layer kind it is, carrying `tensors`: kOwn puts this op's own tensors where the
  // definition's go, which the trainer trains and mixes itself.
  virtual LayerKind Define(DefinitionTensors tensors) const = 0;
  virtual std::vector<TensorMix> mixes() const = 0;
  // Takes its tensors back from an unmixed definition (trained values).
  virtual void Undefine(const LayerKind& unmixed) = 0;

  // Tensors by tensor_specs() index (each a list; one entry for a single tensor).
  std::vector<std::vector<Tensor>>& tensors() { return tensors_; }
  const std::vector<std::vector<Tensor>>& tensors() const { return tensors_; }
  // The tensors of field `field` (empty when absent).
  const std::vector<Tensor>& tensors_of(const std::string& field) const;
  std::vector<Tensor>& tensors_of(const std::string& field);

 private:
  std::vector<std::vector<Tensor>> tensors_;
};

// The op a layer of kind `kind` (the schema's field name) is, with no fields read; null when no
// defined op has that name.
std::unique_ptr<DefinedOp> NewDefinedOp(const std::string& kind);
// The schema names of every defined op, for messages.
std::vector<std::string> DefinedOpKinds();

}  // namespace taxel::ir
