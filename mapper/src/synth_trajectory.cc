// Camera trajectories of the built-in scene. The training loop runs around
// the objects in the middle of the room looking across it (so each view takes
// in a far wall or two), with the pan and tilt of a handheld sequence; it
// stays south of the cabinet's back plane (y = 1.5), so that the back face is
// seen only by the two "peek" views appended at the end, which look along it
// at grazing angles.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "ugs/mapper/counter_random.h"
#include "ugs/mapper/synth_parts.h"

namespace ugs {
namespace {

using Eigen::Vector3d;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegree = kPi / 180.0;

// A superellipse |x/a|^p + |y/b|^p = 1 around (centre_x, centre_y): p = 2 is
// an ellipse, larger p pushes the path into the room's corners.
struct Loop {
  double centre_x, centre_y, radius_x, radius_y, exponent;
  Vector3d At(double angle, double z) const {
    const auto shape = [this](double t) { return std::copysign(std::pow(std::abs(t), 2.0 / exponent), t); };
    return {centre_x + radius_x * shape(std::cos(angle)), centre_y + radius_y * shape(std::sin(angle)), z};
  }
};

// Training loop: a rounded square 0.4 m from the east, west and south walls;
// its north side (y = 0.9) passes 0.2 m short of the cabinet's front face.
constexpr Loop kTrainingLoop{0.0, -0.35, 1.6, 1.25, 8.0};
// Query loop: smaller and rounder, so queries sit between training views.
constexpr Loop kQueryLoop{0.05, -0.35, 1.25, 0.95, 2.5};

struct LookAtPose {
  Vector3d centre;
  Vector3d target;
};

// The peeks: on either side of the cabinet, 0.3 m north of its back plane
// and 1.2-1.8 m from the face along it, so their rays meet the face at 9-14
// degrees to its surface; between them they cover all of it.
const LookAtPose kTrainingPeeks[] = {
    {{-1.5, 1.8, 1.0}, {0.0, 1.5, 0.7}},
    {{1.5, 1.78, 0.55}, {0.0, 1.5, 0.7}},
};
// Query views from inside the gap, 0.4-0.5 m from the back face: what the
// training views saw only at grazing angles, seen 38-51 degrees off its
// normal.
const LookAtPose kQueryPeeks[] = {
    {{0.0, 1.95, 1.25}, {0.0, 1.5, 0.7}},
    {{-0.15, 1.95, 0.8}, {0.05, 1.5, 0.45}},
    {{0.2, 1.92, 1.05}, {-0.1, 1.5, 0.9}},
};

std::string ImageName(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "images/%04d.png", index);
  return name;
}

PosedImage MakeView(const PinholeCamera& camera, int index, const Rigid3d& cam_from_world) {
  PosedImage view;
  view.name = ImageName(index);
  view.image_path = view.name;
  view.camera = camera;
  view.cam_from_world = cam_from_world;
  return view;
}

// A handheld-looking view on a loop: height bobbing, pan swinging around
// "across the room" (through look_through: from a corner that is the far
// corner, so one view takes in two walls), tilt nodding between floor and
// ceiling.
struct LoopMotion {
  Loop loop;
  double look_through_x, look_through_y;
  double base_height, height_swing;
  double pan_swing, pan_cycles, pan_phase;
  double tilt_mean, tilt_swing, tilt_cycles, tilt_phase;
};

Rigid3d LoopView(const LoopMotion& motion, double angle, const CounterRandom& random) {
  Vector3d centre = motion.loop.At(angle, motion.base_height + motion.height_swing * std::sin(3 * angle + 0.7));
  for (int c = 0; c < 3; ++c) centre[c] += 0.02 * random.Normal(c);
  const double across = std::atan2(motion.look_through_y - centre.y(), motion.look_through_x - centre.x());
  const double pan = across + motion.pan_swing * std::sin(motion.pan_cycles * angle + motion.pan_phase) +
                     2.0 * kDegree * random.Normal(3);
  const double tilt = motion.tilt_mean + motion.tilt_swing * std::sin(motion.tilt_cycles * angle + motion.tilt_phase) +
                      1.5 * kDegree * random.Normal(4);
  const Vector3d forward(std::cos(tilt) * std::cos(pan), std::cos(tilt) * std::sin(pan), std::sin(tilt));
  return LookAt(centre, centre + forward, 2.0 * kDegree * random.Normal(5));
}

// Tuned on the view counts (docs/synth-scene.md): a 62 x 49 degree view sees
// only ~10-15% of the room's surface, so the pan and the nodding tilt are
// what spreads the views over walls, floor and ceiling.
constexpr LoopMotion kTrainingMotion{kTrainingLoop, 0.0, 0.0, 1.45, 0.15, 30 * kDegree, 7, 1.1,
                                     -5 * kDegree, 25 * kDegree, 13, 0.3};
constexpr LoopMotion kQueryMotion{kQueryLoop, 0.0, 0.0, 1.35, 0.12, 28 * kDegree, 4, 2.0,
                                  -8 * kDegree, 15 * kDegree, 3, 1.0};

}  // namespace

