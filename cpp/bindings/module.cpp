// The formation_cpp Python module: one PYBIND11_MODULE, each area binds itself.
#include <pybind11/pybind11.h>

#include "formation/types.hpp"

namespace py = pybind11;

void bind_core(py::module_& m);
void bind_vision(py::module_& m);
void bind_neighbours(py::module_& m);

PYBIND11_MODULE(formation_cpp, m) {
  m.doc() = "formation C++ core: exact-arc predictor, l-phi geometry, acceleration-window "
            "predictive formation controller";
  m.attr("__version__") = "0.1.0";
  // Setup errors (invalid config or argument) become ValueError with the message that
  // names the field.
  py::register_exception<formation::Error>(m, "FormationError", PyExc_ValueError);
  bind_core(m);
  bind_vision(m);
  bind_neighbours(m);
}
