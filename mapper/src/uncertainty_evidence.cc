#include "ugs/mapper/uncertainty_evidence.h"

#include <tbb/task_arena.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "ugs/mapper/bake.h"
#include "ugs/gradients/fisher.h"
#include "ugs/mapper/imperfect_map.h"
#include "ugs/mapper/synth_parts.h"
#include "ugs/render/projection.h"
#include "ugs/gradients/projection_jacobian.h"
#include "ugs/gradients/rasterizer_backward.h"
#include "ugs/render/uncertainty_render.h"

namespace ugs {
namespace {

constexpr double kPi = 3.14159265358979323846;

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

Eigen::Vector3d MeanOf(const GaussianCloud& cloud, std::size_t i) {
  return Eigen::Vector3d(cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]);
}

// The disc's normal: its rotation's z axis (the built-in scene's discs point
// it into free space).
Eigen::Vector3d NormalOf(const GaussianCloud& cloud, std::size_t i) {
  const float* q = &cloud.rotations[4 * i];
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix().col(2);
}

std::string Invalid(const std::string& field, const std::string& rule, double value) {
  std::ostringstream out;
  out << "UncertaintyEvidenceOptions." << field << " must be " << rule << " (is " << value << ").";
  return out.str();
}

// Which Gaussians a training view sees: the scene's own test
// (AccumulateViewCoverage) on the scene's own render of the view.
std::vector<bool> SeenByView(const GaussianCloud& cloud, const PosedImage& view, const RenderResult& render,
                             int index, const VisibilityTest& test) {
  ViewCoverage coverage(cloud.size());
  AccumulateViewCoverage(cloud, view.camera, view.cam_from_world, render, index, test, &coverage);
  std::vector<bool> seen(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) seen[i] = coverage.view_counts[i] > 0;
  return seen;
}

// Step 2: the grazing views kept and the views dropped.
void ChooseViews(const SynthScene& scene, const std::vector<std::vector<bool>>& seen,
                 const std::vector<std::size_t>& members, const UncertaintyEvidenceOptions& options,
                 UncertaintyEvidence* evidence) {
  const double max_sine = std::sin(options.grazing_degrees * kPi / 180.0);
  std::vector<EvidenceGrazingView> grazing;
  std::vector<int> seeing;
  for (std::size_t v = 0; v < seen.size(); ++v) {
    const Eigen::Vector3d centre = CameraCentreInWorld(scene.training_views.images[v].cam_from_world);
    std::size_t count = 0;
    double sine = 0, distance = 0;
    for (std::size_t i : members) {
      if (!seen[v][i]) continue;
      const Eigen::Vector3d ray = centre - MeanOf(scene.clean, i);
      ++count;
      sine += std::abs(NormalOf(scene.clean, i).dot(ray.normalized()));
      distance += ray.norm();
    }
    if (count == 0) continue;
    seeing.push_back(int(v));
    if (sine / count < max_sine)
      grazing.push_back({int(v), double(count) / members.size(), std::asin(sine / count) * 180.0 / kPi,
                         distance / count});
  }
  // Most coverage first; ties by index (stable sort keeps view order).
  std::stable_sort(grazing.begin(), grazing.end(),
                   [](const EvidenceGrazingView& a, const EvidenceGrazingView& b) { return a.coverage > b.coverage; });
  if (grazing.size() > std::size_t(options.max_grazing_views)) grazing.resize(options.max_grazing_views);
  if (grazing.empty())
    throw std::runtime_error("uncertainty evidence: no training view sees region " + options.region.name +
                             " at less than " + std::to_string(options.grazing_degrees) + " degrees");
  std::vector<bool> baked(seen.size(), true);
  for (int v : seeing) baked[v] = false;
  for (const EvidenceGrazingView& g : grazing) baked[g.index] = true;
  // The kept grazing views are baked; the other views that see the region
  // are dropped.
  for (std::size_t v = 0; v < seen.size(); ++v) {
    std::vector<int>& set = baked[v] ? evidence->baked_views : evidence->dropped_views;
    set.push_back(int(v));
  }
  evidence->grazing_views = std::move(grazing);
}

// Step 2 continued: the classes of the Gaussians under the baked views.
void ClassifyGaussians(const std::vector<std::vector<bool>>& seen, const std::vector<bool>& in_region,
                       const UncertaintyEvidenceOptions& options, UncertaintyEvidence* evidence) {
  const std::size_t n = in_region.size();
  evidence->baked_view_counts.assign(n, 0);
  for (int v : evidence->baked_views)
    for (std::size_t i = 0; i < n; ++i) evidence->baked_view_counts[i] += seen[v][i];
  evidence->classes.assign(n, EvidenceClass::kOther);
  for (std::size_t i = 0; i < n; ++i) {
    const int baked = evidence->baked_view_counts[i];
    if (in_region[i]) {
      ++evidence->region_gaussians;
      const bool poorly = baked >= 1 && baked <= 2;
      evidence->region_seen_by_1_or_2 += poorly;
      evidence->classes[i] = poorly ? EvidenceClass::kRegion : EvidenceClass::kRegionOther;
      continue;
    }
    const int all = evidence->scene.view_counts[i];  // every training view
    if (all == 0) continue;
    ++evidence->rest_seen;
    evidence->rest_well_seen_all_views += all >= options.well_seen_views;
    if (baked >= options.well_seen_views) {
      ++evidence->rest_well_seen;
      evidence->classes[i] = EvidenceClass::kWellSeen;
    }
  }
}

FisherOptions BakeFisherOptions(const UncertaintyEvidenceOptions& options) {
  FisherOptions fisher;
  fisher.output = ParseFisherOutput(options.output);
  fisher.render.near_plane = options.scene.visibility.near_plane;
  return fisher;
}

// Step 3, what ugs-map bake computes (bake.h): u_i over the views.
std::vector<float> BakeValues(const GaussianCloud& cloud, const std::vector<PosedImage>& views,
                              const UncertaintyEvidenceOptions& options) {
  const FisherDiagonal fisher = AccumulateFisher(cloud, views, BakeFisherOptions(options));
  std::vector<float> uncertainty, information;
  ReduceFisher(fisher, options.parameter_groups, options.lambda, &uncertainty, &information);
  return uncertainty;
}

// Mean of values over the Gaussians of two classes.
template <class T>
void ClassMeans(const std::vector<EvidenceClass>& classes, const std::vector<T>& values, double* region,
                double* well_seen) {
  double sums[2] = {0, 0};
  std::size_t counts[2] = {0, 0};
  for (std::size_t i = 0; i < classes.size(); ++i) {
    const int k = classes[i] == EvidenceClass::kRegion ? 0 : classes[i] == EvidenceClass::kWellSeen ? 1 : -1;
    if (k < 0) continue;
    sums[k] += values[i];
    ++counts[k];
  }
  *region = counts[0] ? sums[0] / counts[0] : 0.0;
  *well_seen = counts[1] ? sums[1] / counts[1] : 0.0;
}

// trace((H_mean + lambda I)^-1) per Gaussian, H_mean the full 3x3 block of
// the Fisher information over the mean (G_mean^T M G_mean summed over the
// views: the off-diagonal terms the baked diagonal leaves out).
std::vector<double> MeanBlockTrace(const GaussianCloud& cloud, const std::vector<PosedImage>& views,
                                   FisherOutput output, double lambda, const RenderOptions& render) {
  std::vector<Eigen::Matrix3d> blocks(cloud.size(), Eigen::Matrix3d::Zero());
  const InformationChannels channels{output != FisherOutput::kDepth, output != FisherOutput::kRgb};
  BackwardRenderer renderer;
  for (const PosedImage& view : views) {
    const ProjectionCamera camera = MakeProjectionCamera(view.camera, view.cam_from_world, render.near_plane);
    renderer.VisitInformation(cloud, view.camera, view.cam_from_world, render, channels,
                              [&](std::size_t i, const double* packed) {
                                ViewJacobian jac;
                                ComputeViewJacobian(cloud, i, camera, render, /*with_pose=*/false, &jac);
                                Eigen::Matrix<double, kNumViewQuantities, kNumViewQuantities> m;
                                for (int a = 0; a < kNumViewQuantities; ++a)
                                  for (int b = a; b < kNumViewQuantities; ++b)
                                    m(a, b) = m(b, a) = packed[PackedInformationIndex(a, b)];
                                const auto g = jac.base.leftCols<3>();
                                blocks[i] += g.transpose() * m * g;
                              });
  }
  std::vector<double> trace(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i)
    trace[i] = (blocks[i] + lambda * Eigen::Matrix3d::Identity()).inverse().trace();
  return trace;
}

// Adds one view's labelled pixels; returns false when it does not qualify.
bool EvaluateView(const EvidenceRender& rendered, const UncertaintyEvidenceOptions& options, EvidenceView* out) {
  const std::size_t pixels = rendered.label.size();
  double sums[2][3] = {{0, 0, 0}, {0, 0, 0}};
  std::size_t counts[2] = {0, 0};
  for (std::size_t p = 0; p < pixels; ++p) {
    out->excluded_pixels += rendered.label[p] == kLabelExcluded;
    if (rendered.label[p] != kLabelRegion && rendered.label[p] != kLabelWellSeen) continue;
    const int k = rendered.label[p] == kLabelRegion ? 0 : 1;
    ++counts[k];
    sums[k][0] += rendered.render.depth[p];
    sums[k][1] += rendered.paper[p];
    sums[k][2] += rendered.released[p];
  }
  out->region_pixels = counts[0];
  out->well_seen_pixels = counts[1];
  if (counts[0] < options.min_region_fraction * pixels || counts[1] < options.min_well_seen_fraction * pixels ||
      counts[0] == 0 || counts[1] == 0)
    return false;
  out->region_depth = sums[0][0] / counts[0];
  out->well_seen_depth = sums[1][0] / counts[1];
  out->region_paper = sums[0][1] / counts[0];
  out->well_seen_paper = sums[1][1] / counts[1];
  out->region_released = sums[0][2] / counts[0];
  out->well_seen_released = sums[1][2] / counts[1];
  return true;
}

void MeanOverLabels(const std::vector<std::uint8_t>& label, const std::vector<float>& values, double* region,
                    double* well_seen) {
  double sums[2] = {0, 0};
  std::size_t counts[2] = {0, 0};
  for (std::size_t p = 0; p < label.size(); ++p) {
    if (label[p] != kLabelRegion && label[p] != kLabelWellSeen) continue;
    const int k = label[p] == kLabelRegion ? 0 : 1;
    sums[k] += values[p];
    ++counts[k];
  }
  *region = counts[0] ? sums[0] / counts[0] : 0.0;
  *well_seen = counts[1] ? sums[1] / counts[1] : 0.0;
}

// Pools the views' pixels: each pixel counts once.
void PoolViews(UncertaintyEvidence* evidence) {
  double sums[2][3] = {{0, 0, 0}, {0, 0, 0}};
  double counts[2] = {0, 0};
  for (const EvidenceView& view : evidence->views) {
    sums[0][0] += view.region_paper * view.region_pixels;
    sums[0][1] += view.region_released * view.region_pixels;
    sums[0][2] += view.control_region_paper * view.region_pixels;
    counts[0] += view.region_pixels;
    sums[1][0] += view.well_seen_paper * view.well_seen_pixels;
    sums[1][1] += view.well_seen_released * view.well_seen_pixels;
    sums[1][2] += view.control_well_seen_paper * view.well_seen_pixels;
    counts[1] += view.well_seen_pixels;
  }
  evidence->region_paper = sums[0][0] / counts[0];
  evidence->region_released = sums[0][1] / counts[0];
  evidence->control_region_paper = sums[0][2] / counts[0];
  evidence->well_seen_paper = sums[1][0] / counts[1];
  evidence->well_seen_released = sums[1][1] / counts[1];
  evidence->control_well_seen_paper = sums[1][2] / counts[1];
}

UncertaintyEvidence Run(const UncertaintyEvidenceOptions& options, const std::function<void(const std::string&)>& say) {
  UncertaintyEvidence evidence;
  auto start = Clock::now();
  say("building the scene and its training renders");
  // The scene renders each training view once, for its photos and view
  // counts; the per-view test runs on that render (the layout is the cloud
  // the scene will hold: MakeSynthScene is deterministic).
  GaussianCloud layout =
      BuildSynthLayout(options.scene.seed, options.scene.gaussian_spacing, options.scene.sh_degree).cloud;
  std::vector<std::vector<bool>> seen;
  evidence.scene = MakeSynthScene(options.scene, [&](int v, const PosedImage& view, const RenderResult& render,
                                                     const RenderSummary&) {
    seen.push_back(SeenByView(layout, view, render, v, options.scene.visibility));
  });
  SynthScene& scene = evidence.scene;
  if (layout.means != scene.clean.means) throw std::logic_error("uncertainty evidence: the layout is not the scene's");
  layout = GaussianCloud();
  std::vector<bool> in_region(scene.clean.size());
  std::vector<std::size_t> members;
  for (std::size_t i = 0; i < scene.clean.size(); ++i)
    if ((in_region[i] = options.region.box.Contains(MeanOf(scene.clean, i)))) members.push_back(i);
  if (members.empty())
    throw std::runtime_error("uncertainty evidence: region " + options.region.name + " holds no Gaussian");
  ChooseViews(scene, seen, members, options, &evidence);
  ClassifyGaussians(seen, in_region, options, &evidence);
  evidence.scene_seconds = SecondsSince(start);

  start = Clock::now();
  say("baking over " + std::to_string(evidence.baked_views.size()) + " training views");
  std::vector<PosedImage> baked;
  for (int v : evidence.baked_views) baked.push_back(scene.training_views.images[v]);
  baked = FisherViews(baked, options.fisher_width);
  const FisherOptions fisher_options = BakeFisherOptions(options);
  evidence.uncertainty = BakeValues(scene.clean, baked, options);
  ClassMeans(evidence.classes, evidence.uncertainty, &evidence.region_u, &evidence.well_seen_u);
  if (options.control) {
    say("control: baking over all " + std::to_string(scene.training_views.images.size()) + " training views");
    evidence.control_uncertainty =
        BakeValues(scene.clean, FisherViews(scene.training_views.images, options.fisher_width), options);
    ClassMeans(evidence.classes, evidence.control_uncertainty, &evidence.control_region_u,
               &evidence.control_well_seen_u);
  }
  evidence.bake_seconds = SecondsSince(start);

  if (options.mean_block) {
    start = Clock::now();
    say("full mean blocks of the Fisher information");
    ClassMeans(evidence.classes,
               MeanBlockTrace(scene.clean, baked, fisher_options.output, options.lambda, fisher_options.render),
               &evidence.region_block_u, &evidence.well_seen_block_u);
    evidence.block_seconds = SecondsSince(start);
  }

  start = Clock::now();
  say("rendering U from the views that see the region and are not baked");
  const auto evaluate = [&](const std::string& set, int index, const PosedImage& view) {
    EvidenceView figures;
    figures.set = set;
    figures.index = index;
    const EvidenceRender rendered = RenderEvidenceView(evidence, view, options);
    if (!EvaluateView(rendered, options, &figures)) return;
    if (options.control) {
      const EvidenceRender control = RenderEvidenceView(evidence, view, options, /*control=*/true);
      MeanOverLabels(rendered.label, control.paper, &figures.control_region_paper, &figures.control_well_seen_paper);
    }
    evidence.views.push_back(figures);
  };
  for (int v : evidence.dropped_views) evaluate("training", v, scene.training_views.images[v]);
  for (std::size_t q = 0; q < scene.query_views.images.size(); ++q)
    evaluate("query", int(q), scene.query_views.images[q]);
  if (evidence.views.empty())
    throw std::runtime_error("uncertainty evidence: no view shows both region " + options.region.name +
                             " and well-seen surfaces");
  PoolViews(&evidence);
  evidence.render_seconds = SecondsSince(start);
  return evidence;
}

}  // namespace

