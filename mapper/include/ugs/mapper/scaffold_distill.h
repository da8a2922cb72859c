// A Scaffold-GS model fitted to an explicit Gaussian map ("distilled"), so
// that the project has honest Scaffold-GS maps of scenes it only has as
// explicit clouds (the built-in scene) until a trainer exists:
//
// - Anchors: the target's means voxelised (a voxel holding members_per_voxel
//   Gaussians on average, or a given size), voxels with more than k members
//   split in halves along their longest extent until none has; the anchor
//   sits at its members' centroid. Every member gets one offset slot, offset
//   = (mean - anchor) / exp(s[0:3]), with s[0:3] from the members' spread,
//   so that the decoded means are the target's: bit for bit where floats
//   allow (offset and anchor nudged by ulps until the decoder's float
//   arithmetic lands on the mean), else within an ulp or two. Spare slots
//   are trained to stay masked (opacity <= 0).
// - Features, scalings[3:6] and the three MLPs (PyTorch-default init,
//   seeded) are fitted with Adam (ugs/gradients/adam.h) through the decoder's
//   backward pass (ugs/gradients/scaffold_backward.h) to an attribute-level
//   loss at the given views: per visible member, its opacity, log-scales,
//   rotation (up to the ellipsoid's symmetries and the quaternion's sign)
//   and colour as the target renders it from the view (its SH at the
//   direction from the camera centre), the decoder's inputs (view direction,
//   distance) being those of the view.
//
// Seeded and deterministic: the same bytes for any thread count.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/gaussians.h"
#include "ugs/formats/scaffold_gs.h"
#include "ugs/render/rasterizer.h"

namespace ugs {

struct ScaffoldDistillOptions {
  // The model's shape and switches; n_offsets (k) bounds the members per
  // anchor. Its voxel_size is ignored: the model's records the size used.
  ScaffoldGsConfig config;
  // Edge of the anchor voxels in world units; 0: chosen so that an occupied
  // voxel holds members_per_voxel target Gaussians on average.
  double voxel_size = 0;
  // 0: 0.4 k. A model's capacity per anchor is its F features (and three
  // base scales) for the opacity, scale, rotation and colour of all its
  // members: 4 members (12 colours) fit far better than 10 (30), and 40% of
  // the slots in use is about what trained Scaffold-GS maps keep (30-50%,
  // scaffold-gs.md section 7). On the --small built-in scene (100 training
  // views, 3000 iterations): k per voxel (8.2 per anchor after the splits)
  // renders at 29.6 dB against the target, 0.4 k (4.1 per anchor) at 35.8 dB.
  double members_per_voxel = 0;

  int iterations = 3000;         // Adam steps, one view each
  std::uint64_t seed = 1;        // initialisation and the order of the views
  int num_threads = 0;           // 0: TBB's default
  // Learning rates, each decaying exponentially from the first to the
  // second value over the iterations (Scaffold-GS's schedule shape).
  double feature_lr = 0.05, feature_lr_final = 0.005;
  double scaling_lr = 0.01, scaling_lr_final = 0.001;
  double mlp_lr = 0.005, mlp_lr_final = 0.0005;
  double appearance_lr = 0.05, appearance_lr_final = 0.0005;

  // Attribute loss weights (per visible member, averaged over them).
  double colour_weight = 1.0;     // squared RGB error
  double opacity_weight = 1.0;    // squared error of tanh(opacity_pre)
  double log_scale_weight = 0.1;  // squared log-scale error per axis
  double rotation_weight = 0.5;   // 1 - max over the symmetric targets of (q_hat . q*)^2
  double mask_weight = 1.0;       // spare slots: (opacity_pre + mask_margin)^2 while > -mask_margin
  double mask_margin = 0.5;       // also: members are pushed to opacity_pre >= mask_margin

