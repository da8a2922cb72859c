// Evidence that the baked uncertainty means something (docs/uncertainty.md,
// "What the built-in scene shows"): on the built-in scene, bake from a
// training set that leaves one region seen by only one or two training views
// at grazing angles and the rest of the room by many, then compare the baked
// per-Gaussian values and the rendered uncertainty map U over that region with
// those over well-seen surfaces.
//
// The experiment:
// 1. Build the scene; for every training view record which Gaussians it sees
//    (AccumulateViewCoverage, the scene's own visibility test).
// 2. The region is a box around part of one surface. Every training view that
//    sees any of its Gaussians is dropped from the bake, except the (at most
//    max_grazing_views) grazing ones that see most of it: views whose rays
//    meet the surface at less than grazing_degrees on average.
// 3. Bake u_i over the remaining views exactly as ugs-map bake does
//    (AccumulateFisher + ReduceFisher, the same options).
// 4. Render U (RenderWithUncertainty's composite) from views that see the
//    region and are not in the bake: the dropped training views and the query
//    views. Pixels are labelled by compositing per-Gaussian indicator channels
//    (region / well seen), threshold label_threshold; a pixel that also
//    blends a Gaussian no baked view sees is left out (kLabelExcluded).
// 5. The control (option): the same over every training view, on the same
//    Gaussians, views and pixels.
// Figures: mean u per Gaussian, and mean rendered U per pixel, over the
// region's Gaussians seen by 1-2 baked views and over the Gaussians outside
// it seen by at least well_seen_views baked views.
//
// With build_map the experiment measures another map of the same scene (a
// Scaffold-GS model trained from the scene's photos): steps 1-2 as above on
// the clean cloud; the map's neural Gaussians take the class of the surface
// they sit on (the nearest clean Gaussian); steps 3-5 on the map, baked with
// the Scaffold-GS Fisher as ugs-map bake bakes it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "ugs/formats/scaffold_gs.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/render/rasterizer.h"

namespace ugs {

struct UncertaintyEvidenceOptions {
  // The built-in scene with a denser training trajectory (200 views instead
  // of 100): dropping every view that sees the region still leaves most of
  // the room seen by ten or more (docs/uncertainty.md has the counts).
  SynthSceneOptions scene = DefaultScene();
  // Part of one surface of the scene, seen head-on by many loop views.
  SceneRegion region = DefaultRegion();
  double grazing_degrees = 20.0;
  int max_grazing_views = 2;
  int well_seen_views = 10;

  // The bake, as ugs-map bake takes it (docs/uncertainty.md).
  std::vector<std::string> parameter_groups = {"mean"};
  double lambda = 1e-6;
  std::string output = "rgb";  // rgb | depth | rgb+depth
  int fisher_width = 256;      // 0: the scene's width
  // Also the trace of the inverse of the full 3x3 mean block of the Fisher
  // information (a second Fisher pass), reported beside the baked diagonal.
  bool mean_block = false;
  // Also the control: the same bake over every training view, nothing
  // dropped, evaluated on the same Gaussians, views and pixel labels. What
  // changes between the two is the view set alone.
  bool control = true;

  // The evaluation renders (at the scene's width).
  double label_threshold = 0.5;
  // A view is evaluated when the region covers at least this fraction of its
  // pixels and the well-seen surfaces at least min_well_seen_fraction.
  double min_region_fraction = 0.02;
  double min_well_seen_fraction = 0.05;
  int num_threads = 0;  // 0: TBB's default

  // The map measured. Unset: the scene's clean cloud. Set: the Scaffold-GS
  // model it returns, called after step 2 with the scene and the baked views
  // (indices into scene.training_views), e.g. a map trained from the scene's
  // photos (ugs-uncertainty-evidence --model trained). The mapper cannot
  // train (the trainer builds on it), so the caller supplies the map.
  std::function<ScaffoldGsModel(const SynthScene& scene, const std::vector<int>& baked_views)> build_map;
  // With build_map: a neural Gaussian lies on the surface of the clean
  // Gaussian nearest its centre when that is within this distance (m), and
  // takes its class; farther (a floater) it is kOther.
  double surface_distance = 0.05;
  // With build_map: the Scaffold-GS bake's groups (ugs-map bake's default).
  std::vector<std::string> scaffold_parameter_groups = {"offset", "feature"};

  // Empty when valid; otherwise a sentence naming the field and value.
  std::string Validate() const;

