#include "ugs/localize/appearance.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace ugs {
namespace {

// Values in [0, 1] binned finely enough (1/4096) that a quantile read from
// the histogram is exact to well below an 8-bit step; O(pixels), where
// sorting each channel twice per particle would cost more than the fit.
class Histogram {
 public:
  static constexpr int kBins = 4096;
  void Add(double v) {
    const int b = std::clamp(int(v * kBins), 0, kBins - 1);
    ++counts_[b];
    ++total_;
  }
  // The q-quantile, linear within its bin.
  double Quantile(double q) const {
    const double target = q * double(total_);
    double below = 0;
    for (int b = 0; b < kBins; ++b) {
      if (below + counts_[b] >= target && counts_[b] > 0)
        return (b + (target - below) / counts_[b]) / kBins;
      below += counts_[b];
    }
    return 1.0;
  }

 private:
  std::vector<double> counts_ = std::vector<double>(kBins, 0.0);
  double total_ = 0;
};

double Grey(const Image& image, std::size_t pixel) {
  const float* p = &image.data[pixel * image.channels];
  return image.channels >= 3 ? 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2] : p[0];
}

// Least-squares line photo = gain * render + offset through the matched
// quantiles that neither image clips (a clipped quantile says only that the
// value is beyond the range).
bool FitLine(const Histogram& photo, const Histogram& render, const AppearanceOptions& o, double* gain,
             double* offset) {
  constexpr double kClipped = 1.0 / 255;
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (int k = 0; k < o.num_quantiles; ++k) {
    const double q = o.num_quantiles == 1 ? 0.5
                                          : o.low_quantile + (o.high_quantile - o.low_quantile) * k / (o.num_quantiles - 1);
    const double x = render.Quantile(q), y = photo.Quantile(q);
    if (x <= kClipped || x >= 1 - kClipped || y <= kClipped || y >= 1 - kClipped) continue;
    n += 1, sx += x, sy += y, sxx += x * x, sxy += x * y;
  }
  if (n < 2) return false;
  const double var = sxx - sx * sx / n;
  if (!(var > 1e-10)) return false;  // a uniform render: no contrast to scale
  *gain = std::clamp((sxy - sx * sy / n) / var, 1.0 / o.max_gain, o.max_gain);
  *offset = (sy - *gain * sx) / n;
  return true;
}

// One channel's samples: photo and render values at the covered pixels.
struct Samples {
  std::vector<float> photo, render;
};

// Refines a line from the quantile fit by iteratively reweighted moment
// matching: Tukey weights on the residuals photo - (gain render + offset)
// (scale from their median absolute deviation) leave out the pixels that
// show something else (an object the map lacks, a highlight), and the gain
// is the ratio of the weighted standard deviations, which a few pixels of
// misalignment do not bias (unlike the regression slope, which it shrinks).
void RefineLine(const Samples& samples, int iterations, double max_gain, double* gain, double* offset) {
  const std::size_t n = samples.photo.size();
  if (n < 16) return;
  std::vector<double> residual(n), abs_residual(n);
  for (int it = 0; it < iterations; ++it) {
    for (std::size_t i = 0; i < n; ++i) {
      residual[i] = samples.photo[i] - (*gain * samples.render[i] + *offset);
      abs_residual[i] = std::abs(residual[i]);
    }
    std::nth_element(abs_residual.begin(), abs_residual.begin() + n / 2, abs_residual.end());
    // 1/255: an 8-bit step, so that a near-exact fit does not weight noise.
    const double cutoff = 4.685 * std::max(1.4826 * abs_residual[n / 2], 1.0 / 255);
    double w_sum = 0, sp = 0, sr = 0, spp = 0, srr = 0, spr = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double u = residual[i] / cutoff;
      if (std::abs(u) >= 1) continue;
      const double w = (1 - u * u) * (1 - u * u);
      const double p = samples.photo[i], r = samples.render[i];
      w_sum += w, sp += w * p, sr += w * r, spp += w * p * p, srr += w * r * r, spr += w * p * r;
    }
    if (!(w_sum > 8)) return;
    const double mp = sp / w_sum, mr = sr / w_sum;
    const double var_p = spp / w_sum - mp * mp, var_r = srr / w_sum - mr * mr, cov = spr / w_sum - mp * mr;
    if (!(var_r > 1e-10) || !(cov > 0)) return;  // no contrast, or not the same picture
    *gain = std::clamp(std::sqrt(std::max(var_p, 0.0) / var_r), 1.0 / max_gain, max_gain);
    *offset = mp - *gain * mr;
  }
}

}  // namespace

std::string AppearanceOptions::Validate() const {
  std::ostringstream out;
  if (!(min_alpha >= 0 && min_alpha <= 1))
    out << "min_alpha must be in [0, 1], got " << min_alpha;
  else if (!(low_quantile >= 0 && low_quantile < high_quantile && high_quantile <= 1))
    out << "the quantile range must satisfy 0 <= low_quantile < high_quantile <= 1, got [" << low_quantile << ", "
        << high_quantile << "]";
  else if (num_quantiles < 2 || num_quantiles > 1000)
    out << "num_quantiles must be in [2, 1000], got " << num_quantiles;
  else if (!(min_covered_fraction >= 0 && min_covered_fraction <= 1))
    out << "min_covered_fraction must be in [0, 1], got " << min_covered_fraction;
  else if (!(max_gain >= 1) || !std::isfinite(max_gain))
    out << "max_gain must be finite and >= 1, got " << max_gain;
  else if (refinement_iterations < 0 || refinement_iterations > 100)
    out << "refinement_iterations must be in [0, 100], got " << refinement_iterations;
  return out.str();
}

