// The diagonal Fisher information of rendered views with respect to a
// Scaffold-GS model's parameters the UGS-Loc paper names (Eq. 5): every
// neural Gaussian's offset and every anchor's feature,
//
//   H[theta] = sum over views, pixels p and output channels c of (d out_{p,c} / d theta)^2,
//
// the square taken per pixel over the whole chain (blending, EWA projection,
// the decoded attributes, the MLPs), never a squared partial passed on
// linearly (method-notes section 3, scaffold-gs.md section 6).
// - Offsets, exactly: mean_j = anchor + offset_j * exp(scaling[0:3]), so
//   H_offset[j, c] = exp(scaling[c])^2 * H_mean[j, c].
// - Features, exactly: a feature reaches all k neural Gaussians of its anchor
//   through the MLPs; per pixel the derivative sums over them before it is
//   squared: H_f = sum_p,c (sum_j g_{p,c,j} . d q_j / d f)^2.
// Information, not variance: a poorly constrained parameter has a small H.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/scaffold_gs.h"
#include "ugs/gradients/fisher.h"
#include "ugs/render/rasterizer.h"
#include "ugs/render/scaffold_decoder.h"

namespace ugs {

struct ScaffoldFisherOptions {
  FisherOutput output = FisherOutput::kRgb;
  // The renders differentiated (background must be black, as for explicit
  // maps); num_threads is the accumulation's thread count (0: TBB's default).
  RenderOptions render;
  // How each view is decoded (near_plane should match render.near_plane).
  // decode.num_threads is not read: the decode runs in render.num_threads'
  // arena.
  ScaffoldDecodeOptions decode;
  // An APPROXIMATION of the features' information, for comparison only
  // (scaffold-gs.md section 6): each neural Gaussian's derivative squared on
  // its own, sum_{p,c} sum_j (g_{p,c,j} . d q_j / d f)^2 = sum_j
  // diag(C_j^T M_j C_j), dropping the cross terms between an anchor's
  // Gaussians in a pixel. The offsets are exact either way.
  bool drop_feature_cross_terms = false;

  // Empty when valid; otherwise a sentence naming the field and value.
  std::string Validate() const;
};

struct ScaffoldFisherDiagonal {
  std::size_t num_anchors = 0;
  int n_offsets = 0;
  int feat_dim = 0;
  std::vector<double> offsets;   // num_anchors * n_offsets * 3: element (a * k + j) * 3 + c
  std::vector<double> features;  // num_anchors * feat_dim: a * F + f
  int num_views = 0;
  // Mean over the views of the fraction of the visible anchors' neural
  // Gaussians kept (opacity > 0); a view without visible anchors counts 0.
  double mean_kept_fraction = 0;
};

// Sums the information over the views, one at a time, each in parallel;
// progress(done, total) after each view. Deterministic: identical values for
// any thread count. Throws std::invalid_argument on invalid options, model
// (ScaffoldGsModel::Validate) or cameras (naming the view).
//
// Computed by one per-pixel replay of each view's blending (the forward's
// decisions, mapper/gradients/src/pixel_blend.h): per pixel, every blended
// Gaussian's d out / d q (q its ViewQuantity values) is pushed through
// d q / d offset and d q / d feature of its anchor (scaffold_view_jacobian.h);
// the offsets' derivatives are squared per Gaussian, the features' summed
// over the anchor's Gaussians in the pixel first. The offsets equal
// exp(s)^2 * the explicit Fisher of the decoded cloud's means
// (AccumulateFisher's outer-product path), which the tests check to 1e-5.
ScaffoldFisherDiagonal AccumulateScaffoldFisher(const ScaffoldGsModel& model, const std::vector<PosedImage>& views,
                                                const ScaffoldFisherOptions& options,
                                                const std::function<void(int done, int total)>& progress = {});

// Two CSV files: offsets_path with header `anchor,offset,x,y,z` (one row per
// neural Gaussian), features_path with `anchor,f_0,..,f_{F-1}` (one row per
// anchor); values %.9g. Throws std::runtime_error naming the path if a file
// cannot be written, std::invalid_argument if the arrays do not match the
// counts.
void WriteScaffoldFisherCsv(const std::string& offsets_path, const std::string& features_path,
                            const ScaffoldFisherDiagonal& fisher);

}  // namespace ugs
