// `ugs-map train`: posed photos -> a Scaffold-GS map file, with held-out
// PSNR/SSIM (docs/training.md). Reads the cameras and photos, splits them,
// finds initial points (COLMAP points3D, SIFT triangulation, or random),
// trains, scores the train and held-out views, writes the map and a report.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "ugs/mapper/retrieval_bake.h"
#include "ugs/training/scaffold_init.h"
#include "ugs/training/gaussian_trainer.h"
#include "ugs/training/scaffold_trainer.h"
#include "ugs/training/training_photos.h"
#include "ugs/training/view_metrics.h"
#include "ugs/triangulation/triangulation.h"

namespace ugs {

struct TrainCommandOptions {
  std::string images_dir;    // --images: the camera file's image paths resolve against it
  std::string cameras_path;  // --cameras: transforms.json or a COLMAP model folder
  std::string output_path;   // --out MAP.vdb
  std::string model = "scaffold";  // scaffold | 3dgs
  std::string split_path;          // --split split.json
  int test_every = 0;              // --test-every K (0: no held-out images unless --split)
  std::string init = "auto";       // auto | points3d | triangulate | random
  std::string masks_dir;
  double downscale = 1;
  // --init triangulate on photos downscaled by this (0: downscale): more
  // resolution gives more points.
  double init_downscale = 0;
  std::string report_path;
  int random_points = 20000;  // --init random
  // > 0: every N iterations, the model to <out>.ckpt.vdb and the run's state
  // to <out>.ckpt.state (both replaced atomically).
  int checkpoint_every = 0;
  // A .ckpt.state file (its .ckpt.vdb beside it): continue that run. The
  // options must be the run's own (same photos, model, iterations, seed).
  std::string resume_path;
  bool progress_bar = true;   // a bar on a terminal, plain lines otherwise
  int threads = 0;
  std::uint64_t seed = 0;

  // Its config's voxel_size defaults to 0 here (automatic, from the points):
  // a user's scene has its own units.
  ScaffoldInitOptions scaffold_init = [] {
    ScaffoldInitOptions o;
    o.config.voxel_size = 0;
    return o;
  }();
  // Iterations, the time budget and coarse_until are read from here for both
  // models; the rest of it is Scaffold-GS's.
  ScaffoldTrainOptions train;
  GaussianTrainOptions gaussians;  // --model 3dgs
  TriangulationOptions triangulation;
  // The map's retrieval index (docs/retrieval.md): auto and photos index the
  // training photos as loaded (undistorted, downscaled), renders the trained
  // map at their poses, none builds none.
  RetrievalBakeOptions retrieval;

  // Empty when valid; else a sentence naming the option and value.
  std::string Validate() const;
};

struct TrainCommandReport {
  std::string model;  // scaffold | 3dgs
  std::size_t num_train = 0, num_test = 0;
  int width = 0, height = 0;  // of the first training photo
  std::string init_used;      // points3d | triangulate | random
  std::size_t num_initial_points = 0;
  TriangulationSummary triangulation;
  ScaffoldInitSummary scaffold_init;
  TrainSummary train;
  ViewMetrics train_metrics, test_metrics;
  double load_seconds = 0, init_seconds = 0, train_seconds = 0, evaluate_seconds = 0, write_seconds = 0,
         total_seconds = 0;
  std::string retrieval_source = "none";  // of the index written: photos | renders | none
  std::string retrieval_skipped;          // why auto built none
  double retrieval_seconds = 0;
};

// Runs the command; progress lines go to log. snapshot (optional) sees the
// model every snapshot_every_seconds of training (TrainCallbacks). Throws
// std::invalid_argument or FormatError naming the option or file on bad input.
TrainCommandReport RunTrainCommand(const TrainCommandOptions& options, std::ostream& log,
                                   const TrainSnapshotCallback& snapshot = {}, double snapshot_every_seconds = 60);

nlohmann::json TrainReportJson(const TrainCommandOptions& options, const TrainCommandReport& report);
std::string DescribeTrainReport(const TrainCommandReport& report);

}  // namespace ugs
