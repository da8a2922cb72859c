// Photometric comparison of two images (`ugs-map compare`, tools/demo).
#pragma once

#include <string>

#include "ugs/formats/image.h"

namespace ugs {

struct ImageComparison {
  int width = 0, height = 0, channels = 0;
  double mse = 0;      // mean over pixels and channels, values in [0, 1]
  double psnr_db = 0;  // 10 log10(1 / mse); +infinity when identical
};

// Values are clamped to [0, 1] first, as an 8-bit file would store them.
// Throws std::invalid_argument when sizes or channel counts differ.
ImageComparison CompareImages(const Image& a, const Image& b);

// Reads both (ReadImage) and compares; errors name the files.
ImageComparison CompareImageFiles(const std::string& path_a, const std::string& path_b);

// "PSNR 27.31 dB (MSE 0.00186, 640x480x3)"; "PSNR inf dB" when identical.
std::string DescribeImageComparison(const ImageComparison& comparison);

}  // namespace ugs
