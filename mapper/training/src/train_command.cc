// `ugs-map train` (train_command.h).
#include "ugs/training/train_command.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <ostream>
#include <stdexcept>
#include <variant>
#include <unistd.h>

#include "train_progress.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/error.h"
#include "ugs/formats/map_file.h"
#include "ugs/mapper/counter_random.h"
#include "ugs/mapper/import.h"
#include "ugs/retrieval/retrieval.h"
#include "ugs/training/gaussian_trainer.h"
#include "ugs/training/train_state.h"

namespace ugs {
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

// What the trainer leaves of a time budget for the final scoring and writing.
constexpr double kBudgetReserveSeconds = 5.0;
constexpr double kBudgetReserveFraction = 0.02;

void CheckWritable(const std::string& path, const char* option) {
  const fs::path parent = fs::absolute(path).parent_path();
  if (!fs::is_directory(parent))
    throw std::invalid_argument(std::string(option) + " " + path + ": folder " + parent.string() + " does not exist");
  const fs::path probe = parent / (".ugs-train-probe-" + std::to_string(::getpid()));
  std::ofstream test(probe);
  if (!test) throw std::invalid_argument(std::string(option) + " " + path + ": cannot write in " + parent.string());
  test.close();
  fs::remove(probe);
}

TrainTestSplit MakeSplit(const TrainCommandOptions& o, const CameraSet& cameras) {
  if (!o.split_path.empty()) return ReadSplitJson(o.split_path, cameras);
  return SplitEveryKth(cameras, o.test_every);
}

// Uniform in the ball of the cameras' extent around their mean centre.
std::vector<Eigen::Vector3d> RandomPoints(const std::vector<TrainingPhoto>& photos, int count, std::uint64_t seed) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const TrainingPhoto& p : photos) mean += CameraCentreInWorld(p.cam_from_world);
  mean /= double(photos.size());
  const double radius = std::max(CameraExtent(photos), 1e-6);
  const CounterRandom random = CounterRandom(seed).Key({0x4a4d});
  std::vector<Eigen::Vector3d> points;
  for (std::uint64_t draw = 0; points.size() < std::size_t(count); draw += 3) {
    const Eigen::Vector3d u(random.Uniform(draw, -1, 1), random.Uniform(draw + 1, -1, 1), random.Uniform(draw + 2, -1, 1));
    if (u.squaredNorm() <= 1.0) points.push_back(mean + radius * u);
  }
  return points;
}

struct InitialCloud {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3f> rgb;  // empty: unknown
};

InitialCloud InitialPoints(const TrainCommandOptions& o, const CameraSet& cameras,
                           const std::vector<TrainingPhoto>& training_photos, const std::vector<std::string>& names,
                           TrainCommandReport* report) {
  std::string init = o.init;
  if (init == "auto") init = cameras.points3D_in_world.empty() ? "triangulate" : "points3d";
  report->init_used = init;
  if (init == "points3d") {
    if (cameras.points3D_in_world.empty())
      throw std::invalid_argument("--init points3d: " + o.cameras_path + " has no points3D (a COLMAP model has)");
    return {cameras.points3D_in_world, cameras.points3D_rgb};
  }
  if (init == "random") return {RandomPoints(training_photos, o.random_points, o.seed), {}};
  std::vector<TrainingPhoto> finer;
  if (o.init_downscale > 0 && o.init_downscale != o.downscale) {
    TrainingPhotoOptions photo_options;
    photo_options.images_dir = o.images_dir;
    photo_options.downscale = o.init_downscale;
    photo_options.masks_dir = o.masks_dir;
    photo_options.num_threads = o.threads;
    finer = LoadTrainingPhotos(cameras, names, photo_options);
  }
  const std::vector<TrainingPhoto>& photos = finer.empty() ? training_photos : finer;
  std::vector<TriangulationView> views;
  for (const TrainingPhoto& p : photos)
    views.push_back({&p.rgb, nullptr, p.camera, p.cam_from_world});
  std::vector<Image> masks(photos.size());
  for (std::size_t v = 0; v < photos.size(); ++v) {
    if (photos[v].mask.empty()) continue;
    masks[v] = Image(photos[v].camera.width, photos[v].camera.height, 1);
    masks[v].data = photos[v].mask;
    views[v].mask = &masks[v];
  }
  TriangulationOptions options = o.triangulation;
  options.num_threads = o.threads;
  options.seed = o.seed;
  TriangulatedPoints points = TriangulatePoints(views, options, &report->triangulation);
  if (points.points_in_world.empty())
    throw std::runtime_error("--init triangulate: no points could be triangulated from the training photos "
                             "(too few covisible views or too little texture); try --init random");
  return {std::move(points.points_in_world), std::move(points.rgb)};
}