SynthSceneOptions UncertaintyEvidenceOptions::DefaultScene() {
  SynthSceneOptions scene;
  scene.num_training_views = 200;
  return scene;
}

SceneRegion UncertaintyEvidenceOptions::DefaultRegion() {
  SceneRegion region;
  region.name = "south_wall_patch";
  region.description =
      "an 0.78 x 0.8 m patch of the south wall's mural (x in [-1.98, -1.2], z in [1.6, 2.4], y = -2), which the "
      "loop's north side sees head-on";
  // 2 cm thick around the wall plane; 2 cm short of the west wall.
  region.box = {Eigen::Vector3d(-1.98, -2.01, 1.6), Eigen::Vector3d(-1.2, -1.99, 2.4)};
  return region;
}

UncertaintyEvidenceOptions UncertaintyEvidenceOptions::Small() {
  UncertaintyEvidenceOptions options;
  const int views = options.scene.num_training_views;
  options.scene = SynthSceneOptions::Small();
  options.scene.num_training_views = views;
  options.fisher_width = 160;
  return options;
}

std::string UncertaintyEvidenceOptions::Validate() const {
  if (std::string error = scene.Validate(); !error.empty()) return "UncertaintyEvidenceOptions.scene: " + error;
  if (!(region.box.min.array() < region.box.max.array()).all())
    return "UncertaintyEvidenceOptions.region.box must have min < max in every axis.";
  if (!(grazing_degrees > 0 && grazing_degrees < 90)) return Invalid("grazing_degrees", "in (0, 90)", grazing_degrees);
  if (max_grazing_views < 1 || max_grazing_views > 2) return Invalid("max_grazing_views", "1 or 2", max_grazing_views);
  if (well_seen_views < 3) return Invalid("well_seen_views", ">= 3", well_seen_views);
  if (fisher_width < 0) return Invalid("fisher_width", ">= 0", fisher_width);
  if (!(label_threshold > 0 && label_threshold <= 1)) return Invalid("label_threshold", "in (0, 1]", label_threshold);
  if (!(min_region_fraction >= 0 && min_region_fraction < 1))
    return Invalid("min_region_fraction", "in [0, 1)", min_region_fraction);
  if (!(min_well_seen_fraction >= 0 && min_well_seen_fraction < 1))
    return Invalid("min_well_seen_fraction", "in [0, 1)", min_well_seen_fraction);
  if (num_threads < 0) return Invalid("num_threads", ">= 0", num_threads);
  if (!(lambda > 0 && std::isfinite(lambda))) return Invalid("lambda", "positive and finite", lambda);
  if (parameter_groups.empty()) return "UncertaintyEvidenceOptions.parameter_groups must name at least one group.";
  try {
    for (const std::string& group : parameter_groups) ParameterGroupNames(group);
    ParseFisherOutput(output);
  } catch (const std::invalid_argument& e) {
    return std::string("UncertaintyEvidenceOptions: ") + e.what();
  }
  return "";
}

