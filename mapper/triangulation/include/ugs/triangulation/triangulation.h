// Initial points for training a map from posed photos without COLMAP: SIFT
// features matched between covisible training photos (pairs chosen from the
// known poses), triangulated, filtered (reprojection error, triangulation
// angle, track length) and refined (Ceres, robust multi-view, poses fixed).
// docs/triangulation.md describes the method and its figures on real photos.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/image.h"
#include "ugs/formats/pose.h"

namespace ugs {

// One posed photo, already undistorted: camera has no distortion.
struct TriangulationView {
  const Image* image = nullptr;  // RGB or grey, [0, 1]
  const Image* mask = nullptr;   // optional, 1 channel, same size: 0 = ignore
  PinholeCamera camera;
  Rigid3d cam_from_world;
};

struct TriangulationOptions {
  // Pairs: each view is matched with this many covisible neighbours, chosen
  // from the poses (the nearest viewpoints whose baseline subtends at least
  // min_triangulation_angle_deg at the scene); pairs chosen twice count once.
  int neighbours = 3;
  int max_features = 8000;  // per photo, strongest SIFT responses
  bool root_sift = true;    // RootSIFT descriptors; false: plain SIFT
  // OpenCV's SIFT contrast threshold (OpenCV's default 0.04; photos of
  // real scenes give about twice the features at 0.01).
  double sift_contrast_threshold = 0.01;
  // Photos up to this width are detected with SIFT's doubled first octave
  // (4 times the work, more small-scale features); FeatureOptions.
  int sift_upsample_max_width = 640;
  double ratio_test = 0.8;  // Lowe's ratio, mutual nearest neighbours
  // Guided matching: only feature pairs within this distance of each other's
  // epipolar line (both directions, from the known relative pose) are
  // candidates; the ratio test and the mutual check are taken among them.
  double max_epipolar_error_px = 2.0;
  double max_reprojection_error_px = 2.0;
  double min_triangulation_angle_deg = 1.5;
  int min_track_length = 2;  // observations per point
  bool refine = true;        // Ceres multi-view refinement of the points (poses fixed, robust loss)
  int num_threads = 0;       // 0: TBB's default
  // Long tracks (more than 12 observations) try a seeded sample of their
  // observation pairs as initial points; shorter ones try every pair.
  std::uint64_t seed = 0;

  // Empty when valid; otherwise a sentence naming the field and value.
  std::string Validate() const;
};

// What happened, with the time per phase. Every track is counted once: kept
// (num_points) or under the filter that rejected it.
struct TriangulationSummary {
  std::size_t num_views = 0, num_pairs = 0, num_features = 0, num_matches = 0;
  // Matches left out of the tracks because they would have put two features
  // of one photo into a track (the more similar matches join first).
  std::size_t conflicting_matches = 0;
  std::size_t num_tracks = 0, num_points = 0;
  // rejected_track_length: fewer than min_track_length observations as
  // matched; rejected_angle: no pair of observations (or, once triangulated,
  // of inliers) whose rays subtend min_triangulation_angle_deg;
  // rejected_depth: no pair that triangulates in front of both cameras;
  // rejected_reprojection: fewer than min_track_length observations in front
  // of their camera within max_reprojection_error_px.
  std::size_t rejected_reprojection = 0, rejected_angle = 0, rejected_track_length = 0, rejected_depth = 0;
  std::size_t num_observations = 0;         // of the kept points (sum of track_length)
  double median_reprojection_error_px = 0;  // over those observations, after refinement
  std::vector<std::size_t> points_per_view;  // kept points each view observes
  // detect: SIFT; match: pair selection and guided matching; triangulate:
  // tracks, initial points and filters; refine: Ceres and the re-filter.
  double detect_seconds = 0, match_seconds = 0, triangulate_seconds = 0, refine_seconds = 0, total_seconds = 0;
};

struct TriangulatedPoints {
  std::vector<Eigen::Vector3d> points_in_world;
  std::vector<Eigen::Vector3f> rgb;      // 0..1, mean colour over the track
  std::vector<int> track_length;         // observations per point
};

// Throws std::invalid_argument on invalid options or views (naming the view
// index and field), or fewer than 2 views. Deterministic: the same output for
// any thread count.
TriangulatedPoints TriangulatePoints(const std::vector<TriangulationView>& views, const TriangulationOptions& options,
                                     TriangulationSummary* summary = nullptr);

}  // namespace ugs