  // Renders (and colour targets: SH degree, near plane; the decoder takes
  // the same near plane) of the PSNR at the views; background must be black
  // as the decoded maps render it.
  RenderOptions render;
  // Views the final errors and PSNR are measured at: every
  // evaluation_stride-th of the given views; 0: none (no renders).
  int evaluation_stride = 1;

  // Empty when valid; otherwise a sentence naming the option and value.
  std::string Validate() const;
};

// Errors of a model against its target at views (EvaluateScaffoldRenders).
struct ScaffoldRenderComparison {
  int num_views = 0;
  double psnr_mean = 0, psnr_min = 0, psnr_max = 0;  // dB, of rgb against the target's render
  std::vector<double> psnr;                          // per view
  double seconds = 0;
};

struct ScaffoldDistillReport {
  std::size_t num_target_gaussians = 0;
  std::size_t num_anchors = 0;
  double voxel_size = 0;             // used
  double mean_members = 0;           // target Gaussians per anchor
  std::size_t num_split_voxels = 0;  // voxels that held more than k
  std::size_t means_not_exact = 0;   // members whose decoded mean is not bit-exact
  double max_mean_error = 0;         // the largest |decoded - target| coordinate, world units
  int iterations = 0;
  double final_loss = 0;  // mean attribute loss over the last 10% of the iterations

  // At the evaluation views, over the members their prefilter passes:
  std::size_t evaluated_members = 0;  // (view, member) pairs
  double opacity_mae = 0;             // |rendered opacity - target|, masked members counting as 0
  double log_scale_rmse = 0;          // kept members, per axis
  double rotation_median_deg = 0, rotation_p90_deg = 0;  // kept members, up to symmetry
  double colour_rmse = 0;             // kept members, per channel, against the target's SH at the view
  std::size_t members_masked = 0;     // (view, member) pairs decoded with opacity <= 0
  std::size_t spare_slots_kept = 0;   // (view, spare slot) pairs decoded with opacity > 0
  ScaffoldRenderComparison renders;   // PSNR against the target's renders

  double build_seconds = 0, fit_seconds = 0, evaluate_seconds = 0, total_seconds = 0;
};

// Throws std::invalid_argument on invalid options, an empty or invalid
// target or no views (naming which).
ScaffoldGsModel DistillScaffold(const GaussianCloud& target, const std::vector<PosedImage>& views,
                                const ScaffoldDistillOptions& options, ScaffoldDistillReport* report = nullptr);

// The PSNR of the model's renders (decoded as the runtime decodes:
// DecodeOptionsFor(render), the mean appearance embedding) against the
// target's at the views, e.g. query views the model was not fitted to.
ScaffoldRenderComparison EvaluateScaffoldRenders(const ScaffoldGsModel& model, const GaussianCloud& target,
                                                 const std::vector<PosedImage>& views, const RenderOptions& render);

// `ugs-map distill`: reads an explicit map (any map source holding
// Gaussians), distills it at the cameras' views and writes the map file.
struct DistillCommandOptions {
  std::string map_path;      // ugs/formats/map_source.h; must hold explicit Gaussians
  std::string cameras_path;  // transforms.json or COLMAP model
  std::string output_path;   // the map file (.vdb)
  ScaffoldDistillOptions distill;

  std::string Validate() const;
};

struct DistillCommandReport {
  std::string source_format;
  ScaffoldDistillReport distill;
  double read_seconds = 0, write_seconds = 0;
  std::size_t file_bytes = 0;
};

// Throws std::invalid_argument (options, a map without explicit Gaussians)
// or FormatError (input, output).
DistillCommandReport RunDistillCommand(const DistillCommandOptions& options);

// One line for people: the anchors, the fit, the errors, the PSNR, the time.
std::string DescribeScaffoldDistillReport(const ScaffoldDistillReport& report);
// The same, prefixed by what was read and written.
std::string DescribeDistillCommandReport(const DistillCommandOptions& options, const DistillCommandReport& report);

}  // namespace ugs
