#include "ugs/mapper/image_compare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace ugs {
namespace {

std::string SizeText(const Image& image) {
  return std::to_string(image.width) + "x" + std::to_string(image.height) + "x" + std::to_string(image.channels);
}

}  // namespace

ImageComparison CompareImages(const Image& a, const Image& b) {
  if (a.width != b.width || a.height != b.height || a.channels != b.channels)
    throw std::invalid_argument("images differ in size: " + SizeText(a) + " vs " + SizeText(b));
  ImageComparison result;
  result.width = a.width;
  result.height = a.height;
  result.channels = a.channels;
  double sum = 0;
  for (std::size_t i = 0; i < a.data.size(); ++i) {
    const double d = std::clamp(double(a.data[i]), 0.0, 1.0) - std::clamp(double(b.data[i]), 0.0, 1.0);
    sum += d * d;
  }
  result.mse = a.data.empty() ? 0.0 : sum / double(a.data.size());
  result.psnr_db = result.mse > 0 ? 10.0 * std::log10(1.0 / result.mse) : std::numeric_limits<double>::infinity();
  return result;
}

ImageComparison CompareImageFiles(const std::string& path_a, const std::string& path_b) {
  const Image a = ReadImage(path_a);
  const Image b = ReadImage(path_b);
  try {
    return CompareImages(a, b);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path_a + " vs " + path_b + ": " + e.what());
  }
}

}  // namespace ugs

namespace ugs {

std::string DescribeImageComparison(const ImageComparison& c) {
  char text[160];
  if (std::isinf(c.psnr_db))
    std::snprintf(text, sizeof(text), "PSNR inf dB (identical, %dx%dx%d)", c.width, c.height, c.channels);
  else
    std::snprintf(text, sizeof(text), "PSNR %.2f dB (MSE %.3g, %dx%dx%d)", c.psnr_db, c.mse, c.width, c.height,
                  c.channels);
  return text;
}

}  // namespace ugs
