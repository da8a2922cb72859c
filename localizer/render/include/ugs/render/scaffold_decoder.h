// Per-view decoding of a Scaffold-GS model into neural Gaussians, exactly as
// the reference's prefilter_voxel + generate_neural_gaussians
// (../shared/docs/scaffold-gs.md section 3): the visibility prefilter over
// the anchors, the optional feature bank, the three MLPs with their output
// activations, the tanh > 0 mask, and scale, rotation, colour and mean of
// every kept neural Gaussian. Forward only: the runtime decodes every render
// with it; derivatives live in the gradient library (mapper/gradients).
//
// The neural Gaussians come out as a GaussianCloud of raw parameters (SH
// degree 0), so that every renderer, backward pass and writer takes them as
// it takes any cloud:
//   means          = anchor + offset * exp(scaling[0:3])
//   log_scales     = scaling[3:6] + log(sigmoid(cov[0:3]))
//   rotations      = cov[3:7] (not normalised: the renderer normalises)
//   opacity_logits = logit(tanh(opacity_mlp))
//   sh (DC)        = (sigmoid(color_mlp) - 0.5) / kShC0
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/gaussians.h"
#include "ugs/formats/pose.h"
#include "ugs/formats/scaffold_gs.h"

namespace ugs {

struct ScaffoldDecodeOptions {
  // Anchors at view depth z <= near_plane are not decoded. Scaffold-GS's
  // prefilter uses 0.2, the near plane of its rasterizer; a renderer with
  // another near plane should pass its own.
  double near_plane = 0.2;
  // Row of the appearance embedding the colour MLP reads, for models with
  // appearance_dim > 0: a training camera's index, or -1 for the mean of all
  // rows (a view that is not a training view has no row of its own).
  int appearance_index = -1;
  // 0: TBB's default; otherwise the number of threads used.
  int num_threads = 0;

  // Empty when valid; otherwise a sentence naming the field and value.
  std::string Validate() const;
};

struct ScaffoldDecodeSummary {
  std::size_t num_anchors = 0;
  std::size_t num_visible_anchors = 0;  // passed the prefilter
  std::size_t num_kept = 0;             // neural Gaussians with opacity > 0
  // mlp_ms: the MLP inputs, the MLPs and the kept Gaussians' parameters;
  // total_ms adds the prefilter and the copy into the cloud.
  double prefilter_ms = 0, mlp_ms = 0, total_ms = 0;
};

// The prefilter alone: indices of the anchors Scaffold-GS decodes for this
// view, ascending. An anchor is visible when its view depth exceeds
// near_plane, and the screen rectangle of its 3-sigma footprint (its scale
// exp(scaling[0:3]), its normalised rotation, the EWA projection with the
// 0.3 dilation) covers at least one 16x16 tile (the CUDA getRect test).
std::vector<uint32_t> PrefilterAnchors(const ScaffoldGsModel& model, const PinholeCamera& camera,
                                       const Rigid3d& cam_from_world, double near_plane);

// Decodes with reusable working memory (a caller that decodes many views
// keeps one per thread). Not thread-safe; distinct decoders are independent.
class ScaffoldDecoder {
 public:
  ScaffoldDecoder();
  ~ScaffoldDecoder();
  ScaffoldDecoder(ScaffoldDecoder&&) noexcept;
  ScaffoldDecoder& operator=(ScaffoldDecoder&&) noexcept;

  // The kept neural Gaussians of the view into *cloud (its buffers reused),
  // ordered by anchor then offset; element_index[i] = a * k + j names
  // Gaussian i's element (ScaffoldGsModel::num_neural_gaussians). The
  // camera's distortion is ignored (decode for the undistorted camera).
  // Throws std::invalid_argument on invalid options, model or camera. The
  // model's shapes (config, array sizes, MLP shapes) are checked on every
  // call; its values are not (an O(N) scan per view): ScaffoldGsModel::
  // Validate them once, when the model is loaded.
  void Decode(const ScaffoldGsModel& model, const PinholeCamera& camera, const Rigid3d& cam_from_world,
              const ScaffoldDecodeOptions& options, GaussianCloud* cloud, std::vector<uint32_t>* element_index,
              ScaffoldDecodeSummary* summary = nullptr);

 private:
  struct Workspace;
  std::unique_ptr<Workspace> workspace_;
};

}  // namespace ugs