  static SynthSceneOptions DefaultScene();
  static SceneRegion DefaultRegion();
  // The --small scene (6 cm spacing) at 320 x 240, the bake at 160 px.
  static UncertaintyEvidenceOptions Small();
};

// Per element of the map measured, for the labels and the figures.
enum class EvidenceClass : std::uint8_t {
  kRegion,        // inside the region, seen by 1..2 baked views
  kRegionOther,   // inside the region, seen by none or by more
  kWellSeen,      // outside, seen by >= well_seen_views baked views
  kOther,         // outside, fewer
};

struct EvidenceGrazingView {
  int index = 0;              // into scene.training_views
  double coverage = 0;        // fraction of the region's Gaussians it sees
  double angle_degrees = 0;   // mean angle between its rays and the surface
  double distance = 0;        // mean distance to the Gaussians it sees (m)
};

// One evaluation view's pixel figures.
struct EvidenceView {
  std::string set;  // "training" (dropped from the bake) or "query"
  int index = 0;
  std::size_t region_pixels = 0, well_seen_pixels = 0;
  // Pixels labelled region or well seen that also blend a Gaussian no baked
  // view sees (kLabelExcluded): left out of both.
  std::size_t excluded_pixels = 0;
  double region_depth = 0, well_seen_depth = 0;    // mean rendered depth (m)
  double region_paper = 0, well_seen_paper = 0;    // mean U, paper Eq. 7
  // Mean U by the released code's rule, a log: the difference of the two is
  // the log of the ratio of geometric means of its pre-log values.
  double region_released = 0, well_seen_released = 0;
  // With control: mean Eq. 7 U over the same pixels, u over every view.
  double control_region_paper = 0, control_well_seen_paper = 0;
  double PaperRatio() const { return region_paper / well_seen_paper; }
};

struct UncertaintyEvidence {
  SynthScene scene;
  std::vector<int> baked_views;    // indices into scene.training_views
  std::vector<int> dropped_views;  // saw the region, not baked
  std::vector<EvidenceGrazingView> grazing_views;
  std::vector<int> baked_view_counts;  // per clean Gaussian
  // options.build_map's model; unset: the map measured is scene.clean.
  std::optional<ScaffoldGsModel> built_map;
  // Per element of the map measured (a Gaussian of scene.clean, or a neural
  // Gaussian of built_map):
  std::vector<EvidenceClass> classes;
  // No baked view informs it (its u is 1 / lambda per parameter): clean
  // Gaussians no baked view sees; neural Gaussians whose offset has no
  // information.
  std::vector<std::uint8_t> uninformed;
  std::vector<float> uncertainty;      // the baked u
  std::vector<float> control_uncertainty;  // with control: over every training view
  // With built_map: its neural Gaussians of class kRegion and kWellSeen, and
  // those no baked view informs.
  std::size_t map_region_elements = 0, map_well_seen_elements = 0, map_uninformed_elements = 0;

  std::size_t region_gaussians = 0, region_seen_by_1_or_2 = 0;
  // Outside the region, among the Gaussians some training view sees: how many
  // at least well_seen_views baked views see, and all training views.
  std::size_t rest_seen = 0, rest_well_seen = 0, rest_well_seen_all_views = 0;

  // Per Gaussian: mean u over the kRegion and over the kWellSeen Gaussians.
  double region_u = 0, well_seen_u = 0;
  // With mean_block: mean trace((H_mean + lambda I)^-1) over the same sets.
  double region_block_u = 0, well_seen_block_u = 0;
  // With control: the same means with u baked over every training view.
  double control_region_u = 0, control_well_seen_u = 0;

  // Per pixel, pooled over the evaluation views.
  std::vector<EvidenceView> views;
  double region_paper = 0, well_seen_paper = 0;
  double region_released = 0, well_seen_released = 0;
  // With control: mean Eq. 7 U over the same pixels, u over every view.
  double control_region_paper = 0, control_well_seen_paper = 0;

  double scene_seconds = 0, map_seconds = 0, bake_seconds = 0, block_seconds = 0, render_seconds = 0;

  double GaussianRatio() const { return region_u / well_seen_u; }
  double PaperRatio() const { return region_paper / well_seen_paper; }
  double ControlGaussianRatio() const { return control_region_u / control_well_seen_u; }
  double ControlPaperRatio() const { return control_region_paper / control_well_seen_paper; }
  // exp(mean log-U over the region - over the well seen): the ratio of the
  // geometric means of the released rule's (E - min E + 1e-6) / N.
  double ReleasedGeometricRatio() const;
};

// Runs the experiment. progress(stage) is called with a short line before
// each stage. Throws std::invalid_argument on invalid options, and
// std::runtime_error when the region holds no Gaussian, no training view sees
// it at a grazing angle, or no view qualifies for the evaluation.
UncertaintyEvidence RunUncertaintyEvidence(const UncertaintyEvidenceOptions& options,
                                           const std::function<void(const std::string&)>& progress = {});

// Pixel labels: the composite of the region's (kRegion) or the well-seen
// Gaussians' indicator reaches label_threshold; kLabelExcluded where it does
// but a Gaussian no baked view sees also blends into the pixel (its
// u = 1 / lambda per parameter decides U there).
inline constexpr std::uint8_t kLabelNone = 0, kLabelRegion = 1, kLabelWellSeen = 2, kLabelExcluded = 3;

// A view rendered with U (both rules) and the pixel labels of the experiment;
// with control, U of the control bake (evidence.control_uncertainty).
struct EvidenceRender {
  RenderResult render;  // extra channels: u z, region, well seen, unseen indicators
  std::vector<float> paper, released;  // U per pixel
  // Per pixel, one of the kLabel values below.
  std::vector<std::uint8_t> label;
};
EvidenceRender RenderEvidenceView(const UncertaintyEvidence& evidence, const PosedImage& view,
                                  const UncertaintyEvidenceOptions& options, bool control = false);

// A few lines for people: the view set, the counts, the ratios, per view.
std::string DescribeUncertaintyEvidence(const UncertaintyEvidenceOptions& options,
                                        const UncertaintyEvidence& evidence);

}  // namespace ugs