double UncertaintyEvidence::ReleasedGeometricRatio() const { return std::exp(region_released - well_seen_released); }

UncertaintyEvidence RunUncertaintyEvidence(const UncertaintyEvidenceOptions& options,
                                           const std::function<void(const std::string&)>& progress) {
  if (std::string error = options.Validate(); !error.empty()) throw std::invalid_argument(error);
  const auto say = [&](const std::string& line) {
    if (progress) progress(line);
  };
  if (options.num_threads == 0) return Run(options, say);
  tbb::task_arena arena(options.num_threads);
  return arena.execute([&] { return Run(options, say); });
}

EvidenceRender RenderEvidenceView(const UncertaintyEvidence& evidence, const PosedImage& view,
                                  const UncertaintyEvidenceOptions& options, bool control) {
  const GaussianCloud& cloud = evidence.scene.clean;
  if (control && evidence.control_uncertainty.empty())
    throw std::invalid_argument("RenderEvidenceView: the experiment ran without its control");
  const std::vector<float> weighted =
      DepthWeightedValues(cloud, control ? evidence.control_uncertainty : evidence.uncertainty, view.cam_from_world);
  // Channel 0 is RenderWithUncertainty's; then the indicators of the region,
  // the well-seen Gaussians and those no baked view sees.
  constexpr int kChannels = 4;
  std::vector<float> extra(kChannels * cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    extra[kChannels * i] = weighted[i];
    extra[kChannels * i + 1] = evidence.classes[i] == EvidenceClass::kRegion;
    extra[kChannels * i + 2] = evidence.classes[i] == EvidenceClass::kWellSeen;
    extra[kChannels * i + 3] = evidence.baked_view_counts[i] == 0;
  }
  EvidenceRender out;
  out.render = Render(cloud, view.camera, view.cam_from_world, SynthRenderOptions(options.scene),
                      ExtraChannels{kChannels, extra.data()});
  out.paper = CompositeUncertainty(out.render, 0, UncertaintyComposite::kPaperEq7);
  out.released = CompositeUncertainty(out.render, 0, UncertaintyComposite::kReleasedCode);
  const std::size_t pixels = out.paper.size();
  out.label.assign(pixels, kLabelNone);
  const float threshold = static_cast<float>(options.label_threshold);
  for (std::size_t p = 0; p < pixels; ++p) {
    if (out.render.n_contrib[p] == 0) continue;
    const float* e = &out.render.extra[kChannels * p];
    const std::uint8_t label = e[1] >= threshold ? kLabelRegion : e[2] >= threshold ? kLabelWellSeen : kLabelNone;
    // A Gaussian no baked view sees has no information: u = 1 / lambda per
    // parameter, 1e8 times a well-seen one's, so any weight of it decides
    // the pixel's U. Such pixels are neither poorly nor well seen.
    out.label[p] = label != kLabelNone && e[3] > 0.0f ? kLabelExcluded : label;
  }
  return out;
}

