// TriangulatePoints: detect, choose pairs, match (guided by the poses), build
// tracks, triangulate and filter, refine, colour. Every parallel loop writes
// per-item slots that are reduced in a fixed order afterwards.
#include "ugs/triangulation/triangulation.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <stdexcept>

#include "guided_matching.h"
#include "options.h"
#include "pair_selection.h"
#include "track_triangulation.h"
#include "tracks.h"
#include "ugs/match/features.h"
#include "view_geometry.h"

namespace ugs {
namespace {

using namespace triangulation_internal;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Drops the features on masked pixels (mask 0 at the nearest pixel),
// keeping the order.
void ApplyMask(const Image& mask, Features* f) {
  std::size_t kept = 0;
  const int dim = f->descriptor_dim;
  for (std::size_t k = 0; k < f->size(); ++k) {
    const Eigen::Vector2f& p = f->keypoints[k];
    const int x = std::clamp(int(std::lround(p.x())), 0, mask.width - 1);
    const int y = std::clamp(int(std::lround(p.y())), 0, mask.height - 1);
    if (mask.at(x, y, 0) == 0) continue;
    f->keypoints[kept] = p;
    std::copy_n(f->float_descriptors.begin() + k * dim, dim, f->float_descriptors.begin() + kept * dim);
    ++kept;
  }
  f->keypoints.resize(kept);
  f->float_descriptors.resize(kept * dim);
}

// Bilinear colour at a pixel (clamped to the image), grey replicated.
Eigen::Vector3f SampleColour(const Image& image, const Eigen::Vector2d& pixel) {
  const double x = std::clamp(pixel.x(), 0.0, double(image.width - 1));
  const double y = std::clamp(pixel.y(), 0.0, double(image.height - 1));
  const int x0 = std::min(int(x), image.width - 1), y0 = std::min(int(y), image.height - 1);
  const int x1 = std::min(x0 + 1, image.width - 1), y1 = std::min(y0 + 1, image.height - 1);
  const float fx = float(x - x0), fy = float(y - y0);
  Eigen::Vector3f rgb;
  for (int c = 0; c < 3; ++c) {
    const int ch = image.channels == 3 ? c : 0;
    const float top = (1 - fx) * image.at(x0, y0, ch) + fx * image.at(x1, y0, ch);
    const float bottom = (1 - fx) * image.at(x0, y1, ch) + fx * image.at(x1, y1, ch);
    rgb[c] = (1 - fy) * top + fy * bottom;
  }
  return rgb;
}

TriangulatedPoints Run(const std::vector<TriangulationView>& views, const TriangulationOptions& options,
                       TriangulationSummary* summary) {
  const auto start = Clock::now();
  const int n = static_cast<int>(views.size());
  TriangulationSummary s;
  s.num_views = views.size();
  std::vector<ViewGeometry> geometry;
  geometry.reserve(n);
  for (const TriangulationView& v : views) geometry.emplace_back(v.camera, v.cam_from_world);

  // Detect.
  auto phase = Clock::now();
  FeatureOptions feature_options;
  feature_options.type = options.root_sift ? FeatureType::kRootSift : FeatureType::kSift;
  feature_options.max_features = options.max_features;
  feature_options.sift_contrast_threshold = options.sift_contrast_threshold;
  feature_options.sift_upsample_max_width = options.sift_upsample_max_width;
  std::vector<Features> features(n);
  tbb::parallel_for(0, n, [&](int i) {
    features[i] = DetectFeatures(*views[i].image, feature_options);
    if (views[i].mask != nullptr) ApplyMask(*views[i].mask, &features[i]);
  });
  std::vector<std::size_t> features_per_view(n);
  for (int i = 0; i < n; ++i) s.num_features += features_per_view[i] = features[i].size();
  s.detect_seconds = SecondsSince(phase);

  // Pairs and guided matching.
  phase = Clock::now();
  const std::vector<ViewPair> pairs = SelectPairs(geometry, options.neighbours, options.min_triangulation_angle_deg);
  s.num_pairs = pairs.size();
  std::vector<PairMatchList> matches(pairs.size());
  tbb::parallel_for(std::size_t{0}, pairs.size(), [&](std::size_t k) {
    const ViewPair& p = pairs[k];
    matches[k].view_a = p.a;
    matches[k].view_b = p.b;
    for (const GuidedMatch& m : MatchGuided(features[p.a], features[p.b], FundamentalMatrix(geometry[p.a], geometry[p.b]),
                                            options.max_epipolar_error_px, options.ratio_test)) {
      matches[k].matches.push_back({m.i, m.j, m.distance});
    }
  }, tbb::simple_partitioner());
  for (const PairMatchList& m : matches) s.num_matches += m.matches.size();
  s.match_seconds = SecondsSince(phase);

  // Tracks, initial points, filters.
  phase = Clock::now();
  const TrackSet tracks = BuildTracks(features_per_view, matches);
  s.conflicting_matches = tracks.num_conflicting;
  s.num_tracks = tracks.tracks.size();
  const std::size_t num_tracks = tracks.tracks.size();
  std::vector<std::vector<Observation>> observations(num_tracks);
  std::vector<TrackPoint> points(num_tracks);
  TrackFilter filter;
  filter.max_reprojection_error_px = options.max_reprojection_error_px;
  filter.min_triangulation_angle_deg = options.min_triangulation_angle_deg;
  filter.min_track_length = options.min_track_length;
  filter.seed = options.seed;
  tbb::parallel_for(std::size_t{0}, num_tracks, [&](std::size_t t) {
    std::vector<Observation>& obs = observations[t];
    for (const FeatureRef& f : tracks.tracks[t]) {
      obs.push_back({f.view, features[f.view].keypoints[f.index].cast<double>()});
    }
    points[t] = InitialTrackPoint(geometry, obs, filter, t);
  });
  s.triangulate_seconds = SecondsSince(phase);

  // Refinement.
  phase = Clock::now();
  if (options.refine) {
    tbb::parallel_for(std::size_t{0}, num_tracks, [&](std::size_t t) {
      if (points[t].status == TrackStatus::kKept) RefineTrackPoint(geometry, observations[t], filter, &points[t]);
    });
  }
  s.refine_seconds = SecondsSince(phase);

  // Gather, in track order.
  TriangulatedPoints out;
  std::vector<double> errors;
  s.points_per_view.assign(n, 0);
  for (std::size_t t = 0; t < num_tracks; ++t) {
    const TrackPoint& p = points[t];
    switch (p.status) {
      case TrackStatus::kKept: break;
      case TrackStatus::kTrackLength: ++s.rejected_track_length; continue;
      case TrackStatus::kDepth: ++s.rejected_depth; continue;
      case TrackStatus::kAngle: ++s.rejected_angle; continue;
      case TrackStatus::kReprojection: ++s.rejected_reprojection; continue;
    }
    Eigen::Vector3f rgb = Eigen::Vector3f::Zero();
    for (int k : p.inliers) {
      const Observation& o = observations[t][k];
      rgb += SampleColour(*views[o.view].image, o.pixel);
      ++s.points_per_view[o.view];
    }
    out.points_in_world.push_back(p.point);
    out.rgb.push_back((rgb / float(p.inliers.size())).cwiseMax(0.f).cwiseMin(1.f));
    out.track_length.push_back(static_cast<int>(p.inliers.size()));
    errors.insert(errors.end(), p.errors.begin(), p.errors.end());
  }
  s.num_points = out.points_in_world.size();
  s.num_observations = errors.size();
  if (!errors.empty()) {
    const std::size_t mid = errors.size() / 2;
    std::nth_element(errors.begin(), errors.begin() + mid, errors.end());
    s.median_reprojection_error_px = errors[mid];
  }
  s.total_seconds = SecondsSince(start);
  if (summary != nullptr) *summary = std::move(s);
  return out;
}

}  // namespace

TriangulatedPoints TriangulatePoints(const std::vector<TriangulationView>& views, const TriangulationOptions& options,
                                     TriangulationSummary* summary) {
  if (const std::string error = options.Validate(); !error.empty()) throw std::invalid_argument(error);
  CheckViews(views);
  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  TriangulatedPoints out;
  arena.execute([&] { out = Run(views, options, summary); });
  return out;
}

}  // namespace ugs
