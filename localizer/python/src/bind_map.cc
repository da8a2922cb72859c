// A map (any source ReadMapSource reads) and its renders as numpy arrays.
#include <pybind11/stl.h>

#include <memory>

#include "bindings.h"
#include "numpy_convert.h"
#include "ugs/formats/map_file.h"
#include "ugs/formats/map_source.h"
#include "ugs/formats/splat_model.h"
#include "ugs/render/uncertainty_render.h"
#include "ugs/render/view_gaussians.h"

namespace ugs::python {
namespace {

// Shared with the Localizers built from it: a map is read once.
using SharedMap = std::shared_ptr<UncertaintyMap>;

py::dict RenderMap(const UncertaintyMap& map, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                   double near_plane, const std::array<float, 3>& background, int sh_degree, int appearance_index,
                   const std::string& uncertainty, int num_threads) {
  if (std::string e = camera.Validate(); !e.empty()) throw std::invalid_argument("camera: " + e);
  if (!camera.distortion.IsZero())
    throw std::invalid_argument("camera: renders are pinhole; pass camera.without_distortion() (the photo undistorted "
                                "to it is what the localizer matches)");
  RenderOptions options;
  options.near_plane = near_plane;
  std::copy(background.begin(), background.end(), options.background);
  options.sh_degree = sh_degree;
  options.appearance_index = appearance_index;
  options.num_threads = num_threads;
  if (std::string e = options.Validate(); !e.empty()) throw std::invalid_argument(e);
  const UncertaintyComposite composite = ParseUncertaintyComposite(uncertainty);
  RenderResult render;
  std::vector<float> u;
  {
    py::gil_scoped_release released;
    MapRenderer renderer;
    if (map.uncertainty.empty())
      renderer.Render(map.model, camera, cam_from_world, options, &render);
    else
      renderer.RenderWithUncertainty(map.model, map.uncertainty, camera, cam_from_world, options, composite, &render,
                                     &u);
  }
  py::dict out;
  out["rgb"] = ArrayFromPlanar(render.rgb, render.width, render.height, 3);
  out["alpha"] = ArrayFromPlanar(render.alpha, render.width, render.height, 1);
  out["depth"] = ArrayFromPlanar(render.depth, render.width, render.height, 1);
  out["depth_median"] = ArrayFromPlanar(render.depth_median, render.width, render.height, 1);
  out["uncertainty"] = u.empty() ? py::object(py::none()) : py::object(ArrayFromPlanar(u, render.width, render.height, 1));
  return out;
}

}  // namespace

void BindMap(py::module_& m) {
  py::class_<UncertaintyMap, SharedMap>(
      m, "Map",
      "A map: a map file (ugs-map bake / import), a splat file or a Scaffold-GS output folder; without baked "
      "uncertainty it is flat")
      .def(py::init([](const std::string& path, int scaffold_iteration) {
             MapSourceOptions options;
             options.scaffold_iteration = scaffold_iteration;
             py::gil_scoped_release released;
             return std::make_shared<UncertaintyMap>(ReadMapSource(path, options));
           }),
           py::arg("path"), py::arg("scaffold_iteration") = -1)
      .def_property_readonly("kind", [](const UncertaintyMap& map) { return SplatModelKindName(KindOf(map.model)); },
                             "'gaussians' or 'scaffold-gs'")
      .def_property_readonly("num_elements", [](const UncertaintyMap& map) { return NumElements(map.model); },
                             "Gaussians (or Scaffold-GS neural Gaussians)")
      .def_property_readonly("has_uncertainty", [](const UncertaintyMap& map) { return !map.uncertainty.empty(); })
      .def_property_readonly("has_retrieval_index", [](const UncertaintyMap& map) { return !map.retrieval.views.empty(); })
      .def_property_readonly("uncertainty",
                             [](const UncertaintyMap& map) {
                               return ArrayFromPlanar(map.uncertainty, int(map.uncertainty.size()), 1, 1).reshape(
                                   {py::ssize_t(map.uncertainty.size())});
                             },
                             "The baked per-element uncertainty (empty when not baked)")
      .def("describe", [](const UncertaintyMap& map) { return DescribeSplatModel(map.model); })
      .def("render", &RenderMap, py::arg("camera"), py::arg("cam_from_world"), py::arg("near_plane") = 0.01,
           py::arg("background") = std::array<float, 3>{0, 0, 0}, py::arg("sh_degree") = -1,
           py::arg("appearance_index") = -1, py::arg("uncertainty") = "paper", py::arg("num_threads") = 0,
           "Renders the map: a dict of float32 arrays, rgb (H x W x 3), alpha, depth (expected), depth_median "
           "(H x W), and uncertainty (H x W, the composite U of docs/uncertainty.md: 'paper' Eq. 7 or "
           "'released'; None for a map without baked uncertainty). Releases the GIL while it renders.");
}

}  // namespace ugs::python
