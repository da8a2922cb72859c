// ugs-make-queries: a Q.json for a posed image set (the built-in scene's query
// views, or any transforms.json / COLMAP model), its poses as ground truth and
// priors drawn from a real prior error distribution; --stats prints those
// distributions (docs/queries.md).
#include <CLI/CLI.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <iostream>
#include <string>

#include "bench_util.h"
#include "ugs/query_sets/exposure.h"
#include "ugs/query_sets/prior_catalog.h"
#include "ugs/query_sets/query_builder.h"
#include "ugs/query_sets/scene_scale.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/image.h"
#include "ugs/formats/queries.h"
#include "ugs/formats/split.h"

namespace {

namespace fs = std::filesystem;

// --data may name the shared data folder or its priors/ folder.
std::string PriorsDir(const std::string& data_dir) {
  const fs::path data = fs::path(data_dir).lexically_normal();
  if (fs::is_directory(data / "gscpr_coarse_poses")) return data.string();
  return (data / "priors").string();
}

std::string Format(const char* format, double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, value);
  return buffer;
}

std::string StatsRow(const std::string& estimator, const std::string& dataset, const std::string& scene,
                     const ugs::PriorErrorDistribution& d, const std::string& check) {
  const ugs::ErrorStats s = d.Stats();
  return "| " + estimator + " | " + dataset + " | " + scene + " | " + ugs::ErrorReferenceName(d.reference) + " | " +
         std::to_string(s.count) + " | " + Format("%.1f", 100 * s.median_translation_m) + " | " +
         Format("%.1f", 100 * s.p90_translation_m) + " | " + Format("%.2f", s.max_translation_m) + " | " +
         Format("%.2f", s.median_rotation_deg) + " | " + Format("%.2f", s.p90_rotation_deg) + " | " +
         Format("%.1f", s.max_rotation_deg) + " | " + check + " |\n";
}

// Every estimator x dataset x scene, then each estimator x dataset over all
// its scenes.
int PrintStats(const std::string& priors_dir) {
  const std::vector<ugs::PriorSource> sources = ugs::ListPriorSources(priors_dir);
  if (sources.empty()) {
    std::cerr << "ugs-make-queries: no prior files under " << priors_dir << "/gscpr_coarse_poses\n";
    return 1;
  }
  std::cout << "Prior errors under " << priors_dir << " (t: camera-centre distance, r: rotation angle; "
            << "check: max |computed - file's own column| over the joined images)\n\n"
            << "| estimator | dataset | scene | reference | n | median t (cm) | p90 t (cm) | max t (m) | "
               "median r (deg) | p90 r (deg) | max r (deg) | check (mm / deg) |\n"
            << "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < sources.size(); ++i) {
    const ugs::PriorSource& source = sources[i];
    const ugs::PriorErrorDistribution d = ugs::LoadPriorErrors(priors_dir, source);
    std::string check = "-";
    if (!source.truth_path.empty()) {
      const std::vector<ugs::PoseLine> priors = ugs::ReadPoseLines(source.prior_path);
      if (!priors.empty() && priors.front().extra.size() >= 2) {
        const ugs::ErrorColumnCheck c = ugs::CheckErrorColumns(priors, ugs::ReadPoseLines(source.truth_path));
        check = Format("%.3f", 1000 * c.max_translation_diff_m) + " / " + Format("%.4f", c.max_rotation_diff_deg);
      }
    }
    std::cout << StatsRow(source.estimator, source.dataset, source.scene, d, check);
    const bool last_of_group = i + 1 == sources.size() || sources[i + 1].estimator != source.estimator ||
                               sources[i + 1].dataset != source.dataset;
    if (last_of_group) {
      const ugs::PriorErrorDistribution all =
          ugs::LoadPriorErrorDistribution(priors_dir, source.estimator + "/" + source.dataset);
      std::cout << StatsRow("**" + source.estimator + "**", "**" + source.dataset + "**", "**all**", all, "");
    }
  }
  return 0;
}

