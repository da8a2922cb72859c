// Direct photometric alignment of the map's render to the query photo: the
// localizer's fallback where feature matching finds too little, e.g. a view
// whose every surface the map got roughly right in shape but wrong in fine
// texture (a poorly seen region: its Gaussians sit a few centimetres off,
// which scrambles texture at the scale features see, while the blurred
// layout of the view survives).
//
// Coarse to fine over a few small widths, Gauss-Newton with Levenberg
// damping on the 6-DoF pose: each step renders the map at the current pose,
// fits the query's brightness to the render (gain and offset), and
// linearises the render through its own image gradient and median depth (the
// forward-additive direct method: a small camera motion moves each rendered
// pixel along the projection of its surface point). Huber-weighted residuals
// keep occlusion edges and floaters from pulling. A step is kept only when it
// raises the zero-mean normalised cross-correlation (ZNCC) of the two images.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/splat_model.h"
#include "ugs/formats/image.h"
#include "ugs/formats/pose.h"
#include "ugs/render/rasterizer.h"
#include "ugs/render/view_gaussians.h"

namespace ugs {

struct PhotometricAlignmentOptions {
  // Working widths in pixels, coarse to fine. Small on purpose: the basin of
  // a direct method is a few pixels wide, and a poorly seen surface's
  // displaced Gaussians only average out at coarse scales.
  std::vector<int> widths = {40, 80, 160, 320};
  // Each level is rendered at this many times its width and area-averaged
  // down, so that sub-pixel Gaussians average instead of aliasing.
  int render_supersampling = 2;
  // ... but no wider than this (or the level's own width): at fine levels
  // Gaussians cover pixels, and blending dominates the cost.
  int max_render_width = 320;
  int max_iterations_per_level = 10;
  // Gaussian blur of both images at every level (sigma in level pixels).
  double blur_sigma = 1.0;
  // Huber threshold on the residual after the gain/offset fit (grey in [0, 1]).
  double huber_threshold = 0.05;
  // Pixels are used where the render's alpha is at least this and every
  // supersample has a median depth.
  double min_alpha = 0.9;
  // Fewer usable pixels than this fraction of a level's: the alignment stops.
  double min_valid_fraction = 0.2;
  // A level ends when the accepted step moves the image by less than this
  // (level pixels, at the median depth).
  double step_tolerance_px = 0.02;
  // Multi-start: search_candidates poses drawn uniformly within
  // +-search_translation (metres, per axis, of the camera centre) and
  // +-search_rotation_deg (per axis, about the centre) of the start are
  // scored by their ZNCC at the coarsest width; the refinement then runs from
  // the start and from the best search_starts - 1 of them, and the highest
  // final ZNCC wins. Widens the basin beyond the few pixels of one start.
  // 0 candidates: the start only.
  int search_candidates = 48;
  double search_translation = 0.10;
  double search_rotation_deg = 4.0;
  int search_starts = 3;
  uint64_t seed = 0;
  // The aligned pose is trusted (success) only when its finest-level ZNCC
  // beats the start's by min_zncc_gain and reaches min_final_zncc, and it
  // lies within max_translation (metres) and max_rotation_deg of the start:
  // a local refinement that wanders farther has found some other view that
  // the blurred images happen to resemble (measured: docs/localization.md).
  double min_zncc_gain = 0.01;
  double min_final_zncc = 0.5;
  double max_translation = 0.25;
  double max_rotation_deg = 10.0;
  RenderOptions render;

  // Empty when valid, else a sentence naming the field and value.
  std::string Validate() const;
};

struct PhotometricAlignmentSummary {
  // The aligned pose passed the trust tests of the options (ZNCC gain and
  // level, distance from the start); otherwise cam_from_world is the start.
  bool success = false;
  std::string failure_reason;  // empty on success
  Rigid3d cam_from_world;
  double initial_zncc = 0;  // at the start pose, finest level
  double final_zncc = 0;    // at cam_from_world, finest level
  int num_starts = 0;       // refinements run (multi-start)
  int num_iterations = 0;   // accepted and rejected steps, all levels and starts
  int num_renders = 0;
  // Gaussians the renders used: those near the start's view (a close-up sees
  // a small part of the map; every render projects all it is given).
  std::size_t num_gaussians = 0;
  double time_ms = 0;
};

// camera must be undistorted (query taken through it, already undistorted);
// query is the photo at the camera's size. A Scaffold-GS map is decoded
// once, at the start pose. Throws std::invalid_argument for invalid options
// or a size mismatch; bad poses or empty renders give success = false with a
// reason.
PhotometricAlignmentSummary AlignPhotometric(MapRenderer& renderer, const SplatModel& map, const PinholeCamera& camera,
                                             const Image& query, const Rigid3d& start_cam_from_world,
                                             const PhotometricAlignmentOptions& options);

}  // namespace ugs
