// numpy and Python <-> the runtime's types: images, planar buffers, stage
// times. Copies, never views: what a caller passes may change or die after
// the call.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <vector>

#include "ugs/formats/image.h"
#include "ugs/formats/results.h"

namespace ugs::python {

namespace py = pybind11;

// An H x W (grey) or H x W x C image: uint8 (scaled by 1/255 exactly as
// ReadImage scales an 8-bit PNG, so that a photo decoded in Python localizes
// like the same file read by ugs-loc), or float32 / float64 in [0, 1].
// Throws std::invalid_argument naming the shape or dtype it cannot take.
Image ImageFromArray(const py::array& array);

// H x W x C float32 (H x W when C is 1).
py::array_t<float> ArrayFromImage(const Image& image);

// A planar buffer of width * height * channels floats as H x W (x C).
py::array_t<float> ArrayFromPlanar(const std::vector<float>& values, int width, int height, int channels);

// Stage name -> milliseconds, in pipeline order (a dict keeps insertion order).
py::dict StageTimesDict(const std::vector<StageTime>& stage_times);

}  // namespace ugs::python
