// Internal to ugs_gradients: per kept neural Gaussian of a decoded
// Scaffold-GS view, the derivatives of its per-view quantities (ViewQuantity)
// with respect to its anchor's feature and to its own offset, through the
// decoder (scaffold-gs.md section 3, scaffold_decoder.h's raw
// parametrisation) and the Gaussian's ViewJacobian:
//
//   d q / d f = d q / d raw  *  d raw / d mlp outputs  *  W1_j diag(relu'(hidden_pre)) W0_f  *  B
//
// (B: the feature bank's mixing, identity without the bank; its weights do
// not depend on f). Only the conic, the opacity and the colour depend on
// f; only the mean (hence every quantity but the opacity) on the offset.
#pragma once

#include <cstddef>
#include <vector>

#include "ugs/formats/scaffold_gs.h"
#include "ugs/gradients/projection_jacobian.h"
#include "ugs/render/internal/scaffold_decode.h"

namespace ugs::gradients_internal {

// The rows of a feature Jacobian: the quantities f reaches.
enum FeatureQuantity : int {
  kFeatureConicA,  // = ViewQuantity kViewConicA - kViewConicA
  kFeatureConicB,
  kFeatureConicC,
  kFeatureOpacity,
  kFeatureRed,
  kFeatureGreen,
  kFeatureBlue,
  kNumFeatureQuantities,
};
inline constexpr int kNumOffsetRows = kNumViewQuantities * 3;

// The MLP weights the Jacobians read, built once per model: the second
// layers (outputs x hidden) and the first layers' feature columns
// (hidden x F), row-major, as stored (float: the products run in float,
// the Jacobians' precision is the renderer's).
struct ScaffoldJacobianWeights {
  int feat_dim = 0, n_offsets = 0;
  bool feature_bank = false;
  std::vector<float> opacity_out, cov_out, color_out;  // k x F, 7k x F, 3k x F
  std::vector<float> opacity_in, cov_in, color_in;     // F x F each
};
ScaffoldJacobianWeights MakeScaffoldJacobianWeights(const ScaffoldGsModel& model);

// Working memory of FeatureJacobian (one per thread).
struct FeatureJacobianScratch {
  std::vector<float> hidden;  // kNumFeatureQuantities x F: rows in the hidden units
  std::vector<float> input;   // kNumFeatureQuantities x F: rows in f' (with the bank)
  std::vector<int> units;     // F: the hidden units a ReLU passed
};

// Decoded Gaussian i's d (conic a, b, c, opacity, r, g, b) / d f of its
// anchor into out (kNumFeatureQuantities x F, row-major, FeatureQuantity
// rows); jac is its ViewJacobian in the view, act the view's activations.
void FeatureJacobian(const ScaffoldJacobianWeights& weights, const render_internal::ScaffoldViewActivations& act,
                     std::size_t i, const ViewJacobian& jac, FeatureJacobianScratch* scratch, float* out);

// d q / d offset (kNumViewQuantities x 3, row-major): the mean columns of
// jac times exp(scaling[0:3]) of anchor a (mean = anchor + offset * exp(s)).
void OffsetJacobian(const ScaffoldGsModel& model, std::size_t anchor, const ViewJacobian& jac, double* out);

}  // namespace ugs::gradients_internal
