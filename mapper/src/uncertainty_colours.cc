#include "ugs/mapper/uncertainty_colours.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

#include "ugs/formats/error.h"
#include "ugs/formats/image.h"

namespace ugs {
namespace {

// OpenCV's viridis (cv::COLORMAP_VIRIDIS, the matplotlib map), 256 entries,
// taken once: a well-kept table rather than one typed in here.
const std::vector<std::array<float, 3>>& ViridisTable() {
  static const std::vector<std::array<float, 3>> table = [] {
    cv::Mat ramp(1, 256, CV_8UC1);
    for (int i = 0; i < 256; ++i) ramp.at<uint8_t>(0, i) = static_cast<uint8_t>(i);
    cv::Mat bgr;
    cv::applyColorMap(ramp, bgr, cv::COLORMAP_VIRIDIS);
    std::vector<std::array<float, 3>> out(256);
    for (int i = 0; i < 256; ++i) {
      const cv::Vec3b c = bgr.at<cv::Vec3b>(0, i);
      out[i] = {c[2] / 255.f, c[1] / 255.f, c[0] / 255.f};
    }
    return out;
  }();
  return table;
}

double Percentile(std::vector<double> values, double p) {
  const double at = p / 100 * double(values.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(at));
  std::nth_element(values.begin(), values.begin() + lo, values.end());
  const double a = values[lo];
  if (lo + 1 >= values.size()) return a;
  const double b = *std::min_element(values.begin() + lo + 1, values.end());
  return a + (at - double(lo)) * (b - a);
}

// log10 of an uncertainty; non-positive values (none are baked: the
// variance is a sum of 1 / (F + lambda)) sit at the bottom.
double Log10(float u) { return u > 0 && std::isfinite(u) ? std::log10(double(u)) : -HUGE_VAL; }

std::string Tick(double log10_value) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.3g", std::pow(10.0, log10_value));
  return text;
}

}  // namespace

std::string UncertaintyColourOptions::Validate() const {
  if (!(low_percentile >= 0 && low_percentile < high_percentile && high_percentile <= 100)) {
    return "the colour map's percentiles must satisfy 0 <= low < high <= 100, got " + std::to_string(low_percentile) +
           " and " + std::to_string(high_percentile);
  }
  return "";
}

std::array<float, 3> Viridis(double t) {
  const auto& table = ViridisTable();
  const double x = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0) * 255.0;
  const int i = std::min(254, static_cast<int>(x));
  const float f = static_cast<float>(x - i);
  std::array<float, 3> c;
  for (int k = 0; k < 3; ++k) c[k] = table[i][k] + f * (table[i + 1][k] - table[i][k]);
  return c;
}

UncertaintyColourScale ColourByUncertainty(const std::vector<float>& uncertainty,
                                           const std::vector<float>& information,
                                           const UncertaintyColourOptions& options, std::vector<float>* rgb) {
  if (const std::string e = options.Validate(); !e.empty()) throw std::invalid_argument(e);
  if (uncertainty.empty()) throw std::invalid_argument("no Gaussians to colour");
  if (!information.empty() && information.size() != uncertainty.size()) {
    throw std::invalid_argument("uncertainty and information differ in size (" + std::to_string(uncertainty.size()) +
                                " against " + std::to_string(information.size()) + ")");
  }
  UncertaintyColourScale scale;
  scale.num_gaussians = uncertainty.size();
  const auto constrained = [&](std::size_t i) { return information.empty() || information[i] > 0; };
  std::vector<double> logs;
  for (std::size_t i = 0; i < uncertainty.size(); ++i)
    if (constrained(i) && std::isfinite(Log10(uncertainty[i]))) logs.push_back(Log10(uncertainty[i]));
  if (!logs.empty()) {
    scale.log10_min = Percentile(logs, options.low_percentile);
    scale.log10_max = Percentile(logs, options.high_percentile);
  }
  // One value everywhere (or none): a decade around it, so the colour is the
  // map's middle and the bar still reads.
  if (!(scale.log10_max > scale.log10_min)) {
    scale.log10_min -= 0.5;
    scale.log10_max = scale.log10_min + 1;
  }
  const double span = scale.log10_max - scale.log10_min;
  rgb->assign(3 * uncertainty.size(), 0.f);
  for (std::size_t i = 0; i < uncertainty.size(); ++i) {
    std::array<float, 3> c = scale.unconstrained_rgb;
    if (constrained(i)) {
      const double v = Log10(uncertainty[i]);
      scale.num_below += v < scale.log10_min;
      scale.num_above += v > scale.log10_max;
      c = Viridis((v - scale.log10_min) / span);
    } else {
      ++scale.num_unconstrained;
    }
    std::copy(c.begin(), c.end(), rgb->begin() + 3 * i);
  }
  for (int s = 0; s <= 10; ++s) scale.stops.push_back(Viridis(s / 10.0));
  return scale;
}

