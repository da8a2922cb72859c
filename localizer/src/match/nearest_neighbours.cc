#include "nearest_neighbours.h"

#include <Eigen/Core>
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

namespace ugs::match_internal {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstRowMap = Eigen::Map<const RowMatrixXf>;

void Init(int nq, int nr, Neighbours* n) {
  n->best.assign(nq, -1);
  n->best_cost.assign(nq, kInf);
  n->second_cost.assign(nq, kInf);
  n->render_best.assign(nr, -1);
  n->render_best_cost.assign(nr, kInf);
}

// Lexicographic (cost, index) updates: the visiting order does not matter.
inline void Add(int i, int j, float c, Neighbours* n) {
  float& b1 = n->best_cost[i];
  if (c < b1 || (c == b1 && j < n->best[i])) {
    n->second_cost[i] = b1;
    b1 = c;
    n->best[i] = j;
  } else if (c < n->second_cost[i]) {
    n->second_cost[i] = c;
  }
  float& r1 = n->render_best_cost[j];
  if (c < r1 || (c == r1 && i < n->render_best[j])) {
    r1 = c;
    n->render_best[j] = i;
  }
}

// Binary descriptors as 64-bit words, zero-padded (padding XORs to 0).
std::vector<uint64_t> PackWords(const Features& f, int words) {
  std::vector<uint64_t> packed(f.size() * words, 0);
  for (std::size_t i = 0; i < f.size(); ++i) {
    std::memcpy(packed.data() + i * words, f.binary_descriptors.data() + i * f.descriptor_dim, f.descriptor_dim);
  }
  return packed;
}

template <int W>
inline float Hamming(const uint64_t* a, const uint64_t* b, int words) {
  int c = 0;
  const int n = W > 0 ? W : words;
  for (int w = 0; w < n; ++w) c += std::popcount(a[w] ^ b[w]);
  return static_cast<float>(c);
}

// The render keypoints' coordinates, split for vectorised distance tests.
struct KeypointColumns {
  std::vector<float> x, y;
  explicit KeypointColumns(const std::vector<Eigen::Vector2f>& points) : x(points.size()), y(points.size()) {
    for (std::size_t k = 0; k < points.size(); ++k) {
      x[k] = points[k].x();
      y[k] = points[k].y();
    }
  }
};

// One query's running nearest and second-nearest cost over render blocks.
struct RowState {
  float b1 = kInf, b2 = kInf;
  int bj = -1;
};

// The first k with cost[k] == value (which must occur), sixteen at a time.
int FirstEqual(const float* cost, int count, float value) {
  int k = 0;
  for (; k + 16 <= count; k += 16) {
    bool hit = false;
    for (int t = 0; t < 16; ++t) hit |= cost[k + t] == value;
    if (hit) break;
  }
  while (cost[k] != value) ++k;
  return k;
}

// Folds the costs of query i against render features [j0, j0 + count) into
// the row state and the render features' nearest queries. Rows must come in
// ascending i and blocks in ascending j0, which makes strict comparisons keep
// the lower index on ties. The column update is a plain loop the compiler
// vectorises (masked stores); the minima use Eigen's vectorised reductions (a
// scalar min chain costs more than the Hamming distances). Clobbers cost.
void ScanBlock(float* cost, int j0, int count, int i, RowState* row, float* render_cost, int* render_best) {
  float* rc = render_cost + j0;
  int* rb = render_best + j0;
  for (int k = 0; k < count; ++k) {
    const float old = rc[k];
    const bool better = cost[k] < old;
    rc[k] = better ? cost[k] : old;
    rb[k] = better ? i : rb[k];
  }
  Eigen::Map<Eigen::VectorXf> costs(cost, count);
  const float m1 = costs.minCoeff();
  if (!(m1 < row->b2)) return;  // nothing here changes the two nearest
  const int at = FirstEqual(cost, count, m1);
  cost[at] = kInf;
  const float m2 = costs.minCoeff();
  if (m1 < row->b1) {
    row->b2 = std::min(row->b1, m2);
    row->b1 = m1;
    row->bj = j0 + at;
  } else {
    row->b2 = std::min(row->b2, m1);  // a tie with the best: ambiguous
  }
}

// Pairs farther apart than the radius get an infinite cost; returns how many
// are within.
int MaskFar(const Eigen::Vector2f& p, const KeypointColumns& render, int j0, int count, float r2, float* cost) {
  int within = 0;
  const float* x = render.x.data() + j0;
  const float* y = render.y.data() + j0;
  for (int k = 0; k < count; ++k) {
    const float dx = x[k] - p.x(), dy = y[k] - p.y();
    const bool near = dx * dx + dy * dy <= r2;
    cost[k] = near ? cost[k] : kInf;
    within += near;
  }
  return within;
}

constexpr int kQueryBlock = 128, kRenderBlock = 1024;

// All pairs, float descriptors: cost = |q|^2 + |r|^2 - 2 q.r with the dot
// products from a blocked GEMM (Eigen, vectorised).
void DenseFloat(const Features& q, const Features& r, float r2, Neighbours* n) {
  const int nq = int(q.size()), nr = int(r.size()), dim = q.descriptor_dim;
  const ConstRowMap Q(q.float_descriptors.data(), nq, dim), R(r.float_descriptors.data(), nr, dim);
  const Eigen::VectorXf qn = Q.rowwise().squaredNorm(), rn = R.rowwise().squaredNorm();
  const KeypointColumns columns(r.keypoints);
  const bool masked = std::isfinite(r2);
  RowMatrixXf dots(std::min(nq, kQueryBlock), std::min(nr, kRenderBlock));
  std::vector<float> cost(std::min(nr, kRenderBlock));
  std::vector<RowState> rows(nq);
  for (int i0 = 0; i0 < nq; i0 += kQueryBlock) {
    const int qb = std::min(kQueryBlock, nq - i0);
    for (int j0 = 0; j0 < nr; j0 += kRenderBlock) {
      const int rb = std::min(kRenderBlock, nr - j0);
      dots.topLeftCorner(qb, rb).noalias() = Q.middleRows(i0, qb) * R.middleRows(j0, rb).transpose();
      for (int ii = 0; ii < qb; ++ii) {
        const int i = i0 + ii;
        const float* d = dots.data() + std::size_t(ii) * dots.cols();
        const float qi = qn[i];
        const float* rnj = rn.data() + j0;
        for (int k = 0; k < rb; ++k) cost[k] = qi + rnj[k] - 2.f * d[k];
        if (masked) n->num_pairs += MaskFar(q.keypoints[i], columns, j0, rb, r2, cost.data());
        ScanBlock(cost.data(), j0, rb, i, &rows[i], n->render_best_cost.data(), n->render_best.data());
      }
    }
  }
  for (int i = 0; i < nq; ++i) {
    n->best[i] = rows[i].bj;
    n->best_cost[i] = rows[i].b1;
    n->second_cost[i] = rows[i].b2;
  }
}

// Binary descriptors of the render, word-major (word w of feature j at
// w * n + j), so that one query's Hamming distances to consecutive render
// features vectorise (VPOPCNTQ where the CPU has it).
std::vector<uint64_t> WordMajor(const std::vector<uint64_t>& packed, int words, int n) {
  std::vector<uint64_t> t(std::size_t(words) * n);
  for (int j = 0; j < n; ++j) {
    for (int w = 0; w < words; ++w) t[std::size_t(w) * n + j] = packed[std::size_t(j) * words + w];
  }
  return t;
}

template <int W>
void HammingRow(const uint64_t* a, const uint64_t* t, int n, int j0, int count, int words, float* cost) {
  if constexpr (W > 0) {
    for (int k = 0; k < count; ++k) {
      int c = 0;
      for (int w = 0; w < W; ++w) c += std::popcount(t[std::size_t(w) * n + j0 + k] ^ a[w]);
      cost[k] = float(c);
    }
  } else {
    for (int k = 0; k < count; ++k) cost[k] = 0.f;
    for (int w = 0; w < words; ++w) {
      const uint64_t* tw = t + std::size_t(w) * n + j0;
      for (int k = 0; k < count; ++k) cost[k] += float(std::popcount(tw[k] ^ a[w]));
    }
  }
}

template <int W>
void DenseBinary(const Features& q, const Features& r, float r2, Neighbours* n) {
  const int nq = int(q.size()), nr = int(r.size()), words = (q.descriptor_dim + 7) / 8;
  const std::vector<uint64_t> qw = PackWords(q, words), rt = WordMajor(PackWords(r, words), words, nr);
  const KeypointColumns columns(r.keypoints);
  const bool masked = std::isfinite(r2);
  std::vector<float> cost(std::min(nr, kRenderBlock));
  for (int i = 0; i < nq; ++i) {
    RowState row;
    for (int j0 = 0; j0 < nr; j0 += kRenderBlock) {
      const int rb = std::min(kRenderBlock, nr - j0);
      HammingRow<W>(qw.data() + std::size_t(i) * words, rt.data(), nr, j0, rb, words, cost.data());
      if (masked) n->num_pairs += MaskFar(q.keypoints[i], columns, j0, rb, r2, cost.data());
      ScanBlock(cost.data(), j0, rb, i, &row, n->render_best_cost.data(), n->render_best.data());
    }
    n->best[i] = row.bj;
    n->best_cost[i] = row.b1;
    n->second_cost[i] = row.b2;
  }
}

// Keypoints bucketed in square cells of side `cell`, numbered row-major; a
// counting sort lists each cell's features in ascending index, so the cells
// of one grid row form one contiguous run.
struct PixelGrid {
  float cell = 1, min_x = 0, min_y = 0;
  int cols = 1, rows = 1;
  std::vector<int> start;  // cols * rows + 1
  std::vector<int> items;  // feature indices, cell by cell

