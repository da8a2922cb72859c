// The small built-in scene the localize tests share (built once per test
// executable): its clean map, a Localizer over it with a flat uncertainty,
// and photos rendered from the clean map, so the ground truth is exact.
#pragma once

#include <memory>

#include "ugs/formats/camera.h"
#include "ugs/formats/image.h"
#include "ugs/formats/pose.h"
#include "ugs/localizer.h"
#include "ugs/mapper/synth_scene.h"

namespace ugs::test {

struct SmallScene {
  SynthScene scene;
  PinholeCamera camera;
  std::shared_ptr<const Localizer> localizer;
};

// 12 training and 6 query views of SynthSceneOptions::Small().
const SmallScene& GetSmallScene();

// The clean map rendered at cam_from_world.
Image Photo(const SmallScene& s, const Rigid3d& cam_from_world);

double CentreError(const Rigid3d& a, const Rigid3d& b);  // metres
double AngleDeg(const Rigid3d& a, const Rigid3d& b);

}  // namespace ugs::test