AppearanceFit FitAppearance(const Image& photo, const Image& render, const std::vector<float>& render_alpha,
                            const AppearanceOptions& options) {
  if (std::string e = options.Validate(); !e.empty()) throw std::invalid_argument("AppearanceOptions: " + e);
  if (photo.width != render.width || photo.height != render.height || render.channels != 3 ||
      (photo.channels != 1 && photo.channels != 3))
    throw std::invalid_argument("FitAppearance: the photo (" + std::to_string(photo.width) + "x" +
                                std::to_string(photo.height) + "x" + std::to_string(photo.channels) +
                                ") and the RGB render (" + std::to_string(render.width) + "x" +
                                std::to_string(render.height) + "x" + std::to_string(render.channels) +
                                ") must have the same size");
  const std::size_t pixels = std::size_t(render.width) * render.height;
  if (render_alpha.size() != pixels)
    throw std::invalid_argument("FitAppearance: " + std::to_string(render_alpha.size()) + " alpha values for " +
                                std::to_string(pixels) + " pixels");
  const bool per_channel = photo.channels == 3;
  std::array<Histogram, 3> photo_hist, render_hist;
  std::array<Samples, 3> samples;
  // Every other pixel of every other row: the statistics of a quarter of
  // the pixels are as good, and the fit runs for every particle.
  constexpr float kClipped = 1.0f / 255;
  AppearanceFit fit;
  for (int y = 0; y < render.height; y += 2)
    for (int x = 0; x < render.width; x += 2) {
      const std::size_t i = std::size_t(y) * render.width + x;
      if (!(render_alpha[i] >= options.min_alpha)) continue;
      ++fit.num_pixels;
      for (int c = 0; c < (per_channel ? 3 : 1); ++c) {
        const float p = photo.data[i * photo.channels + c];
        const float r = per_channel ? render.data[3 * i + c] : float(Grey(render, i));
        photo_hist[c].Add(p);
        render_hist[c].Add(r);
        if (p > kClipped && p < 1 - kClipped && r > kClipped && r < 1 - kClipped) {
          samples[c].photo.push_back(p);
          samples[c].render.push_back(r);
        }
      }
    }
  if (fit.num_pixels < std::max(16.0, options.min_covered_fraction * double(pixels) / 4)) return fit;
  for (int c = 0; c < (per_channel ? 3 : 1); ++c) {
    if (!FitLine(photo_hist[c], render_hist[c], options, &fit.gain[c], &fit.offset[c])) return AppearanceFit{};
    RefineLine(samples[c], options.refinement_iterations, options.max_gain, &fit.gain[c], &fit.offset[c]);
  }
  if (!per_channel) {
    fit.gain = {fit.gain[0], fit.gain[0], fit.gain[0]};
    fit.offset = {fit.offset[0], fit.offset[0], fit.offset[0]};
  }
  fit.valid = true;
  return fit;
}

double MeanAbsoluteDifference(const Image& photo, const Image& render, const std::vector<float>& render_alpha,
                              double min_alpha) {
  const std::size_t pixels = std::size_t(render.width) * render.height;
  if (photo.width != render.width || photo.height != render.height || render.channels != 3 ||
      (photo.channels != 1 && photo.channels != 3) || render_alpha.size() != pixels)
    throw std::invalid_argument("MeanAbsoluteDifference: the photo, the RGB render and the alpha differ in size");
  double sum = 0;
  std::size_t count = 0;
  for (std::size_t i = 0; i < pixels; ++i) {
    if (!(render_alpha[i] >= min_alpha)) continue;
    if (photo.channels == 3) {
      for (int c = 0; c < 3; ++c) sum += std::abs(photo.data[3 * i + c] - render.data[3 * i + c]) / 3.0;
    } else {
      sum += std::abs(photo.data[i] - Grey(render, i));
    }
    ++count;
  }
  return count > 0 ? sum / count : std::numeric_limits<double>::infinity();
}

double CoveredZncc(const Image& photo, const Image& render, const std::vector<float>& render_alpha, double min_alpha) {
  const std::size_t pixels = std::size_t(render.width) * render.height;
  if (photo.width != render.width || photo.height != render.height || render.channels != 3 ||
      (photo.channels != 1 && photo.channels != 3) || render_alpha.size() != pixels)
    throw std::invalid_argument("CoveredZncc: the photo, the RGB render and the alpha differ in size");
  double sp = 0, sr = 0, spp = 0, srr = 0, spr = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < pixels; ++i) {
    if (!(render_alpha[i] >= min_alpha)) continue;
    const double p = Grey(photo, i), r = Grey(render, i);
    sp += p, sr += r, spp += p * p, srr += r * r, spr += p * r;
    ++n;
  }
  if (n < 64) return -2;
  const double var_p = spp / n - (sp / n) * (sp / n), var_r = srr / n - (sr / n) * (sr / n);
  if (!(var_p > 1e-10) || !(var_r > 1e-10)) return -2;
  return std::clamp((spr / n - (sp / n) * (sr / n)) / std::sqrt(var_p * var_r), -1.0, 1.0);
}

Image ApplyAppearance(const AppearanceFit& fit, const Image& render) {
  if (!fit.valid) return render;
  Image out = render;
  for (std::size_t i = 0; i < out.data.size(); ++i) {
    const int c = int(i % 3);
    out.data[i] = float(std::clamp(fit.gain[c] * out.data[i] + fit.offset[c], 0.0, 1.0));
  }
  return out;
}

}  // namespace ugs
