// The two halves of the built-in scene, separately: the room's Gaussians and
// the camera trajectories. MakeSynthScene (synth_scene.h) joins them; tests
// and benches may use them alone.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/gaussians.h"
#include "ugs/mapper/synth_scene.h"

namespace ugs {

struct SynthLayout {
  GaussianCloud cloud;
  std::vector<std::uint16_t> surface_of;
  std::vector<std::string> surface_names;
  AxisAlignedBox room;
  SceneRegion poorly_seen;
  SceneRegion poorly_textured;
};

// The room and its objects as discs spaced `spacing` metres apart.
SynthLayout BuildSynthLayout(std::uint64_t seed, double spacing, int sh_degree);

struct SynthTrajectories {
  CameraSet training;
  CameraSet query;
  std::vector<int> peek_training_views;
  std::vector<int> poorly_seen_query_views;
};

// Training loop + 2 peeks, query loop + poorly-seen looks; image names
// images/NNNN.png. Deterministic in options.seed.
SynthTrajectories MakeSynthTrajectories(const SynthSceneOptions& options);

// cam_from_world of a camera at `centre` looking at `target`, with world +z
// as up and `roll` radians about the viewing axis (OpenCV axes: x right,
// y down, z forward).
Rigid3d LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target, double roll = 0.0);

}  // namespace ugs
