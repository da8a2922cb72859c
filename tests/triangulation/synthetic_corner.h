// A small textured scene for the triangulation tests: the corner of a room
// (floor and two walls) with a ball on the floor, made of flat Gaussians
// whose colour is multi-scale value noise, photographed from 12 known poses
// by the project's renderer. The geometry is analytic, so a triangulated
// point's distance to the true surface is exact.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/image.h"
#include "ugs/formats/pose.h"

namespace ugs::test {

struct CornerScene {
  PinholeCamera camera;                 // 320 x 240, no distortion
  std::vector<Rigid3d> cam_from_world;  // 12 views on an arc
  std::vector<Image> photos;            // RGB renders
  double size = 2.0;                    // metres across the floor
};

// Built once per executable.
const CornerScene& GetCornerScene();

// Distance from a point to the nearest surface of the scene.
double DistanceToCornerScene(const Eigen::Vector3d& p);

// The scene's albedo at the surface point nearest to p.
Eigen::Vector3d CornerSceneColour(const Eigen::Vector3d& p);

}  // namespace ugs::test
