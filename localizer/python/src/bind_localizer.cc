// LocalizeOptions, LocalizeResult and the Localizer. Refine and localize
// release the GIL: a Localizer serves several Python threads at once.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <memory>

#include "bindings.h"
#include "numpy_convert.h"
#include "ugs/localize/opencv_threads.h"
#include "ugs/localizer.h"
#include "ugs/match/features.h"

namespace ugs::python {
namespace {

// A string property over an enum field, through its Name / Parse pair.
template <typename Class, typename Enum>
void EnumProperty(py::class_<Class>& cls, const char* name, Enum Class::*field, const char* (*to_name)(Enum),
                  Enum (*parse)(const std::string&), const char* doc) {
  cls.def_property(
      name, [field, to_name](const Class& o) { return std::string(to_name(o.*field)); },
      [field, parse](Class& o, const std::string& text) { o.*field = parse(text); }, doc);
}

void BindOptions(py::module_& m) {
  py::class_<IterationOptions> iteration(m, "IterationOptions",
                                         "One iteration of the refinement: its working size and perturbation");
  iteration.def(py::init<>())
      .def_readwrite("width", &IterationOptions::width,
                     "Working size as a pixel count: that of a 4:3 image this wide (0: the query's own size)")
      .def_readwrite("num_particles", &IterationOptions::num_particles,
                     "Particles in this iteration (0: LocalizeOptions.num_particles)")
      .def_readwrite("translation_range", &IterationOptions::translation_range, "Perturbation, metres (map units)")
      .def_readwrite("rotation_range_deg", &IterationOptions::rotation_range_deg, "Perturbation, degrees");
  EnumProperty(iteration, "estimator", &IterationOptions::estimator, &PnpEstimatorName, &ParsePnpEstimator,
               "'opencv-epnp' or 'upnp'");
  py::class_<LiftingOptions> lifting(m, "LiftingOptions", "How matched render pixels are lifted to 3D");
  lifting.def(py::init<>())
      .def_readwrite("min_alpha", &LiftingOptions::min_alpha)
      .def_readwrite("border_margin", &LiftingOptions::border_margin)
      .def_readwrite("max_relative_depth_step", &LiftingOptions::max_relative_depth_step)
      .def_readwrite("max_depth_disagreement", &LiftingOptions::max_depth_disagreement,
                     "Expected and median depths differing by more than this fraction are not lifted (0: no gate)");
  EnumProperty(lifting, "depth", &LiftingOptions::depth, &LiftingDepthName, &ParseLiftingDepth,
               "'median' or 'expected'");
  py::class_<LocalizeOptions> options(
      m, "LocalizeOptions",
      "The refinement's settings (docs/localization.md). Start from a named configuration: "
      "LocalizeOptions.named('default'); the fields below are the ones ugs-loc's flags set");
  options.def(py::init([] { return NamedLocalizeConfig("default"); }), "The 'default' configuration")
      .def_static("named", &NamedLocalizeConfig, py::arg("name"), py::arg("iterations") = 0,
                  "A named configuration (ugs.config_names()); iterations: gscpr-iter's k")
      .def_readwrite("seed", &LocalizeOptions::seed, "Seed of every random choice")
      .def_readwrite("num_threads", &LocalizeOptions::num_threads, "0: all cores")
      .def_readwrite("num_particles", &LocalizeOptions::num_particles)
      .def_readwrite("photometric_fallback", &LocalizeOptions::photometric_fallback)
      .def_readwrite("verify_low_confidence", &LocalizeOptions::verify_low_confidence)
      .def_readwrite("retrieve_without_prior", &LocalizeOptions::retrieve_without_prior)
      .def_readwrite("retrieve_when_prior_fails", &LocalizeOptions::retrieve_when_prior_fails)
      .def_readwrite("retrieval_top_k", &LocalizeOptions::retrieval_top_k)
      .def_readwrite("keep_correspondences", &LocalizeOptions::keep_correspondences,
                     "Keep the final PnP's 2D-3D correspondences in the result")
      .def_readwrite("max_reprojection_error", &LocalizeOptions::max_reprojection_error)
      .def_readwrite("iterations", &LocalizeOptions::iterations,
                     "The iterations (a list of IterationOptions; assign the whole list)")
      .def_readwrite("lifting", &LocalizeOptions::lifting, "LiftingOptions (assign the whole object)")
      .def_readwrite("max_correspondences", &LocalizeOptions::max_correspondences)
      .def_readwrite("ok_min_inliers", &LocalizeOptions::ok_min_inliers)
      .def_readwrite("ok_max_centre_sigma", &LocalizeOptions::ok_max_centre_sigma)
      .def_readwrite("ok_max_rotation_sigma_deg", &LocalizeOptions::ok_max_rotation_sigma_deg)
      .def_readwrite("covariance_inflation", &LocalizeOptions::covariance_inflation,
                     "The reported covariance is the PnP's times covariance_inflation * exp(slope * (1 - zncc))")
      .def_readwrite("covariance_inflation_zncc_slope", &LocalizeOptions::covariance_inflation_zncc_slope,
                     "The slope of that factor in the ZNCC of the photo and the render at the pose")
      .def_property(
          "beta", [](const LocalizeOptions& o) { return o.upnp.beta; },
          [](LocalizeOptions& o, double beta) { o.upnp.beta = beta; },
          "The uncertainty-guided PnP's beta: weights exp(-beta Ubar)")
      .def("disable_uncertainty_weights", &DisableUncertaintyWeights, "Ablation: beta = 0, uniform weights")
      .def(
          "set_particles", [](LocalizeOptions& o, int count) { SetParticles(count, &o); }, py::arg("count"),
          "count particles in every iteration (each iteration's own count cleared), as ugs-loc --particles")
      .def("disable_monte_carlo", &DisableMonteCarloRefinement,
           "Ablation: one particle and one iteration (the configuration's last)")
      .def(
          "scale_distances_to_map_units",
          [](LocalizeOptions& o, double map_units_per_metre) { ScaleDistancesToMapUnits(map_units_per_metre, &o); },
          py::arg("map_units_per_metre"),
           "For a map in units other than metres (COLMAP's): the configuration's distances are metres")
      .def("validate", &LocalizeOptions::Validate, "Empty when valid, else a sentence naming the field and value");
  EnumProperty(options, "final_pose", &LocalizeOptions::final_pose, &FinalPoseName, &ParseFinalPose,
               "The final pose: 'best-particle' or 'weighted-mean'");
  EnumProperty(options, "uncertainty", &LocalizeOptions::uncertainty_composite, &UncertaintyCompositeName,
               &ParseUncertaintyComposite, "Uncertainty compositing: 'paper' (Eq. 7) or 'released'");
  EnumProperty(options, "appearance", &LocalizeOptions::appearance_use, &AppearanceUseName, &ParseAppearanceUse,
               "Exposure and white balance mapping: 'none', 'match', 'score' or 'both'");
  EnumProperty(options, "appearance_embedding", &LocalizeOptions::appearance_embedding, &AppearanceEmbeddingName,
               &ParseAppearanceEmbedding, "Scaffold-GS appearance embedding row: 'mean' or 'best-at-prior'");
  m.def("config_names", &LocalizeConfigNames, "The named configurations");
}

py::dict CorrespondenceArrays(const std::vector<ResultCorrespondence>& correspondences) {
  const py::ssize_t n = py::ssize_t(correspondences.size());
  py::array_t<double> points2D({n, py::ssize_t(2)}), points3D({n, py::ssize_t(3)});
  py::array_t<float> uncertainty(n);
  py::array_t<bool> inlier(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    const ResultCorrespondence& c = correspondences[std::size_t(i)];
    for (int k = 0; k < 2; ++k) points2D.mutable_at(i, k) = c.point2D[k];
    for (int k = 0; k < 3; ++k) points3D.mutable_at(i, k) = c.point3D_in_world[k];
    uncertainty.mutable_at(i) = float(c.uncertainty);
    inlier.mutable_at(i) = c.inlier;
  }
  py::dict out;
  out["points2D"] = points2D;
  out["points3D_in_world"] = points3D;
  out["uncertainty"] = uncertainty;
  out["inlier"] = inlier;
  return out;
}

void BindResult(py::module_& m) {
  py::class_<LocalizeResult>(m, "LocalizeResult", "What Localizer.refine / localize returned for one photo")
      .def_property_readonly("status", [](const LocalizeResult& r) { return std::string(QueryStatusName(r.status)); },
                             "ok, low_confidence or failed")
      .def_readonly("reason", &LocalizeResult::reason, "Why the status is not ok (empty when ok)")
      .def_readonly("cam_from_world", &LocalizeResult::cam_from_world, "The pose (the prior itself when failed)")
      .def_property_readonly("pose_source",
                             [](const LocalizeResult& r) { return std::string(PoseSourceName(r.pose_source)); },
                             "prior, pnp, photometric or retrieval")
      .def_readonly("num_inliers", &LocalizeResult::num_inliers)
      .def_readonly("score", &LocalizeResult::score)
      .def_readonly("render_zncc", &LocalizeResult::render_zncc,
                    "ZNCC of the photo and the render at the PnP pose (-2: none)")
      .def_property_readonly(
          "covariance",
          [](const LocalizeResult& r) {
            return r.covariance_valid ? std::optional<Eigen::Matrix<double, 6, 6>>(r.covariance) : std::nullopt;
          },
          "6x6: rotation [rad] as a left perturbation in the camera frame, camera centre [m] in the world; None "
          "without one")
      .def_readonly("prior_index", &LocalizeResult::prior_index, "The prior the pose descends from (-1: retrieval)")
      .def_readonly("retrieved_view", &LocalizeResult::retrieved_view_name,
                    "The retrieval index's view the pose descends from (empty: a prior)")
      .def_property_readonly(
          "stage_times",
          [](const LocalizeResult& r) { return StageTimesDict(r.stage_times); },
          "stage -> milliseconds")
      .def_property_readonly(
          "correspondences", [](const LocalizeResult& r) { return CorrespondenceArrays(r.correspondences); },
          "The final PnP's evidence (LocalizeOptions.keep_correspondences): points2D (N x 2, the undistorted "
          "query's pixels), points3D_in_world (N x 3), uncertainty (N), inlier (N)")
      .def(
          "to_query_result", [](const LocalizeResult& r, const std::string& name) { return ToQueryResult(name, r); },
          py::arg("name"), "The R.json entry under name")
      .def("__repr__", [](const LocalizeResult& r) {
        return "ugs.LocalizeResult(status='" + std::string(QueryStatusName(r.status)) +
               "', num_inliers=" + std::to_string(r.num_inliers) + ")";
      });
}

// The feature matcher; max_features 0 and the other defaults are
// FeatureOptions' and MatchOptions' own.
std::shared_ptr<const Matcher> FeatureMatcher(const std::string& feature, int max_features,
                                              int sift_upsample_max_width, double ratio) {
  FeatureOptions features;
  features.type = ParseFeatureType(feature);
  features.max_features = max_features;
  features.sift_upsample_max_width = sift_upsample_max_width;
  MatchOptions matching;
  matching.ratio = ratio;
  return std::shared_ptr<const Matcher>(MakeFeatureMatcher(features, matching));
}

void BindLocalizerClass(py::module_& m) {
  py::class_<Localizer, std::shared_ptr<Localizer>>(
      m, "Localizer",
      "Refines pose priors of photos against one map; build once per map, then refine from any number of threads")
      .def(py::init([](const std::string& path, const std::string& feature, int max_features,
                       int sift_upsample_max_width, double ratio) {
             auto matcher = FeatureMatcher(feature, max_features, sift_upsample_max_width, ratio);
             py::gil_scoped_release released;
             return std::make_shared<Localizer>(Localizer::FromFile(path, matcher));
           }),
           py::arg("path"), py::arg("feature") = "rootsift", py::arg("max_features") = 0,
           py::arg("sift_upsample_max_width") = FeatureOptions{}.sift_upsample_max_width,
           py::arg("ratio") = MatchOptions{}.ratio,
           "A map file, a splat file or a Scaffold-GS folder; feature: rootsift, sift, orb or akaze; max_features "
           "(0: by image size), sift_upsample_max_width (SIFT's doubled octave below this width) and ratio (Lowe's "
           "test) as docs/matching.md")
      .def(py::init([](const UncertaintyMap& map, const std::string& feature, int max_features,
                       int sift_upsample_max_width, double ratio) {
             auto matcher = FeatureMatcher(feature, max_features, sift_upsample_max_width, ratio);
             py::gil_scoped_release released;
             return std::make_shared<Localizer>(UncertaintyMap(map), matcher);
           }),
           py::arg("map"), py::arg("feature") = "rootsift", py::arg("max_features") = 0,
           py::arg("sift_upsample_max_width") = FeatureOptions{}.sift_upsample_max_width,
           py::arg("ratio") = MatchOptions{}.ratio, "From a ugs.Map (copied)")
      .def(
          "refine",
          [](const Localizer& localizer, const py::array& image, const PinholeCamera& camera,
             const std::vector<Rigid3d>& priors, const LocalizeOptions& options) {
            const Image converted = ImageFromArray(image);
            py::gil_scoped_release released;
            return localizer.Refine(converted, camera, priors, options);
          },
          py::arg("image"), py::arg("camera"), py::arg("priors"), py::arg("options") = NamedLocalizeConfig("default"),
          "Refines priors (cam_from_world, may be empty: the map's retrieval index) of a photo (H x W x 3 uint8, or "
          "float in [0, 1]) taken by camera (distortion allowed). Never raises for bad data: the result says failed "
          "and why. ValueError for invalid options.")
      .def(
          "localize",
          [](const Localizer& localizer, const Query& query, const LocalizeOptions& options) {
            py::gil_scoped_release released;
            return LocalizeQuery(localizer, query, options);
          },
          py::arg("query"), py::arg("options") = NamedLocalizeConfig("default"),
          "One query of a Q.json: reads its photo and refines its priors, as ugs-loc does")
      .def_property_readonly("has_uncertainty", &Localizer::has_uncertainty)
      .def_property_readonly("description", [](const Localizer& l) { return DescribeSplatModel(l.model()); });
  m.def("route_opencv_threads_to_caller_arena", &RouteOpenCvThreadsToCallerArena,
        "Process-wide: OpenCV's parallel loops join the Localizer's thread arena, so LocalizeOptions.num_threads "
        "bounds them too (ugs-loc does this at start; results do not depend on it)");
}

}  // namespace

void BindLocalizer(py::module_& m) {
  BindOptions(m);
  BindResult(m);
  BindLocalizerClass(m);
}

}  // namespace ugs::python