Rigid3d LookAt(const Vector3d& centre, const Vector3d& target, double roll) {
  const Vector3d forward = (target - centre).normalized();
  Vector3d right = forward.cross(Vector3d::UnitZ());
  // Looking straight up or down: any right vector orthogonal to forward.
  if (right.norm() < 1e-9) right = forward.unitOrthogonal();
  right.normalize();
  Vector3d down = forward.cross(right);
  const double c = std::cos(roll), s = std::sin(roll);
  const Vector3d rolled_right = c * right + s * down;
  const Vector3d rolled_down = -s * right + c * down;
  Eigen::Matrix3d world_from_cam;
  world_from_cam << rolled_right, rolled_down, forward;
  const Eigen::Matrix3d cam_from_world = world_from_cam.transpose();
  return Rigid3d(Eigen::Quaterniond(cam_from_world), -(cam_from_world * centre));
}

PinholeCamera SynthCamera(const SynthSceneOptions& options) {
  PinholeCamera camera;
  camera.width = options.width;
  camera.height = options.height;
  camera.fx = camera.fy = options.focal_at_640 * options.width / 640.0;
  // The image centre: pixel centres sit at integers, the image spans
  // [-0.5, W - 0.5].
  camera.cx = 0.5 * (options.width - 1);
  camera.cy = 0.5 * (options.height - 1);
  return camera;
}

SynthTrajectories MakeSynthTrajectories(const SynthSceneOptions& options) {
  const PinholeCamera camera = SynthCamera(options);
  const CounterRandom random = CounterRandom(options.seed).Key({0x7a11});
  SynthTrajectories result;

  const int num_peeks = 2;
  const int num_loop = options.num_training_views - num_peeks;
  for (int k = 0; k < num_loop; ++k) {
    const double angle = 2.0 * kPi * k / num_loop;
    result.training.images.push_back(
        MakeView(camera, k, LoopView(kTrainingMotion, angle, random.Key({0, k}))));
  }
  for (int p = 0; p < num_peeks; ++p) {
    result.peek_training_views.push_back(int(result.training.images.size()));
    result.training.images.push_back(MakeView(camera, int(result.training.images.size()),
                                              LookAt(kTrainingPeeks[p].centre, kTrainingPeeks[p].target)));
  }

  const int num_query_peeks = options.num_query_views >= 2 ? std::max(1, options.num_query_views / 6) : 0;
  const int num_query_loop = options.num_query_views - num_query_peeks;
  for (int k = 0; k < num_query_loop; ++k) {
    const double angle = 2.0 * kPi * (k + 0.37) / num_query_loop + 0.1;
    result.query.images.push_back(MakeView(camera, k, LoopView(kQueryMotion, angle, random.Key({1, k}))));
  }
  constexpr int kNumPresetPeeks = sizeof(kQueryPeeks) / sizeof(kQueryPeeks[0]);
  for (int p = 0; p < num_query_peeks; ++p) {
    // Beyond the presets, repeat them a few centimetres lower each round.
    const LookAtPose& preset = kQueryPeeks[p % kNumPresetPeeks];
    const Vector3d drop(0, 0, -0.08 * (p / kNumPresetPeeks));
    result.poorly_seen_query_views.push_back(int(result.query.images.size()));
    result.query.images.push_back(
        MakeView(camera, int(result.query.images.size()), LookAt(preset.centre + drop, preset.target)));
  }
  return result;
}

}  // namespace ugs
