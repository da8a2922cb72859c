#include "ugs/mapper/uncertainty_evidence.h"

#include <tbb/task_arena.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "ugs/mapper/bake.h"
#include "ugs/gradients/fisher.h"
#include "ugs/mapper/imperfect_map.h"
#include "ugs/mapper/synth_parts.h"
#include "ugs/render/projection.h"
#include "ugs/gradients/projection_jacobian.h"
#include "ugs/gradients/rasterizer_backward.h"
#include "ugs/gradients/scaffold_fisher.h"
#include "ugs/render/uncertainty_render.h"
#include "ugs/render/view_gaussians.h"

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

// Step 3 for a Scaffold-GS map, what ugs-map bake computes for one: u per
// neural Gaussian over the offsets and features; *uninformed marks those
// whose offset has no information.
std::vector<float> BakeScaffoldValues(const ScaffoldGsModel& model, const std::vector<PosedImage>& views,
                                      const UncertaintyEvidenceOptions& options,
                                      std::vector<std::uint8_t>* uninformed) {
  ScaffoldFisherOptions fisher_options;
  fisher_options.output = ParseFisherOutput(options.output);
  fisher_options.render.near_plane = options.scene.visibility.near_plane;
  fisher_options.decode = DecodeOptionsFor(fisher_options.render);
  const ScaffoldFisherDiagonal fisher = AccumulateScaffoldFisher(model, views, fisher_options);
  std::vector<float> uncertainty, information;
  ReduceScaffoldFisher(fisher, options.scaffold_parameter_groups, options.lambda, &uncertainty, &information);
  if (uninformed) {
    uninformed->assign(model.num_neural_gaussians(), 0);
    for (std::size_t e = 0; e < uninformed->size(); ++e)
      (*uninformed)[e] = !(fisher.offsets[3 * e] > 0 || fisher.offsets[3 * e + 1] > 0 || fisher.offsets[3 * e + 2] > 0);
  }
  return uncertainty;
}

// Exact nearest neighbour among a cloud's means within a radius, over a hash
// grid of that cell size (27 cells per query).
class NearestMean {
 public:
  NearestMean(const GaussianCloud& cloud, double radius) : cloud_(cloud), radius_(radius) {
    for (std::size_t i = 0; i < cloud.size(); ++i) cells_[Key(Cell(MeanOf(cloud, i)))].push_back(i);
  }
  // The index of the nearest mean within the radius, or -1.
  long Find(const Eigen::Vector3d& x) const {
    const Eigen::Vector3i c = Cell(x);
    long best = -1;
    double best_d2 = radius_ * radius_;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const auto it = cells_.find(Key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (std::size_t i : it->second) {
            const double d2 = (MeanOf(cloud_, i) - x).squaredNorm();
            // Ties go to the lower index: the same answer whatever the order.
            if (d2 < best_d2 || (d2 == best_d2 && best >= 0 && long(i) < best)) {
              best_d2 = d2;
              best = long(i);
            }
          }
        }
    return best;
  }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3d& x) const { return (x / radius_).array().floor().cast<int>(); }
  static std::uint64_t Key(const Eigen::Vector3i& c) {
    const auto u = [](int v) { return std::uint64_t(std::uint32_t(v + (1 << 20))) & 0x1fffff; };
    return u(c.x()) | u(c.y()) << 21 | u(c.z()) << 42;
  }
  const GaussianCloud& cloud_;
  double radius_;
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> cells_;
};

