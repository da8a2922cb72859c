// The L1 + D-SSIM training loss and its gradient (photometric_loss.h).
#include "ugs/gradients/photometric_loss.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace ugs {
namespace {

constexpr int kRadius = 5;  // 11 taps
constexpr int kTaps = 2 * kRadius + 1;
constexpr double kC1 = 0.01 * 0.01;
constexpr double kC2 = 0.03 * 0.03;

// The reference's gaussian(11, 1.5), normalised to sum 1.
std::array<float, kTaps> Window() {
  std::array<double, kTaps> g{};
  double sum = 0;
  for (int i = 0; i < kTaps; ++i) sum += g[i] = std::exp(-double((i - kRadius) * (i - kRadius)) / (2.0 * 1.5 * 1.5));
  std::array<float, kTaps> w{};
  for (int i = 0; i < kTaps; ++i) w[i] = static_cast<float>(g[i] / sum);
  return w;
}

// Filters `planes` planar W H images in place with the separable window and
// zero padding; tmp holds planes * W H floats.
void FilterPlanes(float* data, int planes, int width, int height, std::vector<float>* tmp) {
  static const std::array<float, kTaps> w = Window();
  const std::size_t plane = std::size_t(width) * height;
  tmp->resize(plane * planes);
  // Horizontal: data -> tmp.
  tbb::parallel_for(tbb::blocked_range<int>(0, planes * height, 16), [&](const tbb::blocked_range<int>& r) {
    for (int row = r.begin(); row != r.end(); ++row) {
      const float* in = data + std::size_t(row) * width;
      float* out = tmp->data() + std::size_t(row) * width;
      for (int x = 0; x < width; ++x) {
        const int t0 = std::max(0, kRadius - x), t1 = std::min(kTaps, width - x + kRadius);
        float s = 0;
        for (int t = t0; t < t1; ++t) s += w[t] * in[x + t - kRadius];
        out[x] = s;
      }
    }
  });
  // Vertical: tmp -> data, a row at a time (columns contiguous).
  tbb::parallel_for(tbb::blocked_range<int>(0, planes * height, 8), [&](const tbb::blocked_range<int>& r) {
    for (int row = r.begin(); row != r.end(); ++row) {
      const int p = row / height, y = row % height;
      const float* base = tmp->data() + plane * p;
      float* out = data + plane * p + std::size_t(y) * width;
      std::fill(out, out + width, 0.0f);
      const int t0 = std::max(0, kRadius - y), t1 = std::min(kTaps, height - y + kRadius);
      for (int t = t0; t < t1; ++t) {
        const float* in = base + std::size_t(y + t - kRadius) * width;
        const float wt = w[t];
        for (int x = 0; x < width; ++x) out[x] += wt * in[x];
      }
    }
  });
}

void CheckSizes(std::size_t rendered, std::size_t target, std::size_t mask, int width, int height) {
  if (width <= 0 || height <= 0)
    throw std::invalid_argument("PhotometricLoss: invalid size " + std::to_string(width) + "x" + std::to_string(height));
  const std::size_t n = std::size_t(width) * height;
  if (rendered != 3 * n || target != 3 * n)
    throw std::invalid_argument("PhotometricLoss: images must hold 3 * " + std::to_string(width) + " * " +
                                std::to_string(height) + " values, got " + std::to_string(rendered) + " and " +
                                std::to_string(target));
  if (mask != 0 && mask != n)
    throw std::invalid_argument("PhotometricLoss: the mask must hold " + std::to_string(n) + " values, got " +
                                std::to_string(mask));
}

}  // namespace

std::string PhotometricLossOptions::Validate() const {
  if (!std::isfinite(lambda_dssim) || lambda_dssim < 0 || lambda_dssim > 1)
    return "lambda_dssim must be in [0, 1], got " + std::to_string(lambda_dssim);
  return "";
}

struct PhotometricLoss::Workspace {
  // Planar: [x (3), y (3), then filtered moments], each W H.
  std::vector<float> x, y, moments, partials, tmp;
  std::vector<double> row_sums;
};

PhotometricLoss::PhotometricLoss() : workspace_(std::make_unique<Workspace>()) {}
PhotometricLoss::~PhotometricLoss() = default;
PhotometricLoss::PhotometricLoss(PhotometricLoss&&) noexcept = default;
PhotometricLoss& PhotometricLoss::operator=(PhotometricLoss&&) noexcept = default;