// <x>.ckpt.state -> <x>.ckpt.vdb
std::string CheckpointModelPath(const std::string& state_path) {
  const std::string suffix = ".state";
  if (state_path.size() > suffix.size() && state_path.compare(state_path.size() - suffix.size(), suffix.size(), suffix) == 0)
    return state_path.substr(0, state_path.size() - suffix.size()) + ".vdb";
  return state_path + ".vdb";
}

nlohmann::json MetricsJson(const ViewMetrics& m) {
  nlohmann::json views = nlohmann::json::array();
  for (const ViewMetric& v : m.views) views.push_back({{"name", v.name}, {"psnr", v.psnr}, {"ssim", v.ssim}});
  return {{"mean_psnr", m.mean_psnr}, {"mean_ssim", m.mean_ssim}, {"views", views}, {"seconds", m.seconds}};
}

}  // namespace

namespace {

// The training photos as loaded (undistorted, downscaled: the map's own
// view of them) or, asked for, renders of the trained map at their poses.
// Asked for by default (auto), an index the photos cannot give (too few
// features) is reported in *skipped, not a failed training.
RetrievalIndex TrainingRetrievalIndex(const SplatModel& model, const std::vector<TrainingPhoto>& photos,
                                      const RetrievalBakeOptions& options, std::string* skipped) {
  if (options.source == "none") return {};
  try {
    if (options.source == "renders") {
      std::vector<PosedImage> views;
      for (const TrainingPhoto& p : photos) views.push_back({p.name, "", p.camera, p.cam_from_world});
      return BuildMapRetrievalIndex(model, views, options);
    }
    std::vector<IndexedView> views;
    for (const TrainingPhoto& p : photos) views.push_back({p.name, p.camera, p.cam_from_world});
    return BuildRetrievalIndex(views, [&](std::size_t i) { return photos[i].rgb; }, "photos", options.vlad);
  } catch (const std::invalid_argument& e) {
    if (options.source != "auto") throw;
    *skipped = e.what();
    return {};
  }
}

}  // namespace

std::string TrainCommandOptions::Validate() const {
  if (images_dir.empty()) return "--images is required";
  if (cameras_path.empty()) return "--cameras is required";
  if (output_path.empty()) return "--out is required";
  if (model != "scaffold" && model != "3dgs") return "--model must be scaffold or 3dgs, got " + model;
  if (init != "auto" && init != "points3d" && init != "triangulate" && init != "random")
    return "--init must be auto, points3d, triangulate or random, got " + init;
  if (!split_path.empty() && test_every != 0) return "--split and --test-every are exclusive";
  if (test_every < 0 || test_every == 1) return "--test-every must be >= 2, got " + std::to_string(test_every);
  if (!std::isfinite(downscale) || downscale < 1) return "--downscale must be >= 1, got " + std::to_string(downscale);
  if (!std::isfinite(init_downscale) || (init_downscale != 0 && init_downscale < 1))
    return "--init-downscale must be 0 or >= 1, got " + std::to_string(init_downscale);
  if (random_points < 1) return "--random-points must be >= 1, got " + std::to_string(random_points);
  if (threads < 0) return "--threads must be >= 0, got " + std::to_string(threads);
  if (checkpoint_every < 0) return "--checkpoint-every must be >= 0, got " + std::to_string(checkpoint_every);
  if (!resume_path.empty() && !fs::is_regular_file(resume_path))
    return "--resume " + resume_path + ": no such file";
  if (std::string e = scaffold_init.Validate(); !e.empty()) return e;
  if (std::string e = train.Validate(); !e.empty()) return e;
  if (std::string e = gaussians.Validate(); !e.empty()) return e;
  if (std::string e = triangulation.Validate(); !e.empty()) return e;
  if (std::string e = retrieval.Validate(); !e.empty()) return e;
  return "";
}

