// Backward pass of the Scaffold-GS decoder (ugs/render/scaffold_decoder.h,
// scaffold-gs.md section 3): from dL / d the decoded cloud's raw parameters
// (GaussianGradients, e.g. from the rasterizer's backward pass, or from a
// loss on the decoded attributes) to dL / d every trainable Scaffold-GS
// parameter: offsets, features, both halves of the scalings, the three MLPs
// (weights and biases), the feature bank and the appearance embedding.
//
// The chain, per kept neural Gaussian j of visible anchor a (the decoder's
// raw parametrisation):
//   means          = anchor + offset_j * exp(s[0:3])   -> offset_j, s[0:3]
//   log_scales     = s[3:6] + log(sigmoid(cov[0:3]))   -> s[3:6], cov_mlp
//   rotations      = cov[3:7]                          -> cov_mlp
//   opacity_logits = logit(tanh(opacity_pre))          -> opacity_mlp
//   f_dc           = (sigmoid(color_pre) - 0.5) / C0   -> color_mlp
// then through the second layers, the ReLU and the fused first layer (one
// GEMM over the visible anchors, as the forward) to the MLP input f', and
// through the feature bank's mixing (when the model has one) to the
// features and the bank MLP. Masked-out slots (tanh <= 0) are not rendered
// and get no gradient, except what the caller passes directly on the opacity
// pre-activations of every slot (e.g. a loss that keeps unused slots masked).
//
// The anchor positions and the view (direction, distance) are constants: the
// anchors are not trained (lr 0 in Scaffold-GS) and get no gradient; the
// stored anchor rotations and opacities are never used in decoding.
//
// Deterministic: identical bytes for any thread count (the decoder's fixed
// chunks; per-chunk partial sums of the shared weights reduced in chunk
// order).
#pragma once

#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "ugs/formats/scaffold_gs.h"
#include "ugs/gradients/rasterizer_backward.h"
#include "ugs/render/internal/scaffold_decode.h"

namespace ugs {

// dL / d the model's trainable arrays, each laid out as the model's own.
struct ScaffoldGradients {
  std::vector<float> offsets;   // 3Nk, as ScaffoldGsModel::offsets
  std::vector<float> features;  // NF
  std::vector<float> scalings;  // 6N: [0:3] through the means, [3:6] through the log-scales
  // Weights and biases in the model's layouts (in/out as the model's).
  TwoLayerMlp opacity_mlp, cov_mlp, color_mlp;
  TwoLayerMlp feature_bank_mlp;             // empty without the feature bank
  std::vector<float> appearance_embedding;  // num_appearance_embeddings * A (empty when A = 0)

  // Every array sized as the model implies and zeroed.
  void Reset(const ScaffoldGsModel& model);
  // Every array zeroed, sizes kept.
  void SetZero();
  // Empty when every array has model's shape; else a sentence naming the first that does not.
  std::string CheckShape(const ScaffoldGsModel& model) const;
};

struct ScaffoldBackwardOptions {
  // The appearance row the decode read (ScaffoldDecodeOptions::
  // appearance_index): its row gets the gradient; -1 (the mean of all rows)
  // spreads it evenly over every row.
  int appearance_index = -1;
  // 0: TBB's default (or the caller's arena); otherwise the number of threads.
  int num_threads = 0;
};

// Backward passes with reusable working memory (per-chunk partial sums and
// thread-local scratch). Not thread-safe; distinct instances are independent.
class ScaffoldBackward {
 public:
  ScaffoldBackward();
  ~ScaffoldBackward();
  ScaffoldBackward(ScaffoldBackward&&) noexcept;
  ScaffoldBackward& operator=(ScaffoldBackward&&) noexcept;

  // Adds dL / d the model's parameters to *grads (so views sum), given the
  // view's decode intermediates `act` (DecodeScaffoldView with activations,
  // same model) and:
  // - cloud_gradients: dL / d the decoded cloud's raw parameters, Gaussian i
  //   being slot act.kept_slots[i]. Each array is empty (zero) or sized for
  //   M = act.kept_slots.size() Gaussians; sh holds M * K * 3 values for any
  //   K >= 1 (only the DC term reaches the decoder: the decoded cloud has SH
  //   degree 0).
  // - opacity_pre_gradients: empty, or Nv * k values added to dL / d the
  //   opacity MLP's outputs before the tanh, slot v * k + j, kept or not.
  // Throws std::invalid_argument when a size does not match, when grads is
  // not shaped as the model (ScaffoldGradients::Reset), or on a bad option.
  void Accumulate(const ScaffoldGsModel& model, const render_internal::ScaffoldViewActivations& act,
                  const GaussianGradients& cloud_gradients, std::span<const float> opacity_pre_gradients,
                  const ScaffoldBackwardOptions& options, ScaffoldGradients* grads);

 private:
  struct Workspace;
  std::unique_ptr<Workspace> workspace_;
};

// A one-off pass with a temporary ScaffoldBackward.
void AccumulateScaffoldBackward(const ScaffoldGsModel& model, const render_internal::ScaffoldViewActivations& act,
                                const GaussianGradients& cloud_gradients,
                                std::span<const float> opacity_pre_gradients, const ScaffoldBackwardOptions& options,
                                ScaffoldGradients* grads);

}  // namespace ugs
