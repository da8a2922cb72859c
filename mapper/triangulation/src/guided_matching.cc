// Guided matching: the known relative pose restricts each feature's
// candidates to a band around its epipolar line, which is both stronger than
// a RANSAC over the matches (nothing far from the line can survive) and
// cheaper than comparing every pair of descriptors.
#include "guided_matching.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ugs::triangulation_internal {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
// Candidates whose descriptors are farther apart than this (L2 of unit
// descriptors; unrelated SIFT descriptors lie near 1) are no match even when
// they are alone in their band and the ratio test has nothing to compare.
constexpr float kMaxDescriptorDistance = 0.7f;

// Epipolar lines scaled so that |l . (u, v, 1)| is the distance in pixels.
struct Lines {
  std::vector<float> l0, l1, l2;
  std::vector<char> valid;
};

Lines EpipolarLines(const std::vector<Eigen::Vector2f>& points, const Eigen::Matrix3d& F) {
  Lines lines;
  const std::size_t n = points.size();
  lines.l0.resize(n), lines.l1.resize(n), lines.l2.resize(n), lines.valid.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const Eigen::Vector3d l = F * Eigen::Vector3d(points[k].x(), points[k].y(), 1.0);
    const double norm = std::hypot(l.x(), l.y());
    lines.valid[k] = norm > 0 && std::isfinite(norm);
    const double s = lines.valid[k] ? 1.0 / norm : 0.0;
    lines.l0[k] = float(l.x() * s), lines.l1[k] = float(l.y() * s), lines.l2[k] = float(l.z() * s);
  }
  return lines;
}

// b's keypoints bucketed into square cells (counting sort: ascending index
// within a cell), so that a band around an epipolar line visits only the
// cells it crosses instead of every keypoint.
class KeypointGrid {
 public:
  KeypointGrid(const std::vector<Eigen::Vector2f>& points, int width, int height, double cell)
      : cell_(cell),
        cols_(std::max(1, int(std::ceil(width / cell)))),
        rows_(std::max(1, int(std::ceil(height / cell)))),
        start_(std::size_t(cols_) * rows_ + 1, 0) {
    std::vector<int> cell_of(points.size());
    for (std::size_t k = 0; k < points.size(); ++k) {
      cell_of[k] = Row(points[k].y()) * cols_ + Col(points[k].x());
      ++start_[cell_of[k] + 1];
    }
    for (std::size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
    members_.resize(points.size());
    std::vector<int> fill(start_.begin(), start_.end() - 1);
    for (std::size_t k = 0; k < points.size(); ++k) members_[fill[cell_of[k]]++] = static_cast<int>(k);
  }

  // Calls visit(j) for every keypoint in the cells that the band
  // |l0 x + l1 y + l2| <= half_width crosses ((l0, l1) unit), each once.
  template <typename Visit>
  void ForBand(float l0, float l1, float l2, float half_width, Visit&& visit) const {
    // Walk along the axis the line is closer to; the other coordinate's
    // range over one cell, widened by the band, gives the cells to visit.
    const bool along_x = std::abs(l1) >= std::abs(l0);
    const float a = along_x ? l0 : l1, b = along_x ? l1 : l0;  // a t + b w + l2 = 0
    const int steps = along_x ? cols_ : rows_, across = along_x ? rows_ : cols_;
    const float slack = half_width / std::abs(b);
    for (int k = 0; k < steps; ++k) {
      const float t0 = float(k * cell_) - 0.5f, t1 = float((k + 1) * cell_) - 0.5f;
      const float w0 = -(a * t0 + l2) / b, w1 = -(a * t1 + l2) / b;
      const int lo = std::max(0, Index(std::min(w0, w1) - slack));
      const int hi = std::min(across - 1, Index(std::max(w0, w1) + slack));
      for (int m = lo; m <= hi; ++m) {
        const std::size_t c = along_x ? std::size_t(m) * cols_ + k : std::size_t(k) * cols_ + m;
        for (int e = start_[c]; e < start_[c + 1]; ++e) visit(members_[e]);
      }
    }
  }

 private:
  int Index(float coordinate) const {
    const float f = std::floor((coordinate + 0.5f) / float(cell_));
    return f < -1.f ? -1 : (f > 1e8f ? 100000000 : int(f));
  }
  int Col(float x) const { return std::clamp(Index(x), 0, cols_ - 1); }
  int Row(float y) const { return std::clamp(Index(y), 0, rows_ - 1); }

  double cell_;
  int cols_, rows_;
  std::vector<int> start_;
  std::vector<int> members_;
};

}  // namespace

