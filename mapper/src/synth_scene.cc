#include "ugs/mapper/synth_scene.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "ugs/mapper/synth_parts.h"

namespace ugs {
namespace {

std::string Invalid(const char* field, const char* rule, double value) {
  std::ostringstream out;
  out << "SynthSceneOptions." << field << " must be " << rule << " (is " << value << ").";
  return out.str();
}

Eigen::Vector3d MeanOf(const GaussianCloud& cloud, std::size_t i) {
  return Eigen::Vector3d(cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]);
}

double Median(std::vector<int> values) {
  if (values.empty()) return 0.0;
  const std::size_t middle = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + middle, values.end());
  if (values.size() % 2 == 1) return values[middle];
  const int upper = values[middle];
  const int lower = *std::max_element(values.begin(), values.begin() + middle);
  return 0.5 * (lower + upper);
}

}  // namespace

std::string SynthSceneOptions::Validate() const {
  if (width < 16 || width > 8192) return Invalid("width", "in [16, 8192]", width);
  if (height < 16 || height > 8192) return Invalid("height", "in [16, 8192]", height);
  if (!std::isfinite(focal_at_640) || focal_at_640 <= 0) return Invalid("focal_at_640", "> 0", focal_at_640);
  // Two of the training views are the peeks; the loop needs a few more.
  if (num_training_views < 6) return Invalid("num_training_views", ">= 6", num_training_views);
  if (num_query_views < 1) return Invalid("num_query_views", ">= 1", num_query_views);
  // Below 5 mm the room holds millions of Gaussians; above 0.5 m nothing is
  // left of its surfaces.
  if (!std::isfinite(gaussian_spacing) || gaussian_spacing < 0.005 || gaussian_spacing > 0.5)
    return Invalid("gaussian_spacing", "in [0.005, 0.5] metres", gaussian_spacing);
  if (sh_degree < 0 || sh_degree > 3) return Invalid("sh_degree", "in [0, 3]", sh_degree);
  if (num_threads < 0) return Invalid("num_threads", ">= 0", num_threads);
  if (std::string error = visibility.Validate(); !error.empty()) return "SynthSceneOptions.visibility: " + error;
  if (std::string error = imperfect.Validate(); !error.empty()) return "SynthSceneOptions.imperfect: " + error;
  return "";
}

SynthSceneOptions SynthSceneOptions::Small() {
  SynthSceneOptions options;
  options.width = 320;
  options.height = 240;
  options.gaussian_spacing = 0.06;
  return options;
}


RenderOptions SynthRenderOptions(const SynthSceneOptions& options) {
  RenderOptions render;
  render.near_plane = options.visibility.near_plane;
  render.num_threads = options.num_threads;
  return render;
}

SynthScene MakeSynthScene(const SynthSceneOptions& options, const TrainingRenderCallback& on_training_render) {
  if (const std::string error = options.Validate(); !error.empty()) throw std::invalid_argument(error);

  SynthLayout layout = BuildSynthLayout(options.seed, options.gaussian_spacing, options.sh_degree);
  SynthTrajectories trajectories = MakeSynthTrajectories(options);
  const RenderOptions render_options = SynthRenderOptions(options);

  // The training photos double as the occlusion test of the view counts.
  ViewCoverage coverage(layout.cloud.size());
  for (std::size_t k = 0; k < trajectories.training.images.size(); ++k) {
    const PosedImage& view = trajectories.training.images[k];
    RenderSummary summary;
    const RenderResult render = Render(layout.cloud, view.camera, view.cam_from_world, render_options, {}, &summary);
    AccumulateViewCoverage(layout.cloud, view.camera, view.cam_from_world, render, int(k), options.visibility,
                           &coverage);
    if (on_training_render) on_training_render(int(k), view, render, summary);
  }

  ImperfectMap imperfect =
      MakeImperfectMap(layout.cloud, trajectories.training, coverage, options.imperfect, options.seed);

  SynthScene scene;
  scene.clean = std::move(layout.cloud);
  scene.imperfect = std::move(imperfect.cloud);
  scene.num_floaters = imperfect.num_floaters;
  scene.view_counts = std::move(coverage.view_counts);
  scene.primary_view = std::move(coverage.primary_view);
  scene.displacement = std::move(imperfect.displacement);
  scene.surface_of = std::move(layout.surface_of);
  scene.surface_names = std::move(layout.surface_names);
  scene.training_views = std::move(trajectories.training);
  scene.query_views = std::move(trajectories.query);
  scene.room = layout.room;
  scene.poorly_seen = std::move(layout.poorly_seen);
  scene.poorly_textured = std::move(layout.poorly_textured);
  scene.peek_training_views = std::move(trajectories.peek_training_views);
  scene.poorly_seen_query_views = std::move(trajectories.poorly_seen_query_views);
  return scene;
}

CoverageSummary SummarizeCoverage(const SynthScene& scene) {
  CoverageSummary summary;
  std::vector<int> rest_seen_counts;
  double region_displacement = 0, rest_displacement = 0;
  for (std::size_t i = 0; i < scene.clean.size(); ++i) {
    const int views = scene.view_counts[i];
    const double displacement = std::abs(double(scene.displacement[i]));
    if (scene.poorly_seen.box.Contains(MeanOf(scene.clean, i))) {
      ++summary.region_gaussians;
      region_displacement += displacement;
      if (views == 0) ++summary.region_unseen;
      else if (views <= 2) ++summary.region_seen_by_1_or_2;
      else ++summary.region_seen_by_more;
      continue;
    }
    ++summary.rest_gaussians;
    if (views == 0) {
      ++summary.rest_unseen;
      continue;
    }
    rest_displacement += displacement;
    rest_seen_counts.push_back(views);
    if (views >= 10) ++summary.rest_seen_by_10_or_more;
  }
  summary.rest_median_views = Median(rest_seen_counts);
  if (summary.region_gaussians > 0) summary.region_mean_abs_displacement = region_displacement / summary.region_gaussians;
  if (!rest_seen_counts.empty()) summary.rest_mean_abs_displacement = rest_displacement / rest_seen_counts.size();
  return summary;
}

}  // namespace ugs