std::string DescribeUncertaintyEvidence(const UncertaintyEvidenceOptions& options,
                                        const UncertaintyEvidence& evidence) {
  const SynthScene& scene = evidence.scene;
  std::ostringstream out;
  char line[512];
  std::snprintf(line, sizeof(line),
                "scene: %zu Gaussians, %zu training views at %dx%d; region %s: %zu Gaussians\n", scene.clean.size(),
                scene.training_views.images.size(), options.scene.width, options.scene.height,
                options.region.name.c_str(), evidence.region_gaussians);
  out << line;
  out << "baked views: " << evidence.baked_views.size() << " (dropped " << evidence.dropped_views.size()
      << " that see the region; kept grazing:";
  for (const EvidenceGrazingView& g : evidence.grazing_views) {
    std::snprintf(line, sizeof(line), " %d (sees %.0f%%, %.1f deg to the surface, %.2f m)", g.index,
                  100 * g.coverage, g.angle_degrees, g.distance);
    out << line;
  }
  out << ")\n";
  std::snprintf(line, sizeof(line),
                "coverage: region seen by 1-2 baked views: %zu of %zu; rest seen by >= %d baked views: %zu of %zu "
                "(%.0f%%; all %zu training views: %.0f%%)\n",
                evidence.region_seen_by_1_or_2, evidence.region_gaussians, options.well_seen_views,
                evidence.rest_well_seen, evidence.rest_seen, 100.0 * evidence.rest_well_seen / evidence.rest_seen,
                scene.training_views.images.size(), 100.0 * evidence.rest_well_seen_all_views / evidence.rest_seen);
  out << line;
  std::snprintf(line, sizeof(line), "per Gaussian (%s, %s output): mean u region %.4g, well seen %.4g, ratio %.2f\n",
                "trace of the damped inverse diagonal over the mean", options.output.c_str(), evidence.region_u,
                evidence.well_seen_u, evidence.GaussianRatio());
  out << line;
  if (options.control) {
    std::snprintf(line, sizeof(line), "  control, baked over all %zu views: region %.4g, well seen %.4g, ratio %.2f\n",
                  scene.training_views.images.size(), evidence.control_region_u, evidence.control_well_seen_u,
                  evidence.ControlGaussianRatio());
    out << line;
  }
  if (options.mean_block) {
    std::snprintf(line, sizeof(line),
                  "per Gaussian, full 3x3 mean block: mean trace region %.4g, well seen %.4g, ratio %.3g\n",
                  evidence.region_block_u, evidence.well_seen_block_u,
                  evidence.region_block_u / evidence.well_seen_block_u);
    out << line;
  }
  std::snprintf(line, sizeof(line),
                "rendered U over %zu views: paper Eq. 7 mean region %.4g, well seen %.4g, ratio %.2f; released rule "
                "(log) mean region %.3f, well seen %.3f, geometric ratio %.2f\n",
                evidence.views.size(), evidence.region_paper, evidence.well_seen_paper, evidence.PaperRatio(),
                evidence.region_released, evidence.well_seen_released, evidence.ReleasedGeometricRatio());
  out << line;
  if (options.control) {
    std::snprintf(line, sizeof(line),
                  "  control, baked over all views: paper Eq. 7 region %.4g, well seen %.4g, ratio %.2f\n",
                  evidence.control_region_paper, evidence.control_well_seen_paper, evidence.ControlPaperRatio());
    out << line;
  }
  for (const EvidenceView& view : evidence.views) {
    std::snprintf(line, sizeof(line),
                  "  %-8s %4d: region %5zu px at %.2f m, well seen %6zu px at %.2f m (%zu px left out); paper "
                  "%.4g / %.4g = %.2f (control %.2f); released %.2f - %.2f\n",
                  view.set.c_str(), view.index, view.region_pixels, view.region_depth, view.well_seen_pixels,
                  view.well_seen_depth, view.excluded_pixels, view.region_paper, view.well_seen_paper,
                  view.PaperRatio(),
                  options.control ? view.control_region_paper / view.control_well_seen_paper : 0.0,
                  view.region_released, view.well_seen_released);
    out << line;
  }
  std::snprintf(line, sizeof(line), "time: scene %.1f s, bake %.1f s, block %.1f s, renders %.1f s",
                evidence.scene_seconds, evidence.bake_seconds, evidence.block_seconds, evidence.render_seconds);
  out << line;
  return out.str();
}

}  // namespace ugs