TrainCommandReport RunTrainCommand(const TrainCommandOptions& o, std::ostream& log,
                                   const TrainSnapshotCallback& snapshot, double snapshot_every_seconds) {
  if (std::string error = o.Validate(); !error.empty()) throw std::invalid_argument(error);
  const auto start = Clock::now();
  CheckWritable(o.output_path, "--out");
  if (!o.report_path.empty()) CheckWritable(o.report_path, "--report");
  TrainCommandReport report;
  report.model = o.model;

  const CameraSet cameras = ReadCameraSet(o.cameras_path);
  const TrainTestSplit split = MakeSplit(o, cameras);
  TrainingPhotoOptions photo_options;
  photo_options.images_dir = o.images_dir;
  photo_options.downscale = o.downscale;
  photo_options.masks_dir = o.masks_dir;
  photo_options.num_threads = o.threads;
  const std::vector<TrainingPhoto> train = LoadTrainingPhotos(cameras, split.train, photo_options);
  const std::vector<TrainingPhoto> test = LoadTrainingPhotos(cameras, split.test, photo_options);
  report.num_train = train.size();
  report.num_test = test.size();
  report.width = train.front().camera.width;
  report.height = train.front().camera.height;
  report.load_seconds = SecondsSince(start);
  log << "train: " << train.size() << " training and " << test.size() << " held-out photos at " << report.width
      << "x" << report.height << " (" << report.load_seconds << " s)\n";

  const auto init_start = Clock::now();
  const bool scaffold = o.model == "scaffold";
  ScaffoldGsModel model;
  GaussianCloud cloud;
  TrainState resume;
  if (!o.resume_path.empty()) {
    resume = ReadTrainState(o.resume_path);
    if (resume.model != o.model)
      throw std::invalid_argument("--resume " + o.resume_path + ": written by --model " + resume.model +
                                  ", not --model " + o.model);
    const std::string model_path = CheckpointModelPath(o.resume_path);
    SplatModel saved = ReadMapFile(model_path).model;
    if (scaffold != std::holds_alternative<ScaffoldGsModel>(saved))
      throw FormatError(model_path, "model", "not the kind of map the training state belongs to");
    if (scaffold) model = std::get<ScaffoldGsModel>(std::move(saved));
    else cloud = std::get<GaussianCloud>(std::move(saved));
    report.init_used = "resume";
    log << "train: resuming " << o.resume_path << " at iteration " << resume.Ints("run.iteration", 1)[0] << "\n";
  }
  const InitialCloud initial =
      o.resume_path.empty() ? InitialPoints(o, cameras, train, split.train, &report) : InitialCloud{};
  report.num_initial_points = initial.points.size();
  if (!o.resume_path.empty()) {
    // the model comes from the checkpoint
  } else if (scaffold) {
    ScaffoldInitOptions init_options = o.scaffold_init;
    init_options.seed = o.seed;
    model = InitialScaffoldModel(initial.points, init_options, static_cast<int>(train.size()), &report.scaffold_init);
  } else {
    std::vector<Eigen::Vector3f> rgb = initial.rgb;
    if (rgb.size() != initial.points.size()) rgb.clear();
    cloud = InitialGaussians(initial.points, rgb, o.gaussians.sh_degree);
  }
  report.init_seconds = SecondsSince(init_start);
  log << "train: " << initial.points.size() << " initial points (" << report.init_used << ") -> "
      << (scaffold ? std::to_string(report.scaffold_init.num_anchors) + " anchors, voxel " +
                         std::to_string(report.scaffold_init.voxel_size)
                   : std::to_string(cloud.size()) + " Gaussians")
      << " (" << report.init_seconds << " s)\n";

  ScaffoldTrainOptions train_options = o.train;
  train_options.seed = o.seed;
  train_options.num_threads = o.threads;
  if (train_options.time_budget_seconds > 0) {  // the budget is the whole command's
    const double left = train_options.time_budget_seconds * (1.0 - kBudgetReserveFraction) - kBudgetReserveSeconds -
                        SecondsSince(start);
    if (left <= 1.0)
      throw std::invalid_argument("--time-budget " + std::to_string(o.train.time_budget_seconds) +
                                  " s is spent before training (loading and initialisation took " +
                                  std::to_string(SecondsSince(start)) + " s)");
    train_options.time_budget_seconds = left;
  }
  training_internal::ProgressPrinter printer(log, o.progress_bar, scaffold ? "anchors" : "gaussians");
  TrainCallbacks callbacks;
  callbacks.progress = [&](const TrainProgress& p) { printer.Print(p); };
  callbacks.snapshot = snapshot;
  callbacks.snapshot_every_seconds = snapshot_every_seconds;
  if (o.checkpoint_every > 0) {
    callbacks.checkpoint_every = o.checkpoint_every;
    callbacks.checkpoint = [&](const SplatModel& current, const TrainState& state) {
      UncertaintyMap checkpoint;
      checkpoint.model = current;
      checkpoint.provenance.source = o.images_dir;
      checkpoint.provenance.source_format = "ugs-map train checkpoint (" + o.model + ")";
      checkpoint.provenance.cameras = o.cameras_path;
      const std::string state_path = o.output_path + ".ckpt.state";
      StampAndWriteMapFile(CheckpointModelPath(state_path), "ugs-map train", &checkpoint);
      WriteTrainState(state_path, state);
    };
  }
  const TrainState* resume_from = o.resume_path.empty() ? nullptr : &resume;
  if (scaffold) {
    TrainScaffold(train, train_options, &model, &report.train, callbacks, resume_from);
  } else {
    GaussianTrainOptions gaussian_options = o.gaussians;
    gaussian_options.iterations = train_options.iterations;
    gaussian_options.time_budget_seconds = train_options.time_budget_seconds;
    gaussian_options.coarse_until = train_options.coarse_until;
    gaussian_options.seed = o.seed;
    gaussian_options.num_threads = o.threads;
    TrainGaussians(train, gaussian_options, &cloud, &report.train, callbacks, resume_from);
  }
  printer.Finish();
  report.train_seconds = report.train.seconds;

  const auto evaluate_start = Clock::now();
  const SplatModel trained = scaffold ? SplatModel(std::move(model)) : SplatModel(std::move(cloud));
  report.train_metrics = EvaluateViews(trained, train, o.train.near_plane);
  report.test_metrics = EvaluateViews(trained, test, o.train.near_plane);
  report.evaluate_seconds = SecondsSince(evaluate_start);

  const auto write_start = Clock::now();
  UncertaintyMap map;
  map.model = trained;
  map.provenance.source = o.images_dir;
  map.provenance.source_format = "ugs-map train (" + o.model + ")";
  map.provenance.cameras = o.cameras_path;
  map.provenance.num_views = static_cast<int>(train.size());
  const auto index_start = Clock::now();
  map.retrieval = TrainingRetrievalIndex(map.model, train, o.retrieval, &report.retrieval_skipped);
  report.retrieval_source = map.retrieval.empty() ? "none" : map.retrieval.source;
  report.retrieval_seconds = SecondsSince(index_start);
  StampAndWriteMapFile(o.output_path, "ugs-map train", &map);
  report.write_seconds = SecondsSince(write_start);
  report.total_seconds = SecondsSince(start);
  if (!o.report_path.empty()) {
    const std::string tmp = o.report_path + ".tmp";
    {
      std::ofstream out(tmp);
      out << TrainReportJson(o, report).dump(2) << "\n";
      if (!out) throw FormatError(o.report_path, "file", "cannot write the report");
    }
    fs::rename(tmp, o.report_path);
  }
  return report;
}

