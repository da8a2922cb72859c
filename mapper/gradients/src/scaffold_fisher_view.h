// Internal to ugs_gradients: one decoded Scaffold-GS view's Fisher
// information over the offsets and the anchor features (scaffold_fisher.h),
// by a per-pixel pass (pixel_blend.h):
//
//   offset o_j:  sum_{p,c} (g_{p,c,j}^T O_j)^2              O_j = d q_j / d o_j (10 x 3)
//   feature f_a: sum_{p,c} (sum_{j of a, in p} g_{p,c,j}^T C_j)^2,   C_j = d q_j / d f_a (7 x F)
//
// g_{p,c,j} = d out_{p,c} / d q_j. The feature's sum over the anchor's
// Gaussians is taken inside each pixel, before squaring.
#pragma once

#include <memory>
#include <vector>

#include "pixel_blend.h"
#include "scaffold_view_jacobian.h"
#include "ugs/formats/camera.h"
#include "ugs/formats/gaussians.h"
#include "ugs/formats/pose.h"
#include "ugs/render/rasterizer.h"

namespace ugs::gradients_internal {

// One view, decoded: the decoder's activations, the cloud of its kept
// Gaussians and their elements (a * k + j).
struct DecodedScaffoldView {
  const ScaffoldGsModel* model;
  const render_internal::ScaffoldViewActivations* activations;
  const GaussianCloud* cloud;
  const std::vector<uint32_t>* elements;
  const PinholeCamera* camera;
  const Rigid3d* cam_from_world;
};

struct ScaffoldInformationOptions {
  OutputChannels channels;
  RenderOptions render;  // num_threads is not read: the caller's arena runs the view
  // Square each Gaussian's feature derivative on its own (the per-Gaussian
  // approximation diag(C^T M C) summed over the anchor's Gaussians) instead
  // of their per-pixel sum.
  bool drop_feature_cross_terms = false;
};

// Reusable working memory across views (fresh buffers page-fault anew for
// every view). Not thread-safe.
class ScaffoldViewInformation {
 public:
  ScaffoldViewInformation();
  ~ScaffoldViewInformation();

  // Adds the view's information to offsets (num_neural_gaussians * 3) and
  // features (num_anchors * F). Identical results for any thread count.
  void Add(const DecodedScaffoldView& view, const ScaffoldJacobianWeights& weights,
           const ScaffoldInformationOptions& options, double* offsets, double* features);

 private:
  struct Workspace;
  std::unique_ptr<Workspace> workspace_;
};

}  // namespace ugs::gradients_internal
