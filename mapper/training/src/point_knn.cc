#include "point_knn.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace ugs::training_internal {
namespace {

struct CellHash {
  std::size_t operator()(const Eigen::Vector3i& c) const {
    return (std::size_t(c.x()) * 73856093u) ^ (std::size_t(c.y()) * 19349663u) ^ (std::size_t(c.z()) * 83492791u);
  }
};
struct CellEqual {
  bool operator()(const Eigen::Vector3i& a, const Eigen::Vector3i& b) const { return a == b; }
};

// Shells searched before falling back to a scan of every point.
constexpr int kMaxShells = 6;

}  // namespace

std::vector<double> MeanSquaredKnnDistance(const std::vector<Eigen::Vector3d>& points) {
  const std::size_t n = points.size();
  std::vector<double> out(n, 0.0);
  if (n < 2) return out;
  Eigen::Vector3d lo = points[0], hi = points[0];
  for (const auto& p : points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  // About 2 points per cell on average over the occupied volume's bounding box.
  const Eigen::Vector3d extent = (hi - lo).cwiseMax(1e-12);
  double cell = std::cbrt(extent.prod() * 2.0 / double(n));
  cell = std::max(cell, extent.maxCoeff() / 1024.0);
  std::unordered_map<Eigen::Vector3i, std::vector<uint32_t>, CellHash, CellEqual> grid;
  const auto cell_of = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector3i(((p - lo) / cell).array().floor().cast<int>());
  };
  for (std::size_t i = 0; i < n; ++i) grid[cell_of(points[i])].push_back(static_cast<uint32_t>(i));
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
    const Eigen::Vector3d& p = points[i];
    const Eigen::Vector3i c = cell_of(p);
    std::array<double, 3> best;
    best.fill(std::numeric_limits<double>::infinity());
    // Grow the searched shell until the third best is within the shell's safe radius.
    for (int r = 1;; ++r) {
      for (int dz = -r; dz <= r; ++dz)
        for (int dy = -r; dy <= r; ++dy)
          for (int dx = -r; dx <= r; ++dx) {
            if (std::max({std::abs(dx), std::abs(dy), std::abs(dz)}) != r && r > 1) continue;  // shell only
            auto it = grid.find(c + Eigen::Vector3i(dx, dy, dz));
            if (it == grid.end()) continue;
            for (uint32_t j : it->second) {
              if (j == i) continue;
              const double d = (points[j] - p).squaredNorm();
              if (d < best[2]) {
                best[2] = d;
                std::sort(best.begin(), best.end());
              }
            }
          }
      const double safe = double(r) * cell;  // every point nearer than this has been seen
      if (best[2] <= safe * safe) break;
      if (r >= kMaxShells) {  // an isolated point, or a degenerate (e.g. collinear) set: scan them all
        best.fill(std::numeric_limits<double>::infinity());
        for (std::size_t j = 0; j < n; ++j) {
          if (j == i) continue;
          const double d = (points[j] - p).squaredNorm();
          if (d < best[2]) {
            best[2] = d;
            std::sort(best.begin(), best.end());
          }
        }
        break;
      }
    }
    double sum = 0;
    int count = 0;
    for (double d : best)
      if (std::isfinite(d)) sum += d, ++count;
    out[i] = count ? sum / count : 0.0;
  });
  return out;
}

}  // namespace ugs::training_internal
