// The built-in scene: a deterministic procedural room (about 4 x 4 x 3 m,
// metres, z up, floor at z = 0) made of flat Gaussians with well and poorly
// textured surfaces and a few objects, seen by a handheld-like training
// trajectory and a nearby query trajectory (640 x 480, f = 525, like
// 7-Scenes). One region, the cabinet's back face, is seen by only the two
// grazing "peek" training views; the rest of the room by many. The imperfect
// map perturbs geometry where few training views constrain it and adds
// floaters. docs/synth-scene.md gives the layout and the numbers.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/gaussians.h"
#include "ugs/mapper/imperfect_map.h"
#include "ugs/render/rasterizer.h"

namespace ugs {

struct AxisAlignedBox {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
  bool Contains(const Eigen::Vector3d& p) const {
    return (p.array() >= min.array()).all() && (p.array() <= max.array()).all();
  }
};

struct SceneRegion {
  std::string name;
  std::string description;
  AxisAlignedBox box;
};

struct SynthSceneOptions {
  std::uint64_t seed = 1;
  int width = 640;
  int height = 480;
  // Focal length in pixels of a 640-pixel-wide image (7-Scenes' Kinect:
  // ~525). It scales with width so that the field of view, and with it the
  // view coverage, does not depend on the resolution.
  double focal_at_640 = 525.0;
  // Training views: num_training_views - 2 on the loop, then 2 grazing peeks
  // behind the cabinet. Query views: a nearby loop, the last ~1/6 looking into
  // the poorly seen region. 100 training views, not 60: one view of this
  // field of view sees only ~10-15% of the room, and 60 views leave half of
  // it below 10 views (docs/synth-scene.md).
  int num_training_views = 100;
  int num_query_views = 20;
  // Distance between neighbouring surface Gaussians in metres: the size knob.
  // 0.02 gives ~210k Gaussians, 0.06 ~24k.
  double gaussian_spacing = 0.02;
  int sh_degree = 1;  // 0 or 1
  // The room's discs have their normals pointing into free space.
  VisibilityTest visibility = OrientedDiscVisibility();
  ImperfectMapOptions imperfect;
  int num_threads = 0;  // renderer threads; 0: TBB's default

  // Empty when valid; otherwise a sentence naming the field and value.
  std::string Validate() const;

  // The --small scene: 6 cm spacing (~24k Gaussians) at 320 x 240.
  static SynthSceneOptions Small();
};

struct SynthScene {
  GaussianCloud clean;
  // clean's Gaussians perturbed (same order, indices match clean), then
  // num_floaters floaters.
  GaussianCloud imperfect;
  std::size_t num_floaters = 0;

  // Per clean Gaussian.
  std::vector<int> view_counts;     // training views that see it
  std::vector<int> primary_view;    // closest seeing training view, -1: none
  std::vector<float> displacement;  // signed metres along its primary ray
  std::vector<std::uint16_t> surface_of;  // index into surface_names
  std::vector<std::string> surface_names;

  CameraSet training_views;
  CameraSet query_views;
  AxisAlignedBox room;
  SceneRegion poorly_seen;       // seen by only the peek training views
  SceneRegion poorly_textured;   // the plain wall part
  std::vector<int> peek_training_views;    // indices into training_views
  std::vector<int> poorly_seen_query_views;  // indices into query_views
};

// Called once per training view with the view, the clean map's render (the
// scene's photo for that view) and its timing, in view order, before the
// next view is rendered.
using TrainingRenderCallback = std::function<void(int view_index, const PosedImage& view,
                                                  const RenderResult& render, const RenderSummary& summary)>;

// Throws std::invalid_argument if options are invalid.
SynthScene MakeSynthScene(const SynthSceneOptions& options, const TrainingRenderCallback& on_training_render = {});

// The camera every view of the scene uses.
PinholeCamera SynthCamera(const SynthSceneOptions& options);
// The render options for the scene's photos and view counts.
RenderOptions SynthRenderOptions(const SynthSceneOptions& options);

// How the view counts split between the poorly seen region and the rest.
// The rest's statistics (seen_by_10_or_more, median, displacement) are over
// its Gaussians that some training view sees: the unseen ones (rest_unseen)
// are unobservable, not poorly observed.
struct CoverageSummary {
  std::size_t region_gaussians = 0;
  std::size_t region_seen_by_1_or_2 = 0;
  std::size_t region_seen_by_more = 0;  // > 2
  std::size_t region_unseen = 0;
  std::size_t rest_gaussians = 0;  // all outside the region
  std::size_t rest_seen_by_10_or_more = 0;
  std::size_t rest_unseen = 0;
  double rest_median_views = 0;
  double region_mean_abs_displacement = 0;  // metres, all in the region
  double rest_mean_abs_displacement = 0;    // metres, seen ones
};
CoverageSummary SummarizeCoverage(const SynthScene& scene);

struct SynthSceneReport {
  std::string directory;
  std::size_t num_gaussians = 0;
  std::size_t num_imperfect_gaussians = 0;
  std::size_t num_floaters = 0;
  int num_training_views = 0;
  int num_query_views = 0;
  int width = 0, height = 0;
  AxisAlignedBox room;
  CoverageSummary coverage;
  double build_seconds = 0;         // geometry, training renders, coverage, imperfect map
  double query_render_seconds = 0;  // query photos
  double total_seconds = 0;
  double mean_render_ms = 0;        // per photo, renderer's total
};

// Writes the scene into directory (created if needed):
//   map.ply, map_imperfect.ply             (INRIA PLY)
//   train/transforms.json, train/images/NNNN.png
//   query/transforms.json, query/images/NNNN.png, query/cameras/NNNN.json
//   scene.json                              (seed, counts, regions, files)
// Photos are renders of the clean map. Throws std::invalid_argument on
// invalid options and std::runtime_error / FormatError on I/O failures.
SynthSceneReport WriteSynthScene(const std::string& directory, const SynthSceneOptions& options);

// A few lines for people: what was written, how big, how long.
std::string DescribeSynthSceneReport(const SynthSceneReport& report);

}  // namespace ugs
