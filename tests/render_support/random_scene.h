// Random Gaussian clouds for renderer tests: sizes from sub-pixel to larger
// than a tile, anisotropic, nearly transparent to opaque, some straddling the
// near plane and the image border.
#pragma once

#include <cstdint>

#include "ugs/formats/camera.h"
#include "ugs/formats/gaussians.h"
#include "ugs/formats/pose.h"

namespace ugs::testing {

struct RandomSceneOptions {
  std::size_t num_gaussians = 400;
  int sh_degree = 0;
  uint64_t seed = 1;
  double near_plane = 0.01;  // depths are drawn to straddle it
};

// A cloud in front of the camera returned by TestCamera()/TestPose().
GaussianCloud RandomScene(const RandomSceneOptions& options);

PinholeCamera TestCamera(int width = 83, int height = 61);  // deliberately not tile multiples
Rigid3d TestPose();  // a rotated, translated cam_from_world

}  // namespace ugs::testing
