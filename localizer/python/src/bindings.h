// Each part of the module binds its own types (module.cc calls them in
// order: the later parts use the earlier parts' types).
#pragma once

#include <pybind11/pybind11.h>

namespace ugs::python {

void BindFormats(pybind11::module_& m);    // Camera, Rigid3d, Q.json, R.json, images
void BindMap(pybind11::module_& m);        // Map and its renders
void BindLocalizer(pybind11::module_& m);  // LocalizeOptions, LocalizeResult, Localizer

}  // namespace ugs::python
