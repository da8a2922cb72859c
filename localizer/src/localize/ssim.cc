#include "ugs/localize/ssim.h"

#include "grey.h"

#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

namespace ugs {
using localize_internal::GreyFloat;

double MeanSsim(const Image& a, const Image& b, const std::vector<float>* mask) {
  if (a.width != b.width || a.height != b.height || a.width <= 0 || a.height <= 0)
    throw std::invalid_argument("MeanSsim: sizes differ or are empty (" + std::to_string(a.width) + "x" +
                                std::to_string(a.height) + " vs " + std::to_string(b.width) + "x" +
                                std::to_string(b.height) + ")");
  if (mask != nullptr && mask->size() != std::size_t(a.width) * a.height)
    throw std::invalid_argument("MeanSsim: mask size does not match the images");
  const cv::Mat x = GreyFloat(a), y = GreyFloat(b);
  const auto blur = [](const cv::Mat& m) {
    cv::Mat out;
    cv::GaussianBlur(m, out, cv::Size(11, 11), 1.5, 1.5, cv::BORDER_REFLECT);
    return out;
  };
  const cv::Mat mu_x = blur(x), mu_y = blur(y);
  const cv::Mat sxx = blur(x.mul(x)) - mu_x.mul(mu_x);
  const cv::Mat syy = blur(y.mul(y)) - mu_y.mul(mu_y);
  const cv::Mat sxy = blur(x.mul(y)) - mu_x.mul(mu_y);
  constexpr double c1 = 0.01 * 0.01, c2 = 0.03 * 0.03;
  double sum = 0;
  std::size_t count = 0;
  for (int r = 0; r < a.height; ++r)
    for (int c = 0; c < a.width; ++c) {
      if (mask != nullptr && (*mask)[std::size_t(r) * a.width + c] == 0) continue;
      const double mx = mu_x.at<float>(r, c), my = mu_y.at<float>(r, c);
      const double num = (2 * mx * my + c1) * (2 * sxy.at<float>(r, c) + c2);
      const double den = (mx * mx + my * my + c1) * (sxx.at<float>(r, c) + syy.at<float>(r, c) + c2);
      sum += num / den;
      ++count;
    }
  return count > 0 ? sum / count : 0.0;
}

}  // namespace ugs
