// Shared by the Python module's binding files: how taxel's statuses become Python exceptions.
#pragma once

#include <pybind11/pybind11.h>

#include <stdexcept>
#include <string>

#include "support/status.h"

namespace taxel::python {

// taxel.Error (a RuntimeError): a model, plan, weights or data file that taxel refused, with
// taxel's own message (the one the CLI prints after "taxel: error: ").
class TaxelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline void ThrowIfError(const Status& status) {
  if (!status.ok()) throw TaxelError(status.message());
}
// Bad arrays passed in from Python raise ValueError with the same message.
inline void ThrowValueIfError(const Status& status) {
  if (!status.ok()) throw pybind11::value_error(status.message());
}

// Runs `work` (taxel's own code, which never touches Python objects) with the GIL released.
template <class Work>
auto WithoutGil(Work&& work) {
  pybind11::gil_scoped_release release;
  return work();
}

void BindPlan(pybind11::module_& m);
void BindTools(pybind11::module_& m);

}  // namespace taxel::python