void PrintDistribution(const std::string& title, const ugs::ErrorStats& s) {
  std::printf("%s: n %zu; translation median %.1f cm, p90 %.1f cm, max %.2f m; rotation median %.2f deg, p90 %.2f "
              "deg, max %.1f deg\n",
              title.c_str(), s.count, 100 * s.median_translation_m, 100 * s.p90_translation_m, s.max_translation_m,
              s.median_rotation_deg, s.p90_rotation_deg, s.max_rotation_deg);
}

// Each query's photo undistorted by OpenCV (cv::undistort with the camera's
// own coefficients (k1 k2 p1 p2 k3 k4 k5 k6, or cv::fisheye::undistortImage
// with k1..k4 for a fisheye camera) and intrinsics: an implementation independent of the
// localizer's), written as DIR/<stem>.png; the queries then name those, with
// the camera's distortion removed. What a user who undistorts beforehand
// hands the localizer.
void UndistortQueries(const std::string& folder, ugs::QuerySet* set) {
  fs::create_directories(folder);
  for (ugs::Query& query : set->queries) {
    const ugs::PinholeCamera& c = query.camera;
    if (c.distortion.IsZero()) continue;
    const cv::Mat photo = cv::imread(query.image_path, cv::IMREAD_UNCHANGED);
    if (photo.empty()) throw std::invalid_argument(query.image_path + ": --undistort-to cannot read the photo");
    const cv::Matx33d k(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
    const ugs::Distortion& d = c.distortion;
    cv::Mat undistorted;
    if (d.IsFisheye()) {
      cv::fisheye::undistortImage(photo, undistorted, k, cv::Vec4d(d.k1, d.k2, d.k3, d.k4), k);
    } else {
      cv::undistort(photo, undistorted, k, cv::Vec<double, 8>(d.k1, d.k2, d.p1, d.p2, d.k3, d.k4, d.k5, d.k6));
    }
    const std::string path = (fs::path(folder) / (fs::path(query.image_path).stem().string() + ".png")).string();
    if (!cv::imwrite(path, undistorted)) throw std::invalid_argument(path + ": cannot be written");
    query.image_path = fs::absolute(path).lexically_normal().string();
    query.camera = c.WithoutDistortion();
  }
}

// Each query's photo re-exposed (a robustness experiment: the photo taken
// at another exposure and white balance than the training photos), written
// as DIR/<stem>.png; the queries then name those (the camera is unchanged).
void ReexposeQueries(const std::string& folder, const ugs::Exposure& exposure, ugs::QuerySet* set) {
  fs::create_directories(folder);
  for (ugs::Query& query : set->queries) {
    ugs::Image photo = ugs::ReadImage(query.image_path);
    ugs::ApplyExposure(exposure, &photo);
    const std::string path = (fs::path(folder) / (fs::path(query.image_path).stem().string() + ".png")).string();
    ugs::WritePng(path, photo);
    query.image_path = fs::absolute(path).lexically_normal().string();
  }
}

// At most max images (0: all), evenly spaced over the list, first and last
// included: a dozen training photos for the self-consistency check.
std::vector<ugs::PosedImage> EvenlySpaced(const std::vector<ugs::PosedImage>& images, std::size_t max) {
  if (max == 0 || images.size() <= max) return images;
  std::vector<ugs::PosedImage> picked;
  for (std::size_t i = 0; i < max; ++i)
    picked.push_back(images[max == 1 ? 0 : (i * (images.size() - 1) + (max - 1) / 2) / (max - 1)]);
  return picked;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ugs-make-queries: Q.json with ground truth and priors drawn from real prior errors (docs/queries.md)"};
  std::string scene_dir, cameras_path, spec, out_path, data_dir = ugs::tools::SharedDataDir();
  ugs::MakeQueriesOptions options;
  bool stats = false;
  auto* scene = app.add_option("--scene", scene_dir, "a scene written by `ugs-map synth --out DIR` (its query views)");
  auto* cameras = app.add_option("--cameras", cameras_path, "any posed set as ground truth: transforms.json or COLMAP");
  scene->excludes(cameras);
  app.add_option("--errors-from", spec, "ESTIMATOR/DATASET[/SCENE], e.g. dfnet/7Scenes_pgt or dfnet/Cambridge; synthetic (no data needed); or "
                 "exact (the priors are the ground truth: the self-consistency check)");
  app.add_option("--data", data_dir, "the shared data folder (or its priors/ folder)")->capture_default_str();
  app.add_option("--scale", options.draw.translation_scale, "scale of the prior's translation error")->capture_default_str();
  app.add_option("--priors-per-query", options.priors_per_query, "priors drawn per query")->capture_default_str();
  app.add_option("--seed", options.draw.seed, "seed of the draws")->capture_default_str();
  app.add_option("--source", options.source, "PosePrior source label (default drawn:<ESTIMATOR/DATASET[/SCENE]>)");
  app.add_option("--out", out_path, "the Q.json to write");
  std::string split_path, split_list = "test";
  bool scale_to_scene = false;
  std::string undistort_to;
  app.add_option("--undistort-to", undistort_to,
                 "write each query's photo undistorted by OpenCV into this folder (PNG) and name those in the "
                 "Q.json, without distortion");
  std::string reexpose_to, exposure_text;
  app.add_option("--reexpose-to", reexpose_to,
                 "write each query's photo re-exposed by --exposure into this folder (PNG) and name those in the "
                 "Q.json: the photos as if taken at another exposure and white balance");
  app.add_option("--exposure", exposure_text,
                 "with --reexpose-to: GR,GG,GB,OR,OG,OB,GAMMA: out = gain * in^gamma + offset per channel, on [0, 1]");
  app.add_option("--split", split_path, "with --cameras: split.json ({\"train\": [...], \"test\": [...]}); queries "
                                        "for one of its lists only");
  app.add_option("--split-list", split_list, "which list of --split: test or train")
      ->check(CLI::IsMember({"test", "train"}))
      ->capture_default_str();
  app.add_flag("--scale-to-scene", scale_to_scene,
               "scale the translation errors so that, relative to the camera-to-object distance, they are as large "
               "as in the prior dataset (replaces --scale; docs/queries.md)");
  double scene_distance_m = 0;
  app.add_option("--scene-distance", scene_distance_m,
                 "scale the translation errors so that the scene's median camera-to-object distance stands for this "
                 "many metres: translation x (distance in scene units / this); the same number of scene units per "
                 "metre then goes to ugs-loc and its eval (replaces --scale and --scale-to-scene; docs/queries.md)");
  std::size_t max_queries = 0;
  app.add_option("--max-queries", max_queries,
                 "at most this many queries, evenly spaced over the images in their order (0: all)")
      ->capture_default_str();
  bool no_priors = false;
  app.add_flag("--no-priors", no_priors,
               "queries without any prior (ugs-loc then starts from the map's retrieval index); --errors-from is "
               "then not needed");
  app.add_flag("--stats", stats, "print median / p90 / max of every estimator x dataset x scene and exit");
  CLI11_PARSE(app, argc, argv);

  try {
    const std::string priors_dir = PriorsDir(data_dir);
    if (stats) return PrintStats(priors_dir);
    if (scene_dir.empty() == cameras_path.empty()) throw std::invalid_argument("give one of --scene or --cameras");
    if (no_priors && spec.empty()) spec = ugs::kExactPriorSpec;
    if (spec.empty()) throw std::invalid_argument("--errors-from is required (or --no-priors)");
    if (out_path.empty()) throw std::invalid_argument("--out is required");
    if (const std::string problem = options.Validate(); !problem.empty()) throw std::invalid_argument(problem);

    if (!split_path.empty() && cameras_path.empty()) throw std::invalid_argument("--split goes with --cameras");
    if (scene_distance_m != 0 && !(scene_distance_m > 0 && std::isfinite(scene_distance_m)))
      throw std::invalid_argument("--scene-distance must be a positive number of metres, got " +
                                  std::to_string(scene_distance_m));
    if (scene_distance_m > 0 && scale_to_scene)
      throw std::invalid_argument("--scene-distance and --scale-to-scene are two ways to scale: give one");
    if (reexpose_to.empty() != exposure_text.empty())
      throw std::invalid_argument("--reexpose-to and --exposure go together");
    if (!exposure_text.empty()) ugs::ParseExposure(exposure_text);  // a bad value fails before any drawing
    std::vector<ugs::PosedImage> images;
    std::vector<ugs::Rigid3d> scene_cameras;  // the whole capture, for --scale-to-scene
    if (scene_dir.empty()) {
      const ugs::CameraSet cameras = ugs::ReadCameraSet(cameras_path);
      for (const ugs::PosedImage& image : cameras.images) scene_cameras.push_back(image.cam_from_world);
      images = cameras.images;
      if (!split_path.empty()) {
        const ugs::TrainTestSplit split = ugs::ReadSplitJson(split_path, cameras);
        images = ugs::SubsetOf(cameras, split_list == "test" ? split.test : split.train).images;
        if (images.empty()) throw std::invalid_argument(split_path + ": its \"" + split_list + "\" list is empty");
      }
    } else {
      images = ugs::ReadSynthSceneQueries(scene_dir);
      for (const ugs::PosedImage& image : images) scene_cameras.push_back(image.cam_from_world);
    }
    images = EvenlySpaced(images, max_queries);
    // "synthetic": no data needed (the README's demo on a fresh machine);
    // "exact": the priors are the truth (the self-consistency check).
    const ugs::PriorErrorDistribution errors =
        spec == ugs::kSyntheticPriorSpec ? ugs::SyntheticPriorErrors(0.03, 1.0, 1000, options.draw.seed)
        : spec == ugs::kExactPriorSpec   ? ugs::ExactPriorErrors()
                                         : ugs::LoadPriorErrorDistribution(priors_dir, spec);
    std::printf("errors from %s (%s; %s)\n", errors.Label().c_str(), ugs::ErrorReferenceName(errors.reference),
                errors.reference_note.c_str());
    PrintDistribution("  distribution", errors.Stats());
    if (scale_to_scene) {
      const ugs::PriorScaleToScene scale = ugs::ScalePriorsToScene(errors, scene_cameras);
      options.draw.translation_scale = scale.scale;
      std::printf("  scale to scene: camera-to-object distance %.3f units (median over %zu cameras); the dataset's "
                  "median error is %.2f %% of its scene's distance (%.1f cm; per scene:",
                  scale.scene_distance, scene_cameras.size(), 100 * scale.dataset_relative_error,
                  100 * scale.dataset_median_error_m);
      for (const auto& d : scale.dataset_distances) std::printf(" %s %.2f m", d.scene.c_str(), d.distance_m);
      std::printf("): translation x %.4g\n", scale.scale);
    }
    if (scene_distance_m > 0) {
      const ugs::CameraToObject object = ugs::EstimateCameraToObject(scene_cameras);
      options.draw.translation_scale = object.median_distance / scene_distance_m;
      std::printf("  scene distance: camera-to-object distance %.3f units (median over %zu cameras) stands for %.3g m: "
                  "translation x %.4g\n",
                  object.median_distance, object.cameras, scene_distance_m, options.draw.translation_scale);
    }
    ugs::MakeQueriesSummary summary;
    ugs::QuerySet set = ugs::MakeQueriesWithDrawnPriors(images, errors, options, &summary);
    if (no_priors) {
      for (ugs::Query& query : set.queries) query.priors.clear();
      summary.priors = 0;
      summary.drawn_errors.clear();
    }
    if (!undistort_to.empty()) UndistortQueries(undistort_to, &set);
    if (!reexpose_to.empty()) ReexposeQueries(reexpose_to, ugs::ParseExposure(exposure_text), &set);
    ugs::WriteQueries(out_path, set);
    if (!no_priors)
      PrintDistribution("  drawn (x" + Format("%g", options.draw.translation_scale) + " translation)",
                        ugs::ComputeErrorStats(summary.drawn_errors));
    std::printf("wrote %s: %zu queries, %zu priors (seed %llu)\n", out_path.c_str(), summary.queries, summary.priors,
                static_cast<unsigned long long>(options.draw.seed));
    return 0;
  } catch (const std::exception& e) {
    std::string message = e.what();
    for (char& c : message)
      if (c == '\n') c = ' ';
    std::cerr << "ugs-make-queries: " << message << "\n";
    return 1;
  }
}
