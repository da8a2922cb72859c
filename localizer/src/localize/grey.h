// The float grey image the localizer's image comparisons (SSIM, photometric
// alignment) work on.
#pragma once

#include <opencv2/core.hpp>

#include "ugs/formats/image.h"

namespace ugs::localize_internal {

// CV_32F, height x width: BT.601 weights on RGB, the channel itself on grey.
inline cv::Mat GreyFloat(const Image& image) {
  cv::Mat grey(image.height, image.width, CV_32F);
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      grey.at<float>(y, x) = image.channels >= 3 ? 0.299f * image.at(x, y, 0) + 0.587f * image.at(x, y, 1) +
                                                       0.114f * image.at(x, y, 2)
                                                 : image.at(x, y, 0);
    }
  return grey;
}

}  // namespace ugs::localize_internal