  // A tiny radius must not ask for billions of cells (max_pixel_distance
  // 1e-9 over a 1000 px box): at most this many per axis. A cell larger than
  // the radius is still exact: the search reads every cell the query's disc
  // touches.
  static constexpr float kMaxCellsPerAxis = 1024;

  PixelGrid(const std::vector<Eigen::Vector2f>& points, float radius) {
    Eigen::Vector2f lo = Eigen::Vector2f::Constant(std::numeric_limits<float>::max()), hi = -lo;
    for (const auto& p : points) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    cell = std::max({radius, (hi.x() - lo.x()) / kMaxCellsPerAxis, (hi.y() - lo.y()) / kMaxCellsPerAxis,
                     std::numeric_limits<float>::min()});
    min_x = lo.x();
    min_y = lo.y();
    cols = int((hi.x() - lo.x()) / cell) + 1;
    rows = int((hi.y() - lo.y()) / cell) + 1;
    start.assign(std::size_t(cols) * rows + 1, 0);
    std::vector<int> cell_of(points.size());
    for (std::size_t k = 0; k < points.size(); ++k) {
      cell_of[k] = CellRow(points[k].y()) * cols + CellCol(points[k].x());
      ++start[cell_of[k] + 1];
    }
    for (std::size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
    items.resize(points.size());
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (std::size_t k = 0; k < points.size(); ++k) items[fill[cell_of[k]]++] = int(k);
  }
  // Clamped before the conversion: a point far outside the box would
  // overflow int.
  int CellCol(float x) const { return int(std::clamp(std::floor((x - min_x) / cell), 0.f, float(cols - 1))); }
  int CellRow(float y) const { return int(std::clamp(std::floor((y - min_y) / cell), 0.f, float(rows - 1))); }
};

// The render features in grid order, so that a query's candidates are a few
// contiguous runs of memory.
template <class T>
std::vector<T> Reorder(const std::vector<T>& rows, int width, const std::vector<int>& order) {
  std::vector<T> out(order.size() * width);
  for (std::size_t k = 0; k < order.size(); ++k) {
    std::copy_n(rows.begin() + std::size_t(order[k]) * width, width, out.begin() + k * width);
  }
  return out;
}

// Candidates within the radius only. Queries are visited in the grid's cell
// order too, so consecutive queries reuse the same render runs in cache;
// updates are lexicographic in (cost, index), so the order does not show.
// cost_of(i, k): cost of query i against the k-th render feature in grid order.
template <class CostFn>
void GridSearch(const Features& q, const Features& r, const PixelGrid& grid, float radius, const CostFn& cost_of,
                Neighbours* n) {
  const float r2 = radius * radius;
  std::vector<Eigen::Vector2f> sorted_points(r.size());
  for (std::size_t k = 0; k < r.size(); ++k) sorted_points[k] = r.keypoints[grid.items[k]];
  const KeypointColumns columns(sorted_points);
  const PixelGrid query_grid = [&] {
    PixelGrid g = grid;  // the same cells, filled with the queries
    std::fill(g.start.begin(), g.start.end(), 0);
    std::vector<int> cell_of(q.size());
    for (std::size_t i = 0; i < q.size(); ++i) {
      cell_of[i] = g.CellRow(q.keypoints[i].y()) * g.cols + g.CellCol(q.keypoints[i].x());
      ++g.start[cell_of[i] + 1];
    }
    for (std::size_t c = 1; c < g.start.size(); ++c) g.start[c] += g.start[c - 1];
    g.items.resize(q.size());
    std::vector<int> fill(g.start.begin(), g.start.end() - 1);
    for (std::size_t i = 0; i < q.size(); ++i) g.items[fill[cell_of[i]]++] = int(i);
    return g;
  }();
  std::vector<float> cost;
  for (int i : query_grid.items) {
    const Eigen::Vector2f& p = q.keypoints[i];
    const int c0 = grid.CellCol(p.x() - radius), c1 = grid.CellCol(p.x() + radius);
    const int row0 = grid.CellRow(p.y() - radius), row1 = grid.CellRow(p.y() + radius);
    for (int row = row0; row <= row1; ++row) {
      const int k0 = grid.start[row * grid.cols + c0], k1 = grid.start[row * grid.cols + c1 + 1];
      if (k1 <= k0) continue;
      cost.resize(k1 - k0);
      for (int k = k0; k < k1; ++k) cost[k - k0] = cost_of(i, k);
      n->num_pairs += MaskFar(p, columns, k0, k1 - k0, r2, cost.data());
      for (int k = k0; k < k1; ++k) {
        if (std::isfinite(cost[k - k0])) Add(i, grid.items[k], cost[k - k0], n);
      }
    }
  }
}

void GridFloat(const Features& q, const Features& r, const PixelGrid& grid, float radius, Neighbours* n) {
  const int dim = q.descriptor_dim;
  const std::vector<float> sorted = Reorder(r.float_descriptors, dim, grid.items);
  const ConstRowMap Q(q.float_descriptors.data(), q.size(), dim), R(sorted.data(), r.size(), dim);
  const Eigen::VectorXf qn = Q.rowwise().squaredNorm(), rn = R.rowwise().squaredNorm();
  if (dim == 128) {
    // A compile-time length unrolls the dot product into a few wide FMAs.
    using Fixed = Eigen::Map<const Eigen::Matrix<float, 128, 1>>;
    GridSearch(q, r, grid, radius, [&](int i, int k) {
      return qn[i] + rn[k] - 2.f * Fixed(Q.data() + std::size_t(i) * 128).dot(Fixed(R.data() + std::size_t(k) * 128));
    }, n);
  } else {
    GridSearch(q, r, grid, radius, [&](int i, int k) { return qn[i] + rn[k] - 2.f * Q.row(i).dot(R.row(k)); }, n);
  }
}

template <int W>
void GridBinary(const Features& q, const Features& r, const PixelGrid& grid, float radius, Neighbours* n) {
  const int words = (q.descriptor_dim + 7) / 8;
  const std::vector<uint64_t> qw = PackWords(q, words), rw = Reorder(PackWords(r, words), words, grid.items);
  GridSearch(q, r, grid, radius, [&](int i, int k) {
    return Hamming<W>(qw.data() + std::size_t(i) * words, rw.data() + std::size_t(k) * words, words);
  }, n);
}

// The grid pays off when a query's disc covers a small part of the render
// keypoints' bounding box: per evaluated pair it costs about 10x (float) to
// 30x (binary) the blocked all-pairs pass, and the two break even near 8%
// and 3% of the box (ugs-bench-match --pairs, docs/matching.md).
bool GridPaysOff(const Features& render, float radius) {
  Eigen::Vector2f lo = Eigen::Vector2f::Constant(std::numeric_limits<float>::max()), hi = -lo;
  for (const auto& p : render.keypoints) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double area = std::max(1.0, double(hi.x() - lo.x()) * (hi.y() - lo.y()));
  const double break_even = IsBinaryFeature(render.type) ? 0.03 : 0.08;
  return 3.14159 * double(radius) * radius < break_even * area;
}

}  // namespace

Neighbours FindNeighbours(const Features& query, const Features& render, double max_pixel_distance) {
  Neighbours n;
  const int nq = int(query.size()), nr = int(render.size());
  Init(nq, nr, &n);
  if (nq == 0 || nr == 0) return n;
  const float radius = static_cast<float>(max_pixel_distance);
  const bool masked = radius > 0;
  const bool binary = IsBinaryFeature(query.type);
  const int words = (query.descriptor_dim + 7) / 8;

  if (masked && GridPaysOff(render, radius)) {
    n.used_grid = true;
    const PixelGrid grid(render.keypoints, radius);
    if (!binary) {
      GridFloat(query, render, grid, radius, &n);
    } else if (words == 4) {
      GridBinary<4>(query, render, grid, radius, &n);
    } else if (words == 8) {
      GridBinary<8>(query, render, grid, radius, &n);
    } else {
      GridBinary<0>(query, render, grid, radius, &n);
    }
    return n;
  }
  const float r2 = masked ? radius * radius : kInf;
  if (!binary) {
    DenseFloat(query, render, r2, &n);
  } else if (words == 4) {
    DenseBinary<4>(query, render, r2, &n);
  } else if (words == 8) {
    DenseBinary<8>(query, render, r2, &n);
  } else {
    DenseBinary<0>(query, render, r2, &n);
  }
  if (!masked) n.num_pairs = std::size_t(nq) * nr;
  return n;
}

}  // namespace ugs::match_internal
