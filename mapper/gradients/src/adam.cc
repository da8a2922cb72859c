#include "ugs/gradients/adam.h"

#include <cmath>
#include <stdexcept>

namespace ugs {

std::string AdamOptions::Validate() const {
  const auto beta_ok = [](double b) { return std::isfinite(b) && b >= 0.0 && b < 1.0; };
  if (!beta_ok(beta1)) return "beta1 must be in [0, 1), got " + std::to_string(beta1);
  if (!beta_ok(beta2)) return "beta2 must be in [0, 1), got " + std::to_string(beta2);
  if (!std::isfinite(eps) || eps < 0.0) return "eps must be finite and >= 0, got " + std::to_string(eps);
  return "";
}

Adam::Adam(std::size_t size, const AdamOptions& options)
    : options_(options), first_moment_(size, 0.0f), second_moment_(size, 0.0f) {
  if (std::string error = options.Validate(); !error.empty()) throw std::invalid_argument("AdamOptions: " + error);
}

void Adam::Step(std::span<float> params, std::span<const float> grads, double lr) {
  const double rates[1] = {lr};
  StepPerColumn(params, grads, rates);
}

void Adam::StepPerColumn(std::span<float> params, std::span<const float> grads, std::span<const double> rates) {
  if (params.size() != size() || grads.size() != size())
    throw std::invalid_argument("Adam::Step: " + std::to_string(params.size()) + " parameters and " +
                                std::to_string(grads.size()) + " gradients for an optimizer of " +
                                std::to_string(size()));
  if (rates.empty() || size() % rates.size() != 0)
    throw std::invalid_argument("Adam::StepPerColumn: " + std::to_string(rates.size()) +
                                " rates do not divide " + std::to_string(size()) + " parameters into rows");
  for (double lr : rates)
    if (!std::isfinite(lr) || lr < 0.0) throw std::invalid_argument("Adam::Step: lr must be finite and >= 0");
  ++step_;
  // The scalars as torch computes them (in double, on the host), then used
  // in float arithmetic as its float kernels do.
  const double t = static_cast<double>(step_);
  const float beta1 = static_cast<float>(options_.beta1), beta2 = static_cast<float>(options_.beta2);
  std::vector<float> step_size(rates.size());
  for (std::size_t c = 0; c < rates.size(); ++c)
    step_size[c] = static_cast<float>(rates[c] / (1.0 - std::pow(options_.beta1, t)));
  const float correction2_sqrt = static_cast<float>(std::sqrt(1.0 - std::pow(options_.beta2, t)));
  const float eps = static_cast<float>(options_.eps);
  float* m = first_moment_.data();
  float* v = second_moment_.data();
  const std::size_t columns = rates.size();
  for (std::size_t row = 0; row < params.size(); row += columns) {
    for (std::size_t c = 0; c < columns; ++c) {
      const std::size_t i = row + c;
      const float g = grads[i];
      m[i] = m[i] + (g - m[i]) * (1.0f - beta1);  // torch's lerp_(g, 1 - beta1)
      v[i] = v[i] * beta2 + g * g * (1.0f - beta2);
      params[i] -= step_size[c] * (m[i] / (std::sqrt(v[i]) / correction2_sqrt + eps));
    }
  }
}

void Adam::Restore(int64_t step, std::vector<float> first_moment, std::vector<float> second_moment) {
  if (step < 0 || first_moment.size() != second_moment.size())
    throw std::invalid_argument("Adam::Restore: step " + std::to_string(step) + ", moments of " +
                                std::to_string(first_moment.size()) + " and " + std::to_string(second_moment.size()));
  step_ = step;
  first_moment_ = std::move(first_moment);
  second_moment_ = std::move(second_moment);
}

void Adam::Resize(std::size_t new_size) {
  first_moment_.resize(new_size, 0.0f);
  second_moment_.resize(new_size, 0.0f);
}

void Adam::KeepRows(const std::vector<uint8_t>& keep, std::size_t row_size) {
  if (keep.size() * row_size != size())
    throw std::invalid_argument("Adam::KeepRows: " + std::to_string(keep.size()) + " rows of " +
                                std::to_string(row_size) + " for an optimizer of " + std::to_string(size()));
  std::size_t out = 0;
  for (std::size_t r = 0; r < keep.size(); ++r) {
    if (!keep[r]) continue;
    for (std::size_t e = 0; e < row_size; ++e, ++out) {
      first_moment_[out] = first_moment_[r * row_size + e];
      second_moment_[out] = second_moment_[r * row_size + e];
    }
  }
  Resize(out);
}

}  // namespace ugs