std::vector<GuidedMatch> MatchGuided(const Features& a, const Features& b, const Eigen::Matrix3d& F,
                                     double max_epipolar_px, double ratio) {
  const int na = static_cast<int>(a.size()), nb = static_cast<int>(b.size());
  std::vector<GuidedMatch> out;
  if (na == 0 || nb == 0) return out;
  const int dim = a.descriptor_dim;
  const Lines in_b = EpipolarLines(a.keypoints, F);               // lines in b of a's features
  const Lines in_a = EpipolarLines(b.keypoints, F.transpose());  // lines in a of b's features
  // Cells of about 4 keypoints, at least the band's width.
  const double cell = std::max(2 * max_epipolar_px, std::sqrt(4.0 * b.image_width * b.image_height / nb));
  const KeypointGrid grid(b.keypoints, b.image_width, b.image_height, cell);
  const float thr = static_cast<float>(max_epipolar_px);
  const float ratio2 = static_cast<float>(ratio * ratio);
  const float max_cost = kMaxDescriptorDistance * kMaxDescriptorDistance;

  std::vector<int> row_best(na, -1);
  std::vector<float> row_b1(na, kInf), row_b2(na, kInf);
  std::vector<int> col_best(nb, -1);
  std::vector<float> col_cost(nb, kInf);
  for (int i = 0; i < na; ++i) {
    if (!in_b.valid[i]) continue;
    const float l0 = in_b.l0[i], l1 = in_b.l1[i], l2 = in_b.l2[i];
    const float xa = a.keypoints[i].x(), ya = a.keypoints[i].y();
    const Eigen::Map<const Eigen::VectorXf> da(a.float_descriptors.data() + std::size_t(i) * dim, dim);
    float b1 = kInf, b2 = kInf;
    int bj = -1;
    grid.ForBand(l0, l1, l2, thr, [&](int j) {
      const Eigen::Vector2f& pb = b.keypoints[j];
      if (!(std::abs(l0 * pb.x() + l1 * pb.y() + l2) <= thr)) return;
      if (!in_a.valid[j] || !(std::abs(in_a.l0[j] * xa + in_a.l1[j] * ya + in_a.l2[j]) <= thr)) return;
      const Eigen::Map<const Eigen::VectorXf> db(b.float_descriptors.data() + std::size_t(j) * dim, dim);
      const float cost = (da - db).squaredNorm();
      // Lexicographic (cost, j): the cells' visiting order does not matter.
      if (cost < b1 || (cost == b1 && j < bj)) {
        b2 = b1, b1 = cost, bj = j;
      } else if (cost < b2) {
        b2 = cost;
      }
      if (cost < col_cost[j]) col_cost[j] = cost, col_best[j] = i;  // ascending i: ties keep the lower
    });
    row_best[i] = bj, row_b1[i] = b1, row_b2[i] = b2;
  }
  for (int i = 0; i < na; ++i) {
    const int j = row_best[i];
    if (j < 0 || col_best[j] != i) continue;  // not mutual
    if (!(row_b1[i] <= max_cost)) continue;
    if (std::isfinite(row_b2[i]) && !(row_b1[i] < ratio2 * row_b2[i])) continue;
    out.push_back({i, j, std::sqrt(row_b1[i])});
  }
  return out;
}

}  // namespace ugs::triangulation_internal
