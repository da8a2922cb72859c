#include "ugs/mapper/retrieval_bake.h"

#include <filesystem>
#include <stdexcept>

#include "ugs/formats/image.h"
#include "ugs/render/render_output.h"
#include "ugs/render/view_gaussians.h"
#include "ugs/retrieval/retrieval.h"

namespace ugs {

std::string RetrievalBakeOptions::Validate() const {
  if (source != "auto" && source != "photos" && source != "renders" && source != "none") {
    return "retrieval source \"" + source + "\" is not auto, photos, renders or none";
  }
  if (std::string e = vlad.Validate(); !e.empty()) return "retrieval " + e;
  return "";
}

std::string RetrievalSourceFor(const std::vector<PosedImage>& views, const RetrievalBakeOptions& options) {
  if (options.source != "auto") return options.source;
  for (const PosedImage& view : views) {
    std::error_code error;
    if (view.image_path.empty() || !std::filesystem::is_regular_file(view.image_path, error)) return "renders";
  }
  return "photos";
}

RetrievalIndex BuildMapRetrievalIndex(const SplatModel& model, const std::vector<PosedImage>& views,
                                      const RetrievalBakeOptions& options) {
  if (std::string e = options.Validate(); !e.empty()) throw std::invalid_argument(e);
  const std::string source = RetrievalSourceFor(views, options);
  if (source == "none") return {};
  std::vector<IndexedView> indexed;
  for (const PosedImage& view : views) {
    // A render is made at the working width without distortion: the index
    // then records the camera the render had.
    const PinholeCamera camera =
        source == "photos" ? view.camera : view.camera.WithoutDistortion().Scaled(options.vlad.working_width);
    indexed.push_back({view.name, camera, view.cam_from_world});
  }
  const auto image = [&](std::size_t i) -> Image {
    if (source == "photos") return ReadImage(views[i].image_path);
    MapRenderer renderer;
    RenderResult render;
    renderer.Render(model, indexed[i].camera, indexed[i].cam_from_world, RenderOptions{}, &render);
    return RenderResultToImage(render);
  };
  return BuildRetrievalIndex(indexed, image, source, options.vlad);
}

}  // namespace ugs