std::string UncertaintyScaleJsonPath(const std::string& ply_path) { return ply_path + ".scale.json"; }
std::string UncertaintyScalePngPath(const std::string& ply_path) { return ply_path + ".scale.png"; }

void WriteUncertaintyColourScale(const std::string& ply_path, const UncertaintyColourScale& scale) {
  nlohmann::json stops = nlohmann::json::array();
  for (std::size_t s = 0; s < scale.stops.size(); ++s) {
    const double v = scale.log10_min + (scale.log10_max - scale.log10_min) * double(s) / double(scale.stops.size() - 1);
    stops.push_back({{"log10_uncertainty", v}, {"uncertainty", std::pow(10.0, v)}, {"rgb", scale.stops[s]}});
  }
  const nlohmann::json j = {
      {"format", "ugs-uncertainty-colours"},
      {"version", 1},
      {"quantity", "log10 of the baked uncertainty (docs/uncertainty.md)"},
      {"colour_map", scale.colour_map},
      {"log10_min", scale.log10_min},
      {"log10_max", scale.log10_max},
      {"uncertainty_min", std::pow(10.0, scale.log10_min)},
      {"uncertainty_max", std::pow(10.0, scale.log10_max)},
      {"unconstrained_rgb", scale.unconstrained_rgb},
      {"num_gaussians", scale.num_gaussians},
      {"num_unconstrained", scale.num_unconstrained},
      {"num_below_min", scale.num_below},
      {"num_above_max", scale.num_above},
      {"stops", stops}};
  const std::string json_path = UncertaintyScaleJsonPath(ply_path);
  std::ofstream out(json_path);
  out << j.dump(2) << "\n";
  out.close();
  if (!out) throw FormatError(json_path, "", "cannot be written.");

  // The colour bar: the map left to right, five labelled ticks, and the
  // unconstrained colour's swatch.
  constexpr int kWidth = 640, kHeight = 110, kBar = 40, kMargin = 30, kSwatch = 110;
  cv::Mat bar(kHeight, kWidth, CV_8UC3, cv::Scalar(255, 255, 255));
  const int bar_width = kWidth - 2 * kMargin - kSwatch;
  for (int x = 0; x < bar_width; ++x) {
    const std::array<float, 3> c = Viridis(double(x) / (bar_width - 1));
    cv::line(bar, {kMargin + x, 10}, {kMargin + x, 10 + kBar}, cv::Scalar(255 * c[2], 255 * c[1], 255 * c[0]));
  }
  const cv::Scalar black(0, 0, 0);
  for (int t = 0; t <= 4; ++t) {
    const int x = kMargin + t * (bar_width - 1) / 4;
    cv::line(bar, {x, 10 + kBar}, {x, 16 + kBar}, black);
    const std::string label = Tick(scale.log10_min + (scale.log10_max - scale.log10_min) * t / 4.0);
    int baseline = 0;
    const cv::Size size = cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, 0.45, 1, &baseline);
    const int left = std::clamp(x - size.width / 2, 2, kWidth - kSwatch - size.width);
    cv::putText(bar, label, {left, 32 + kBar}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  }
  cv::putText(bar, "baked uncertainty (log scale): well constrained -> poorly", {kMargin, 54 + kBar},
              cv::FONT_HERSHEY_SIMPLEX, 0.42, black, 1, cv::LINE_AA);
  const int sx = kWidth - kSwatch;
  const auto& u = scale.unconstrained_rgb;
  cv::rectangle(bar, {sx, 10}, {sx + 30, 10 + kBar}, cv::Scalar(255 * u[2], 255 * u[1], 255 * u[0]), cv::FILLED);
  cv::putText(bar, "no view", {sx + 36, 26}, cv::FONT_HERSHEY_SIMPLEX, 0.42, black, 1, cv::LINE_AA);
  cv::putText(bar, "constrains", {sx + 36, 44}, cv::FONT_HERSHEY_SIMPLEX, 0.42, black, 1, cv::LINE_AA);
  Image image(kWidth, kHeight, 3);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x) {
      const cv::Vec3b c = bar.at<cv::Vec3b>(y, x);
      for (int k = 0; k < 3; ++k) image.at(x, y, k) = c[2 - k] / 255.f;
    }
  WritePng(UncertaintyScalePngPath(ply_path), image);
}

}  // namespace ugs