// Step 2 for a built map: each neural Gaussian takes the class of the clean
// Gaussian nearest its centre (the surface it sits on), when within
// surface_distance; a region or well-seen one no baked view informs is
// counted with the others of its side (its u is 1 / lambda: not a measure
// of the surface).
std::vector<EvidenceClass> ClassifyNeuralGaussians(const ScaffoldGsModel& model, const SynthScene& scene,
                                                   const std::vector<EvidenceClass>& clean_classes,
                                                   const std::vector<std::uint8_t>& uninformed,
                                                   const UncertaintyEvidenceOptions& options) {
  const NearestMean nearest(scene.clean, options.surface_distance);
  std::vector<EvidenceClass> classes(model.num_neural_gaussians(), EvidenceClass::kOther);
  for (std::size_t e = 0; e < classes.size(); ++e) {
    const std::array<double, 3> centre = model.NeuralGaussianCentre(e);
    const long i = nearest.Find(Eigen::Vector3d(centre[0], centre[1], centre[2]));
    if (i < 0) continue;
    EvidenceClass c = clean_classes[i];
    if (uninformed[e]) c = c == EvidenceClass::kRegion ? EvidenceClass::kRegionOther
                         : c == EvidenceClass::kWellSeen ? EvidenceClass::kOther : c;
    classes[e] = c;
  }
  return classes;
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
  evidence.uninformed.resize(scene.clean.size());
  for (std::size_t i = 0; i < scene.clean.size(); ++i) evidence.uninformed[i] = evidence.baked_view_counts[i] == 0;
  evidence.scene_seconds = SecondsSince(start);

  std::vector<PosedImage> baked;
  for (int v : evidence.baked_views) baked.push_back(scene.training_views.images[v]);
  baked = FisherViews(baked, options.fisher_width);
  if (options.build_map) {
    start = Clock::now();
    say("building the map measured");
    evidence.built_map = options.build_map(scene, evidence.baked_views);
    if (std::string error = evidence.built_map->Validate(); !error.empty())
      throw std::runtime_error("uncertainty evidence: the map built: " + error);
    evidence.map_seconds = SecondsSince(start);
  }
  start = Clock::now();
  say("baking over " + std::to_string(evidence.baked_views.size()) + " training views");
  const auto bake = [&](const std::vector<PosedImage>& views, std::vector<std::uint8_t>* uninformed) {
    return evidence.built_map ? BakeScaffoldValues(*evidence.built_map, views, options, uninformed)
                              : BakeValues(scene.clean, views, options);
  };
  evidence.uncertainty = bake(baked, &evidence.uninformed);
  if (evidence.built_map) {
    evidence.classes =
        ClassifyNeuralGaussians(*evidence.built_map, scene, evidence.classes, evidence.uninformed, options);
    for (std::size_t e = 0; e < evidence.classes.size(); ++e) {
      evidence.map_region_elements += evidence.classes[e] == EvidenceClass::kRegion;
      evidence.map_well_seen_elements += evidence.classes[e] == EvidenceClass::kWellSeen;
      evidence.map_uninformed_elements += evidence.uninformed[e];
    }
  }
  ClassMeans(evidence.classes, evidence.uncertainty, &evidence.region_u, &evidence.well_seen_u);
  if (options.control) {
    say("control: baking over all " + std::to_string(scene.training_views.images.size()) + " training views");
    evidence.control_uncertainty = bake(FisherViews(scene.training_views.images, options.fisher_width), nullptr);
    ClassMeans(evidence.classes, evidence.control_uncertainty, &evidence.control_region_u,
               &evidence.control_well_seen_u);
  }
  evidence.bake_seconds = SecondsSince(start);

  if (options.mean_block) {
    start = Clock::now();
    say("full mean blocks of the Fisher information");
    const FisherOptions fisher_options = BakeFisherOptions(options);
    ClassMeans(evidence.classes,
               MeanBlockTrace(scene.clean, baked, fisher_options.output, options.lambda, fisher_options.render),
               &evidence.region_block_u, &evidence.well_seen_block_u);
    evidence.block_seconds = SecondsSince(start);
  }

  start = Clock::now();
  say("rendering U from the views that see the region and are not baked");
  EvidenceView best;  // the most region pixels, for the error below
  const auto evaluate = [&](const std::string& set, int index, const PosedImage& view) {
    EvidenceView figures;
    figures.set = set;
    figures.index = index;
    const EvidenceRender rendered = RenderEvidenceView(evidence, view, options);
    const bool qualifies = EvaluateView(rendered, options, &figures);
    if (figures.region_pixels >= best.region_pixels) best = figures;
    if (!qualifies) return;
    if (options.control) {
      const EvidenceRender control = RenderEvidenceView(evidence, view, options, /*control=*/true);
      MeanOverLabels(rendered.label, control.paper, &figures.control_region_paper, &figures.control_well_seen_paper);
    }
    evidence.views.push_back(figures);
  };
  for (int v : evidence.dropped_views) evaluate("training", v, scene.training_views.images[v]);
  for (std::size_t q = 0; q < scene.query_views.images.size(); ++q)
    evaluate("query", int(q), scene.query_views.images[q]);
  if (evidence.views.empty()) {
    std::ostringstream why;
    why << "uncertainty evidence: no view shows both region " << options.region.name
        << " and well-seen surfaces (at least " << 100 * options.min_region_fraction << "% and "
        << 100 * options.min_well_seen_fraction << "% of its pixels); the most region pixels: " << best.set << " view "
        << best.index << ", region " << best.region_pixels << ", well seen " << best.well_seen_pixels
        << ", left out " << best.excluded_pixels << " px";
    throw std::runtime_error(why.str());
  }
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
  if (!(surface_distance > 0 && std::isfinite(surface_distance)))
    return Invalid("surface_distance", "positive and finite", surface_distance);
  if (build_map && mean_block)
    return "UncertaintyEvidenceOptions.mean_block needs the clean cloud's means: it cannot go with build_map.";
  if (build_map && scaffold_parameter_groups.empty())
    return "UncertaintyEvidenceOptions.scaffold_parameter_groups must name at least one group.";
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
  if (control && evidence.control_uncertainty.empty())
    throw std::invalid_argument("RenderEvidenceView: the experiment ran without its control");
  const RenderOptions render_options = SynthRenderOptions(options.scene);
  // The Gaussians the map shows this view: the clean cloud as it is, a
  // built Scaffold-GS map decoded for the view (element(i) its neural
  // Gaussian).
  ViewGaussians gaussians;
  if (evidence.built_map)
    gaussians.Update(*evidence.built_map, view.camera, view.cam_from_world, DecodeOptionsFor(render_options));
  const GaussianCloud& cloud = evidence.built_map ? gaussians.cloud() : evidence.scene.clean;
  const auto element = [&](std::size_t i) { return evidence.built_map ? gaussians.element(i) : i; };
  std::vector<float> values;
  const std::vector<float>& per_element = control ? evidence.control_uncertainty : evidence.uncertainty;
  if (evidence.built_map) gaussians.Gather(per_element, &values);
  const std::vector<float> weighted =
      DepthWeightedValues(cloud, evidence.built_map ? values : per_element, view.cam_from_world);
  // Channel 0 is RenderWithUncertainty's; then the indicators of the region,
  // the well-seen Gaussians and those no baked view informs.
  constexpr int kChannels = 4;
  std::vector<float> extra(kChannels * cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const std::size_t e = element(i);
    extra[kChannels * i] = weighted[i];
    extra[kChannels * i + 1] = evidence.classes[e] == EvidenceClass::kRegion;
    extra[kChannels * i + 2] = evidence.classes[e] == EvidenceClass::kWellSeen;
    extra[kChannels * i + 3] = evidence.uninformed[e];
  }
  EvidenceRender out;
  out.render = Render(cloud, view.camera, view.cam_from_world, render_options, ExtraChannels{kChannels, extra.data()});
  out.paper = CompositeUncertainty(out.render, 0, UncertaintyComposite::kPaperEq7);
  out.released = CompositeUncertainty(out.render, 0, UncertaintyComposite::kReleasedCode);
  const std::size_t pixels = out.paper.size();
  out.label.assign(pixels, kLabelNone);
  const float threshold = static_cast<float>(options.label_threshold);
  for (std::size_t p = 0; p < pixels; ++p) {
    if (out.render.n_contrib[p] == 0) continue;
    const float* e = &out.render.extra[kChannels * p];
    const std::uint8_t label = e[1] >= threshold ? kLabelRegion : e[2] >= threshold ? kLabelWellSeen : kLabelNone;
    // A Gaussian no baked view informs: u = 1 / lambda per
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
  const std::vector<std::string>& groups =
      evidence.built_map ? options.scaffold_parameter_groups : options.parameter_groups;
  std::string group_list;
  for (const std::string& g : groups) group_list += (group_list.empty() ? "" : ",") + g;
  if (evidence.built_map) {
    const ScaffoldGsModel& map = *evidence.built_map;
    std::snprintf(line, sizeof(line),
                  "map measured: Scaffold-GS, %zu anchors x %d offsets (built in %.1f s); neural Gaussians on the "
                  "region's surface %zu, on well-seen surfaces %zu, no baked view informs %zu of %zu\n",
                  map.num_anchors(), map.config.n_offsets, evidence.map_seconds, evidence.map_region_elements,
                  evidence.map_well_seen_elements, evidence.map_uninformed_elements, map.num_neural_gaussians());
    out << line;
  }
  std::snprintf(line, sizeof(line),
                "per %s (sum of the damped inverse diagonal over %s, %s output): mean u region %.4g, well seen "
                "%.4g, ratio %.2f\n",
                evidence.built_map ? "neural Gaussian" : "Gaussian", group_list.c_str(), options.output.c_str(),
                evidence.region_u, evidence.well_seen_u, evidence.GaussianRatio());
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
  std::snprintf(line, sizeof(line), "time: scene %.1f s, map %.1f s, bake %.1f s, block %.1f s, renders %.1f s",
                evidence.scene_seconds, evidence.map_seconds, evidence.bake_seconds, evidence.block_seconds, evidence.render_seconds);
  out << line;
  return out.str();
}

}  // namespace ugs