nlohmann::json TrainReportJson(const TrainCommandOptions& o, const TrainCommandReport& r) {
  const TrainSummary& t = r.train;
  const TriangulationSummary& tri = r.triangulation;
  nlohmann::json j;
  j["model"] = o.model;
  j["images"] = o.images_dir;
  j["cameras"] = o.cameras_path;
  j["out"] = o.output_path;
  j["seed"] = o.seed;
  j["threads"] = o.threads;
  j["downscale"] = o.downscale;
  j["resolution"] = {r.width, r.height};
  j["num_train"] = r.num_train;
  j["num_test"] = r.num_test;
  j["init"] = {{"method", r.init_used},
               {"points", r.num_initial_points},
               {"anchors", r.scaffold_init.num_anchors},
               {"voxel_size", r.scaffold_init.voxel_size},
               {"voxel_size_automatic", r.scaffold_init.voxel_size_automatic}};
  if (r.init_used == "triangulate")
    j["init"]["triangulation"] = {{"pairs", tri.num_pairs},
                                  {"features", tri.num_features},
                                  {"matches", tri.num_matches},
                                  {"tracks", tri.num_tracks},
                                  {"points", tri.num_points},
                                  {"median_reprojection_error_px", tri.median_reprojection_error_px},
                                  {"seconds", tri.total_seconds}};
  j["training"] = {{"iterations", t.iterations},
                   {"time_budget_seconds", o.train.time_budget_seconds},
                   {"initial_elements", t.initial_elements},
                   {"final_elements", t.final_elements},
                   {"grown_elements", t.grown_elements},
                   {"pruned_elements", t.pruned_elements},
                   {"adjusts", t.adjusts},
                   {"extent", t.extent},
                   {"first_loss", t.first_loss},
                   {"last_loss", t.last_loss},
                   {"iterations_per_second", t.seconds > 0 ? t.iterations / t.seconds : 0.0}};
  j["train_views"] = MetricsJson(r.train_metrics);
  j["test_views"] = MetricsJson(r.test_metrics);
  j["seconds"] = {{"load", r.load_seconds},         {"init", r.init_seconds},
                  {"train", r.train_seconds},       {"train_decode", t.decode_seconds},
                  {"train_render", t.render_seconds}, {"train_loss", t.loss_seconds},
                  {"train_backward", t.backward_seconds}, {"train_rasterizer_backward", t.rasterizer_backward_seconds}, {"train_adam", t.adam_seconds},
                  {"train_adjust", t.adjust_seconds}, {"evaluate", r.evaluate_seconds},
                  {"write", r.write_seconds},       {"retrieval", r.retrieval_seconds},
                  {"total", r.total_seconds}};
  j["retrieval"] = {{"source", r.retrieval_source},
                    {"skipped", r.retrieval_skipped.empty() ? nlohmann::json(nullptr) : nlohmann::json(r.retrieval_skipped)}};
  return j;
}

