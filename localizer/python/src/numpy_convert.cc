#include "numpy_convert.h"

#include <cstring>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>

namespace ugs::python {
namespace {

std::string ShapeText(const py::array& array) {
  std::string text = "(";
  for (py::ssize_t d = 0; d < array.ndim(); ++d) text += (d ? ", " : "") + std::to_string(array.shape(d));
  return text + (array.ndim() == 1 ? ",)" : ")");
}

}  // namespace

Image ImageFromArray(const py::array& array) {
  if (array.ndim() != 2 && array.ndim() != 3)
    throw std::invalid_argument("image: shape " + ShapeText(array) + ": expected H x W or H x W x C");
  const int height = int(array.shape(0)), width = int(array.shape(1));
  const int channels = array.ndim() == 3 ? int(array.shape(2)) : 1;
  if (height <= 0 || width <= 0 || channels <= 0 || channels > 4)
    throw std::invalid_argument("image: shape " + ShapeText(array) + ": expected 1 to 4 channels and a non-empty size");
  Image image(width, height, channels);
  if (py::isinstance<py::array_t<std::uint8_t>>(array)) {
    const auto bytes = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(array);
    // The conversion ReadImage applies to an 8-bit file (formats/src/image.cc).
    const cv::Mat in(height, width, CV_8UC(channels), const_cast<std::uint8_t*>(bytes.data()));
    cv::Mat out(height, width, CV_32FC(channels), image.data.data());
    in.convertTo(out, CV_32F, 1.0 / 255);
    return image;
  }
  if (!py::isinstance<py::array_t<float>>(array) && !py::isinstance<py::array_t<double>>(array))
    throw std::invalid_argument("image: dtype " + std::string(py::str(array.dtype())) +
                                ": expected uint8, float32 or float64");
  const auto floats = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(array);
  std::memcpy(image.data.data(), floats.data(), image.data.size() * sizeof(float));
  return image;
}

py::array_t<float> ArrayFromImage(const Image& image) {
  return ArrayFromPlanar(image.data, image.width, image.height, image.channels);
}

py::array_t<float> ArrayFromPlanar(const std::vector<float>& values, int width, int height, int channels) {
  std::vector<py::ssize_t> shape = {height, width};
  if (channels > 1) shape.push_back(channels);
  py::array_t<float> array(shape);
  std::memcpy(array.mutable_data(), values.data(), std::size_t(width) * height * channels * sizeof(float));
  return array;
}

py::dict StageTimesDict(const std::vector<StageTime>& stage_times) {
  py::dict d;
  for (const StageTime& s : stage_times) d[py::str(s.stage)] = s.ms;
  return d;
}

}  // namespace ugs::python
