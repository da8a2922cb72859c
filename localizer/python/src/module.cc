// The Python module `ugs` (docs/python.md): a thin layer over the runtime's
// C++ API; every computation is the C++ one, so results equal ugs-loc's.
#include <pybind11/pybind11.h>

#include "bindings.h"
#include "ugs/formats/error.h"
#include "ugs/version.h"

PYBIND11_MODULE(ugs, m) {
  m.doc() = "UGS-Loc: camera relocalization against Gaussian-splat maps (docs/python.md)";
  m.attr("__version__") = UGS_VERSION_STRING;
  // Unreadable or malformed files: the message names the file, the field and
  // the value. A ValueError, as the bad input it is.
  pybind11::register_exception<ugs::FormatError>(m, "FormatError", PyExc_ValueError);
  ugs::python::BindFormats(m);
  ugs::python::BindMap(m);
  ugs::python::BindLocalizer(m);
}