std::string DescribeTrainReport(const TrainCommandReport& r) {
  std::string out;
  char line[512];
  const auto table = [&](const char* title, const ViewMetrics& m) {
    std::snprintf(line, sizeof line, "%s views (%zu): mean PSNR %.2f dB, mean SSIM %.4f\n", title, m.views.size(),
                  m.mean_psnr, m.mean_ssim);
    out += line;
    for (const ViewMetric& v : m.views) {
      std::snprintf(line, sizeof line, "  %-32s PSNR %6.2f  SSIM %.4f\n", v.name.c_str(), v.psnr, v.ssim);
      out += line;
    }
  };
  table("held-out", r.test_metrics);
  table("training", r.train_metrics);
  const TrainSummary& t = r.train;
  std::snprintf(line, sizeof line,
                "training: %d iterations (%.2f it/s), %s %zu -> %zu (+%zu grown, -%zu pruned, %zu adjusts), "
                "loss %.4f -> %.4f\n",
                t.iterations, t.seconds > 0 ? t.iterations / t.seconds : 0.0,
                r.model == "3dgs" ? "Gaussians" : "anchors", t.initial_elements, t.final_elements,
                t.grown_elements, t.pruned_elements, t.adjusts, t.first_loss, t.last_loss);
  out += line;
  std::snprintf(line, sizeof line,
                "seconds: load %.1f, init %.1f (%s, %zu points), train %.1f (decode %.1f, render %.1f, loss %.1f, "
                "backward %.1f (rasterizer %.1f), adam %.1f, adjust %.1f), evaluate %.1f, write %.1f, total %.1f\n",
                r.load_seconds, r.init_seconds, r.init_used.c_str(), r.num_initial_points, r.train_seconds,
                t.decode_seconds, t.render_seconds, t.loss_seconds, t.backward_seconds, t.rasterizer_backward_seconds, t.adam_seconds,
                t.adjust_seconds, r.evaluate_seconds, r.write_seconds, r.total_seconds);
  out += line;
  if (r.retrieval_source == "none") {
    out += "retrieval index: none" + (r.retrieval_skipped.empty() ? "" : " (" + r.retrieval_skipped + ")") + "\n";
  } else {
    std::snprintf(line, sizeof line, "retrieval index: %zu views (%s) in %.1f s\n", r.num_train,
                  r.retrieval_source.c_str(), r.retrieval_seconds);
    out += line;
  }
  return out;
}

}  // namespace ugs
