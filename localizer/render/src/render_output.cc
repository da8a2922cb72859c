#include "ugs/render/render_output.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <stdexcept>


namespace ugs {
namespace {

std::string Lowercase(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return text;
}

// One pixel-interleaved buffer (count values per pixel) into planar channels.
void AppendPlanes(const std::vector<float>& interleaved, std::size_t num_pixels, int count,
                  const std::vector<std::string>& names, std::vector<ExrChannel>* out) {
  for (int c = 0; c < count; ++c) {
    ExrChannel channel{names[c], std::vector<float>(num_pixels)};
    for (std::size_t p = 0; p < num_pixels; ++p) channel.values[p] = interleaved[p * count + c];
    out->push_back(std::move(channel));
  }
}

}  // namespace

RenderFileKind RenderFileKindFromPath(const std::string& path) {
  const std::string extension = Lowercase(std::filesystem::path(path).extension().string());
  if (extension == ".png") return RenderFileKind::kPng;
  if (extension == ".exr") return RenderFileKind::kExr;
  throw std::invalid_argument(path + ": unknown output extension \"" + extension + "\" (use .png or .exr)");
}

Image RenderResultToImage(const RenderResult& render) {
  Image image(render.width, render.height, 3);
  image.data = render.rgb;
  return image;
}

std::vector<ExrChannel> RenderResultToExrChannels(const RenderResult& render) {
  const std::size_t num_pixels = std::size_t(render.width) * render.height;
  std::vector<ExrChannel> channels;
  AppendPlanes(render.rgb, num_pixels, 3, {"R", "G", "B"}, &channels);
  channels.push_back({"A", render.alpha});
  channels.push_back({"depth", render.depth});
  channels.push_back({"depth_median", render.depth_median});
  ExrChannel n_contrib{"n_contrib", std::vector<float>(num_pixels)};
  for (std::size_t p = 0; p < num_pixels; ++p) n_contrib.values[p] = float(render.n_contrib[p]);
  channels.push_back(std::move(n_contrib));
  std::vector<std::string> extra_names;
  for (int e = 0; e < render.num_extra; ++e) extra_names.push_back("extra_" + std::to_string(e));
  AppendPlanes(render.extra, num_pixels, render.num_extra, extra_names, &channels);
  return channels;
}

void WriteRenderResult(const std::string& path, const RenderResult& render, const std::vector<float>* uncertainty) {
  switch (RenderFileKindFromPath(path)) {
    case RenderFileKind::kPng:
      WritePng(path, RenderResultToImage(render));
      break;
    case RenderFileKind::kExr: {
      std::vector<ExrChannel> channels = RenderResultToExrChannels(render);
      if (uncertainty) channels.push_back({"uncertainty", *uncertainty});
      WriteExr(path, render.width, render.height, channels);
      break;
    }
  }
}

namespace {

// Turbo colour map (Mikhailov 2019), polynomial fit: t in [0, 1] -> RGB.
void Turbo(float t, float* rgb) {
  const double x = std::clamp(double(t), 0.0, 1.0);
  const double r = 0.13572138 + x * (4.61539260 + x * (-42.66032258 + x * (132.13108234 + x * (-152.94239396 + x * 59.28637943))));
  const double g = 0.09140261 + x * (2.19418839 + x * (4.84296658 + x * (-14.18503333 + x * (4.27729857 + x * 2.82956604))));
  const double b = 0.10667330 + x * (12.64194608 + x * (-60.58204836 + x * (110.36276771 + x * (-89.90310912 + x * 27.34824973))));
  rgb[0] = float(std::clamp(r, 0.0, 1.0));
  rgb[1] = float(std::clamp(g, 0.0, 1.0));
  rgb[2] = float(std::clamp(b, 0.0, 1.0));
}

float NthValue(std::vector<float> values, double q) {
  const std::size_t k = static_cast<std::size_t>(q * (values.size() - 1));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

}  // namespace

Image UncertaintyColormap(const std::vector<float>& uncertainty, const RenderResult& render) {
  Image image(render.width, render.height, 3);
  std::vector<float> with_geometry;
  for (std::size_t p = 0; p < uncertainty.size(); ++p)
    if (render.n_contrib[p] > 0) with_geometry.push_back(uncertainty[p]);
  if (with_geometry.empty()) return image;
  const float lo = NthValue(with_geometry, 0.05), hi = NthValue(with_geometry, 0.95);
  const float range = hi > lo ? hi - lo : 1.0f;
  for (std::size_t p = 0; p < uncertainty.size(); ++p)
    if (render.n_contrib[p] > 0) Turbo((uncertainty[p] - lo) / range, &image.data[3 * p]);
  return image;
}

std::string ColormapPath(const std::string& output_path) {
  const std::filesystem::path path(output_path);
  return (path.parent_path() / (path.stem().string() + "_uncertainty.png")).string();
}

}  // namespace ugs
