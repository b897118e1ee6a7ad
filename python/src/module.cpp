// The module bpql._bpql: the exact side (exact.cpp, learn.cpp) and, where the deep side is built, its
// environments (deep_envs.cpp) and training (deep_train.cpp). The package's public names are in python/bpql/__init__.py.
#include <pybind11/pybind11.h>

#include "bpql/support/version.hpp"

namespace py = pybind11;

namespace bpql::python {
void BindExact(py::module_& m);
void BindLearn(py::module_& m);
}
#if BPQL_DEEP
namespace bpql::deep::python {
void BindDeep(py::module_& m);
void BindTraining(py::module_& m);
}
#endif

PYBIND11_MODULE(_bpql, m) {
  m.doc() = "C++ core of the bpql package (use the names in bpql, not these)";
  // The build's version and commit, as `bpql --version` prints them (bpql.__version__).
  m.attr("__version__") = bpql::BuildVersion();
  m.attr("__git_commit__") = bpql::BuildCommit();
  bpql::python::BindExact(m);
  bpql::python::BindLearn(m);
#if BPQL_DEEP
  bpql::deep::python::BindDeep(m);
  bpql::deep::python::BindTraining(m);
  m.attr("has_deep") = true;
#else
  m.attr("has_deep") = false;
#endif
}
