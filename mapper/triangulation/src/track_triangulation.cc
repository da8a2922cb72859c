// Track -> point: a deterministic consensus over pairs of observations gives
// the initial point and its inliers (a wrong match inside a long track does
// not pull the point), the multi-view DLT over the inliers the estimate, and
// the filters decide whether it is kept.
#include "track_triangulation.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "point_refinement.h"

namespace ugs::triangulation_internal {
namespace {

constexpr int kAllPairsUpTo = 12;   // observations; longer tracks sample pairs
constexpr int kSampledPairs = 66;   // = 12 * 11 / 2
constexpr double kInf = std::numeric_limits<double>::infinity();

// Reprojection error in pixels; +inf behind the camera.
double ReprojectionError(const ViewGeometry& view, const Eigen::Vector2d& pixel, const Eigen::Vector3d& x) {
  const Eigen::Vector3d x_cam = view.ToCamera(x);
  if (!(x_cam.z() > 0)) return kInf;
  return (view.Project(x_cam) - pixel).norm();
}

Eigen::Vector3d DltOf(const std::vector<ViewGeometry>& views, const std::vector<Observation>& obs,
                      const std::vector<int>& which) {
  std::vector<const ViewGeometry*> vs;
  std::vector<Eigen::Vector2d> normalised;
  for (int k : which) {
    vs.push_back(&views[obs[k].view]);
    normalised.push_back(views[obs[k].view].Normalise(obs[k].pixel));
  }
  return TriangulateDlt(vs, normalised);
}

// Inliers of x over all observations, and the filters.
void Evaluate(const std::vector<ViewGeometry>& views, const std::vector<Observation>& obs, const TrackFilter& filter,
              const Eigen::Vector3d& x, TrackPoint* p) {
  p->point = x;
  p->inliers.clear();
  p->errors.clear();
  p->max_angle_deg = 0;
  for (int k = 0; k < int(obs.size()); ++k) {
    const double e = ReprojectionError(views[obs[k].view], obs[k].pixel, x);
    if (e <= filter.max_reprojection_error_px) {
      p->inliers.push_back(k);
      p->errors.push_back(e);
    }
  }
  if (int(p->inliers.size()) < filter.min_track_length || p->inliers.size() < 2) {
    p->status = TrackStatus::kReprojection;
    return;
  }
  for (std::size_t s = 0; s < p->inliers.size(); ++s) {
    const Eigen::Vector3d ds = views[obs[p->inliers[s]].view].centre - x;
    for (std::size_t r = s + 1; r < p->inliers.size(); ++r) {
      p->max_angle_deg = std::max(p->max_angle_deg, AngleBetweenDeg(ds, views[obs[p->inliers[r]].view].centre - x));
    }
  }
  p->status = p->max_angle_deg >= filter.min_triangulation_angle_deg ? TrackStatus::kKept : TrackStatus::kAngle;
}

}  // namespace

Eigen::Vector3d TriangulateDlt(const std::vector<const ViewGeometry*>& views,
                               const std::vector<Eigen::Vector2d>& normalised) {
  // In a frame centred on the first camera, for conditioning.
  const Eigen::Vector3d origin = views[0]->centre;
  Eigen::Matrix4d AtA = Eigen::Matrix4d::Zero();
  for (std::size_t k = 0; k < views.size(); ++k) {
    Eigen::Matrix<double, 3, 4> P;
    P.leftCols<3>() = views[k]->R;
    P.col(3) = views[k]->t + views[k]->R * origin;
    const Eigen::Matrix<double, 1, 4> r0 = normalised[k].x() * P.row(2) - P.row(0);
    const Eigen::Matrix<double, 1, 4> r1 = normalised[k].y() * P.row(2) - P.row(1);
    AtA += r0.transpose() * r0 + r1.transpose() * r1;
  }
  // The inhomogeneous solution (w = 1) of the normal equations: points at
  // infinity are ill-conditioned here, and the angle filter rejects them.
  const Eigen::Vector3d x = AtA.topLeftCorner<3, 3>().ldlt().solve(-AtA.topRightCorner<3, 1>());
  return origin + x;
}

TrackPoint InitialTrackPoint(const std::vector<ViewGeometry>& views, const std::vector<Observation>& obs,
                             const TrackFilter& filter, std::uint64_t track_id) {
  TrackPoint result;
  const int n = static_cast<int>(obs.size());
  if (n < filter.min_track_length || n < 2) {
    result.status = TrackStatus::kTrackLength;
    return result;
  }
  std::vector<Eigen::Vector3d> rays(n);
  for (int k = 0; k < n; ++k) rays[k] = views[obs[k].view].Ray(obs[k].pixel);

  std::vector<std::pair<int, int>> hypotheses;
  if (n <= kAllPairsUpTo) {
    for (int p = 0; p < n; ++p) {
      for (int q = p + 1; q < n; ++q) hypotheses.emplace_back(p, q);
    }
  } else {
    const std::uint64_t key = MixBits(filter.seed ^ MixBits(track_id));
    for (int s = 0; s < kSampledPairs; ++s) {
      const std::uint64_t bits = MixBits(key + 0x632be59bd9b4e019ull * (s + 1));
      const int p = static_cast<int>((bits & 0xffffffffu) % n);
      int q = static_cast<int>((bits >> 32) % (n - 1));
      if (q >= p) ++q;
      hypotheses.emplace_back(std::min(p, q), std::max(p, q));
    }
  }

  const double thr = filter.max_reprojection_error_px;
  const double min_angle = std::max(filter.min_triangulation_angle_deg, 1e-6);
  bool any_angle = false, any_front = false;
  int best_count = -1;
  double best_cost = kInf;
  Eigen::Vector3d best_x = Eigen::Vector3d::Zero();
  for (const auto& [p, q] : hypotheses) {
    if (AngleBetweenDeg(rays[p], rays[q]) < min_angle) continue;
    any_angle = true;
    const Eigen::Vector3d x = DltOf(views, obs, {p, q});
    if (!x.allFinite() || !(views[obs[p].view].ToCamera(x).z() > 0) || !(views[obs[q].view].ToCamera(x).z() > 0)) {
      continue;
    }
    any_front = true;
    int count = 0;
    double cost = 0;
    for (int k = 0; k < n; ++k) {
      const double e = ReprojectionError(views[obs[k].view], obs[k].pixel, x);
      if (e <= thr) ++count;
      cost += std::min(e * e, thr * thr);
    }
    if (count > best_count || (count == best_count && cost < best_cost)) {
      best_count = count, best_cost = cost, best_x = x;
    }
  }
  if (!any_angle) {
    result.status = TrackStatus::kAngle;
    return result;
  }
  if (!any_front) {
    result.status = TrackStatus::kDepth;
    return result;
  }
  Evaluate(views, obs, filter, best_x, &result);
  if (result.inliers.size() >= 2) {
    const Eigen::Vector3d x = DltOf(views, obs, result.inliers);
    if (x.allFinite()) {
      TrackPoint multi;
      Evaluate(views, obs, filter, x, &multi);
      // The DLT minimises an algebraic error: keep it unless it loses inliers.
      if (multi.inliers.size() >= result.inliers.size()) result = std::move(multi);
    }
  }
  return result;
}

void RefineTrackPoint(const std::vector<ViewGeometry>& views, const std::vector<Observation>& obs,
                      const TrackFilter& filter, TrackPoint* point) {
  const double huber = 0.5 * filter.max_reprojection_error_px;
  for (int round = 0; round < 2; ++round) {
    std::vector<PointObservation> po;
    for (int k : point->inliers) po.push_back({&views[obs[k].view], obs[k].pixel});
    Eigen::Vector3d x = point->point;
    if (po.size() < 2 || !RefinePoint(po, huber, &x)) break;
    const std::vector<int> before = point->inliers;
    Evaluate(views, obs, filter, x, point);
    if (point->inliers == before) break;
  }
}

}  // namespace ugs::triangulation_internal
