// Pair selection from the poses: where each view looks (its scene depth),
// which other views see that part of the scene, and which of those give a
// baseline worth triangulating.
#include "pair_selection.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <utility>

namespace ugs::triangulation_internal {
namespace {

constexpr int kGrid = 6;                 // sample pixels per side
constexpr double kDepthFactors[] = {0.5, 1.0, 2.0};
constexpr double kMinOverlap = 0.5;      // of the samples, seen by the partner

double Median(std::vector<double> v) {
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

}  // namespace

std::vector<double> SceneDepths(const std::vector<ViewGeometry>& views) {
  const int n = static_cast<int>(views.size());
  double spacing = 0;
  {
    std::vector<double> nearest;
    for (int i = 0; i < n; ++i) {
      double best = std::numeric_limits<double>::infinity();
      for (int j = 0; j < n; ++j) {
        if (j != i) best = std::min(best, (views[i].centre - views[j].centre).norm());
      }
      if (std::isfinite(best)) nearest.push_back(best);
    }
    spacing = nearest.empty() ? 0 : Median(nearest);
  }
  const double fallback = spacing > 0 ? 10 * spacing : 1.0;
  std::vector<double> depths(n, fallback);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d& ci = views[i].centre;
    const Eigen::Vector3d di = views[i].Axis();
    std::vector<double> along;
    for (int j = 0; j < n; ++j) {
      if (j == i) continue;
      // Closest approach of ci + s di and cj + u dj (unit directions).
      const Eigen::Vector3d dj = views[j].Axis();
      const Eigen::Vector3d w = ci - views[j].centre;
      const double b = di.dot(dj), d = di.dot(w), e = dj.dot(w);
      const double denom = 1 - b * b;
      if (denom < 1e-6) continue;  // parallel axes
      const double s = (b * e - d) / denom, u = (e - b * d) / denom;
      if (s > 0 && u > 0) along.push_back(s);
    }
    if (!along.empty()) depths[i] = Median(along);
  }
  return depths;
}

std::vector<ViewPair> SelectPairs(const std::vector<ViewGeometry>& views, int neighbours, double min_angle_deg) {
  const int n = static_cast<int>(views.size());
  const std::vector<double> depths = SceneDepths(views);
  std::set<std::pair<int, int>> chosen;
  for (int i = 0; i < n; ++i) {
    const ViewGeometry& vi = views[i];
    std::vector<Eigen::Vector3d> samples;
    for (int gy = 0; gy < kGrid; ++gy) {
      for (int gx = 0; gx < kGrid; ++gx) {
        const Eigen::Vector2d pixel((gx + 0.5) * vi.width / kGrid - 0.5, (gy + 0.5) * vi.height / kGrid - 0.5);
        const Eigen::Vector2d m = vi.Normalise(pixel);
        for (double f : kDepthFactors) {
          const Eigen::Vector3d x_cam = f * depths[i] * Eigen::Vector3d(m.x(), m.y(), 1.0);
          samples.push_back(vi.R.transpose() * (x_cam - vi.t));
        }
      }
    }
    const Eigen::Vector3d scene_point = vi.centre + depths[i] * vi.Axis();
    struct Candidate {
      int j;
      double angle;
    };
    std::vector<Candidate> wide, narrow;  // angle >= min_angle_deg, and below
    for (int j = 0; j < n; ++j) {
      if (j == i) continue;
      int seen = 0;
      for (const Eigen::Vector3d& x : samples) {
        const Eigen::Vector3d x_cam = views[j].ToCamera(x);
        if (x_cam.z() > 0 && views[j].Inside(views[j].Project(x_cam))) ++seen;
      }
      if (seen < kMinOverlap * samples.size()) continue;
      const double angle = AngleBetweenDeg(vi.centre - scene_point, views[j].centre - scene_point);
      (angle >= min_angle_deg ? wide : narrow).push_back({j, angle});
    }
    std::sort(wide.begin(), wide.end(), [](const Candidate& p, const Candidate& q) {
      return p.angle != q.angle ? p.angle < q.angle : p.j < q.j;
    });
    std::sort(narrow.begin(), narrow.end(), [](const Candidate& p, const Candidate& q) {
      return p.angle != q.angle ? p.angle > q.angle : p.j < q.j;
    });
    wide.insert(wide.end(), narrow.begin(), narrow.end());
    for (int k = 0; k < std::min<int>(neighbours, wide.size()); ++k) {
      chosen.emplace(std::min(i, wide[k].j), std::max(i, wide[k].j));
    }
  }
  std::vector<ViewPair> pairs;
  pairs.reserve(chosen.size());
  for (const auto& [a, b] : chosen) pairs.push_back({a, b});
  return pairs;
}

}  // namespace ugs::triangulation_internal
