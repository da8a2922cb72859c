// Dense Adam over a flat float parameter vector, as torch.optim.Adam
// (amsgrad off, no weight decay) computes it:
//   t += 1
//   m = beta1 m + (1 - beta1) g
//   v = beta2 v + (1 - beta2) g^2
//   p -= (lr / (1 - beta1^t)) * m / (sqrt(v) / sqrt(1 - beta2^t) + eps)
// Dense: every entry moves every step, including those whose gradient is 0
// this step (their moments decay and the momentum still moves them), which
// is what Scaffold-GS gets from indexing full parameter tensors
// (scaffold-gs.md section 4). One Adam per PyTorch parameter group keeps its
// own step count t: a group that skips a step (Scaffold-GS's per-anchor
// groups on adjust iterations) simply does not call Step. Growing and
// pruning rows keeps t and zero-extends or slices the moments, as
// Scaffold-GS's optimizer surgery does.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace ugs {

struct AdamOptions {
  double beta1 = 0.9;
  double beta2 = 0.999;
  // PyTorch's default. Scaffold-GS's training uses kScaffoldAdamEps.
  double eps = 1e-8;

  // Empty when valid (betas in [0, 1), eps >= 0, all finite); else a sentence naming the field.
  std::string Validate() const;
};

// The eps Scaffold-GS passes to torch.optim.Adam.
inline constexpr double kScaffoldAdamEps = 1e-15;

class Adam {
 public:
  // Throws std::invalid_argument on invalid options.
  explicit Adam(std::size_t size = 0, const AdamOptions& options = {});

  // One step of params by grads (both size() long) at learning rate lr
  // (>= 0, finite). Throws std::invalid_argument on a size mismatch or bad lr.
  void Step(std::span<float> params, std::span<const float> grads, double lr);
  // One step with a rate per column of rows of rates.size() values (entry i
  // at rates[i % rates.size()]): one Adam for parameter groups that share a
  // row, such as 3DGS's SH DC and rest coefficients. Throws as Step, and when
  // rates.size() does not divide size().
  void StepPerColumn(std::span<float> params, std::span<const float> grads, std::span<const double> rates);

  // Zero-extends the moments to new_size (or drops the tail), keeping t.
  void Resize(std::size_t new_size);
  // Keeps the rows (row_size floats each) whose keep flag is set, in order,
  // keeping t. keep.size() * row_size must equal size().
  void KeepRows(const std::vector<uint8_t>& keep, std::size_t row_size);

  // Sets the step count and moments (a resumed run); throws
  // std::invalid_argument when the moments' sizes differ or step < 0.
  void Restore(int64_t step, std::vector<float> first_moment, std::vector<float> second_moment);

  std::size_t size() const { return first_moment_.size(); }
  int64_t step_count() const { return step_; }
  const AdamOptions& options() const { return options_; }
  const std::vector<float>& first_moment() const { return first_moment_; }   // m
  const std::vector<float>& second_moment() const { return second_moment_; }  // v

 private:
  AdamOptions options_;
  int64_t step_ = 0;
  std::vector<float> first_moment_, second_moment_;
};

}  // namespace ugs
