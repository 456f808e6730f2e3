// taxel._taxel: the compiled part of the taxel Python package (taxel/__init__.py re-exports it).
#include <pybind11/pybind11.h>

#include "python/bindings.h"
#include "support/version.h"

PYBIND11_MODULE(_taxel, m) {
  m.doc() = "taxel: compile, run and train tactile graph neural networks (spiking and hypergraph)";
  m.attr("__version__") = taxel::kVersion;
  pybind11::register_exception<taxel::python::TaxelError>(m, "Error", PyExc_RuntimeError);
  taxel::python::BindPlan(m);
  taxel::python::BindTools(m);
}