PhotometricLossValue PhotometricLoss::Evaluate(std::span<const float> rendered, std::span<const float> target,
                                               std::span<const float> mask, int width, int height,
                                               const PhotometricLossOptions& options,
                                               std::vector<float>* d_rendered) {
  if (std::string error = options.Validate(); !error.empty())
    throw std::invalid_argument("PhotometricLossOptions: " + error);
  CheckSizes(rendered.size(), target.size(), mask.size(), width, height);
  Workspace& ws = *workspace_;
  const std::size_t n = std::size_t(width) * height;
  const bool masked = !mask.empty();

  // Planar masked copies.
  ws.x.resize(3 * n);
  ws.y.resize(3 * n);
  for (std::size_t p = 0; p < n; ++p) {
    const float m = masked ? mask[p] : 1.0f;
    for (int c = 0; c < 3; ++c) {
      ws.x[c * n + p] = rendered[3 * p + c] * m;
      ws.y[c * n + p] = target[3 * p + c] * m;
    }
  }
  double used = double(n);
  if (masked) {
    used = 0;
    for (std::size_t p = 0; p < n; ++p) used += mask[p];
  }
  PhotometricLossValue value;
  if (used <= 0) {  // nothing to compare: zero loss, zero gradient
    if (d_rendered) d_rendered->assign(3 * n, 0.0f);
    return value;
  }

  // Moments per channel: mx, my, exx, eyy, exy.
  ws.moments.resize(15 * n);
  for (int c = 0; c < 3; ++c) {
    float* m = ws.moments.data() + 5 * n * c;
    const float* x = ws.x.data() + c * n;
    const float* y = ws.y.data() + c * n;
    for (std::size_t p = 0; p < n; ++p) {
      m[p] = x[p];
      m[n + p] = y[p];
      m[2 * n + p] = x[p] * x[p];
      m[3 * n + p] = y[p] * y[p];
      m[4 * n + p] = x[p] * y[p];
    }
  }
  FilterPlanes(ws.moments.data(), 15, width, height, &ws.tmp);

  // SSIM map, its sum per row, and its partials (scaled by the mean's weight).
  const double ssim_scale = 1.0 / (3.0 * used);
  const bool grad = d_rendered != nullptr;
  if (grad) ws.partials.assign(9 * n, 0.0f);
  ws.row_sums.assign(std::size_t(3) * height, 0.0);
  tbb::parallel_for(tbb::blocked_range<int>(0, 3 * height, 8), [&](const tbb::blocked_range<int>& r) {
    for (int row = r.begin(); row != r.end(); ++row) {
      const int c = row / height, y = row % height;
      const float* m = ws.moments.data() + 5 * n * c;
      float* d = grad ? ws.partials.data() + 3 * n * c : nullptr;
      double sum = 0;
      for (int x = 0; x < width; ++x) {
        const std::size_t p = std::size_t(y) * width + x;
        const double w = masked ? mask[p] : 1.0;
        if (w == 0) continue;
        const double mx = m[p], my = m[n + p];
        const double sxx = m[2 * n + p] - mx * mx, syy = m[3 * n + p] - my * my, sxy = m[4 * n + p] - mx * my;
        const double a1 = 2 * mx * my + kC1, a2 = 2 * sxy + kC2;
        const double b1 = mx * mx + my * my + kC1, b2 = sxx + syy + kC2;
        const double s = a1 * a2 / (b1 * b2);
        sum += w * s;
        if (!d) continue;
        // dS / d the filtered moments; the sigmas' own dependence on mx is chained in.
        const double ds_dsxx = -s / b2, ds_dsxy = 2 * a1 / (b1 * b2);
        const double ds_dmx = 2 * my * a2 / (b1 * b2) - s * 2 * mx / b1 + ds_dsxx * (-2 * mx) + ds_dsxy * (-my);
        const double k = -options.lambda_dssim * ssim_scale * w;  // L = ... + lambda (1 - mean S)
        d[p] = static_cast<float>(k * ds_dmx);
        d[n + p] = static_cast<float>(k * ds_dsxx);
        d[2 * n + p] = static_cast<float>(k * ds_dsxy);
      }
      ws.row_sums[row] = sum;
    }
  });
  double ssim_sum = 0;
  for (double s : ws.row_sums) ssim_sum += s;
  value.ssim = ssim_sum * ssim_scale;

  double l1 = 0;
  for (std::size_t p = 0; p < n; ++p)
    for (int c = 0; c < 3; ++c) l1 += std::abs(double(ws.x[c * n + p]) - ws.y[c * n + p]);
  value.l1 = l1 / (3.0 * used);
  value.total = (1.0 - options.lambda_dssim) * value.l1 + options.lambda_dssim * (1.0 - value.ssim);
  if (!grad) return value;

  // Adjoint of the filter: filter the partials again, then chain to x.
  FilterPlanes(ws.partials.data(), 9, width, height, &ws.tmp);
  d_rendered->resize(3 * n);
  const float l1_scale = static_cast<float>((1.0 - options.lambda_dssim) / (3.0 * used));
  for (std::size_t p = 0; p < n; ++p) {
    const float m = masked ? mask[p] : 1.0f;
    for (int c = 0; c < 3; ++c) {
      const float* d = ws.partials.data() + 3 * n * c;
      const float x = ws.x[c * n + p], y = ws.y[c * n + p];
      const float diff = x - y;
      const float sign = diff > 0 ? 1.0f : (diff < 0 ? -1.0f : 0.0f);
      const float g = d[p] + 2.0f * x * d[n + p] + y * d[2 * n + p] + l1_scale * sign;
      (*d_rendered)[3 * p + c] = g * m;
    }
  }
  return value;
}

double MeanSsimRgb(std::span<const float> a, std::span<const float> b, int width, int height) {
  PhotometricLoss loss;
  PhotometricLossOptions options;
  options.lambda_dssim = 1.0;
  return loss.Evaluate(a, b, {}, width, height, options, nullptr).ssim;
}

}  // namespace ugs
