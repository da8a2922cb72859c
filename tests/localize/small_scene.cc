#include "small_scene.h"

#include <cmath>

namespace ugs::test {

const SmallScene& GetSmallScene() {
  static const SmallScene* scene = [] {
    auto* s = new SmallScene;
    SynthSceneOptions options = SynthSceneOptions::Small();
    options.num_training_views = 12;
    options.num_query_views = 6;
    s->scene = MakeSynthScene(options);
    s->camera = SynthCamera(options);
    UncertaintyMap map;
    map.model = s->scene.clean;
    s->localizer = std::make_shared<Localizer>(std::move(map));
    return s;
  }();
  return *scene;
}

Image Photo(const SmallScene& s, const Rigid3d& cam_from_world) {
  const RenderResult r = Render(s.scene.clean, s.camera, cam_from_world);
  Image image(r.width, r.height, 3);
  image.data = r.rgb;
  return image;
}

double CentreError(const Rigid3d& a, const Rigid3d& b) {
  return (CameraCentreInWorld(a) - CameraCentreInWorld(b)).norm();
}

double AngleDeg(const Rigid3d& a, const Rigid3d& b) { return a.rotation.angularDistance(b.rotation) * 180.0 / M_PI; }

}  // namespace ugs::test
