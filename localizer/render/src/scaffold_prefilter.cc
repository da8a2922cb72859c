#include "scaffold_prefilter.h"

#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace ugs::render_internal {
namespace {

constexpr int kTile = 16;  // the CUDA rasterizer's BLOCK_X = BLOCK_Y
constexpr std::size_t kPrefilterChunk = 4096;

// The test runs 8 anchors at a time, one per SIMD lane (Eigen's AVX
// packets: GCC 12 warns inside the AVX-512 intrinsics Eigen uses): every
// lane executes the same IEEE operations, so an anchor's result does not
// depend on its position. A block shorter than 8 repeats its last anchor in
// the spare lanes.
constexpr int kLanes = 8;
using Lanes = Eigen::Array<float, kLanes, 1>;

// IEEE sqrt per lane: Eigen's packet sqrt is a reciprocal-sqrt estimate and
// a Newton step under EIGEN_FAST_MATH (its default), 1-2 bits short, which
// would move ceil(3 sqrt(lambda)) at integer boundaries.
Lanes Sqrt(const Lanes& x) {
  Lanes r;
  for (int l = 0; l < kLanes; ++l) r[l] = std::sqrt(x[l]);
  return r;
}

// getRect's tile range [min, max) along one axis is non-empty:
//   min = min(grid, max(0, int((p - r) / 16)))
//   max = min(grid, max(0, int((p + r + 16 - 1) / 16)))
// with r the radius as an int and int() truncating toward zero. Truncation
// then max(0, .) is floor(max(x, 0)), and the clamp to the small grid can
// precede the int conversion, so the test runs in float lanes. (CUDA
// saturates the conversions; the float clamp gives the same tiles.)
Eigen::Array<bool, kLanes, 1> TileRangeNonEmpty(const Lanes& p, const Lanes& radius, int grid) {
  const Lanes r = radius.min(2147483648.0f);  // CUDA's float -> int saturation of the radius
  const float tiles = static_cast<float>(grid), tile = static_cast<float>(kTile);
  const Lanes lo = ((p - r) / tile).max(0.0f).floor().min(tiles);
  const Lanes hi = ((p + r + tile - 1.0f) / tile).max(0.0f).floor().min(tiles);
  return hi > lo;
}

struct AnchorLanes {
  Lanes p[3], s[3], q[4];
};

AnchorLanes Gather(const ScaffoldGsModel& model, std::size_t begin, int count) {
  AnchorLanes in;
  for (int l = 0; l < kLanes; ++l) {
    const std::size_t a = begin + std::min(l, count - 1);
    for (int c = 0; c < 3; ++c) in.p[c][l] = model.anchors[3 * a + c];
    for (int c = 0; c < 3; ++c) in.s[c][l] = model.scalings[6 * a + c];
    for (int c = 0; c < 4; ++c) in.q[c][l] = model.rotations[4 * a + c];
  }
  return in;
}

// computeCov3D: Sigma = R S S^T R^T, S = diag(exp(scaling[0:3])), R from the
// quaternion normalised as get_rotation does (torch normalize: q / max(|q|,
// 1e-12)); upper triangle xx xy xz yy yz zz.
void Covariance3d(const AnchorLanes& in, Lanes cov[6]) {
  const Lanes norm = Sqrt(in.q[0] * in.q[0] + in.q[1] * in.q[1] + in.q[2] * in.q[2] + in.q[3] * in.q[3]);
  const Lanes inv = 1.0f / norm.max(1e-12f);
  const Lanes w = in.q[0] * inv, x = in.q[1] * inv, y = in.q[2] * inv, z = in.q[3] * inv;
  const Lanes r[3][3] = {{1.f - 2.f * (y * y + z * z), 2.f * (x * y - w * z), 2.f * (x * z + w * y)},
                         {2.f * (x * y + w * z), 1.f - 2.f * (x * x + z * z), 2.f * (y * z - w * x)},
                         {2.f * (x * z - w * y), 2.f * (y * z + w * x), 1.f - 2.f * (x * x + y * y)}};
  const Lanes scale[3] = {in.s[0].exp(), in.s[1].exp(), in.s[2].exp()};
  Lanes m[3][3];  // R S
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m[i][j] = r[i][j] * scale[j];
  int k = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = i; j < 3; ++j) cov[k++] = m[i][0] * m[j][0] + m[i][1] * m[j][1] + m[i][2] * m[j][2];
}

// computeCov2D: J W Sigma W^T J^T with t/z clamped to the generalised
// 1.3 tan(fov/2) limits, plus INRIA's 0.3 low-pass dilation.
void Covariance2d(const Lanes p_cam[3], const Lanes cov3d[6], const ProjectionCamera& camera, Lanes* a, Lanes* b,
                  Lanes* c) {
  const Lanes& tz = p_cam[2];
  const Lanes tx = (p_cam[0] / tz).max(-camera.lim_x_neg).min(camera.lim_x_pos) * tz;
  const Lanes ty = (p_cam[1] / tz).max(-camera.lim_y_neg).min(camera.lim_y_pos) * tz;
  const Lanes tz2 = tz * tz;
  const Lanes j00 = camera.fx / tz, j02 = -camera.fx * tx / tz2;
  const Lanes j11 = camera.fy / tz, j12 = -camera.fy * ty / tz2;
  const float* w = camera.rotation;
  Lanes t[2][3];  // J W
  for (int k = 0; k < 3; ++k) {
    t[0][k] = j00 * w[0 * 3 + k] + j02 * w[2 * 3 + k];
    t[1][k] = j11 * w[1 * 3 + k] + j12 * w[2 * 3 + k];
  }
  const Lanes* sigma[3][3] = {{&cov3d[0], &cov3d[1], &cov3d[2]}, {&cov3d[1], &cov3d[3], &cov3d[4]},
                              {&cov3d[2], &cov3d[4], &cov3d[5]}};
  Lanes ts[2][3];
  for (int i = 0; i < 2; ++i)
    for (int k = 0; k < 3; ++k) ts[i][k] = t[i][0] * *sigma[0][k] + t[i][1] * *sigma[1][k] + t[i][2] * *sigma[2][k];
  *a = ts[0][0] * t[0][0] + ts[0][1] * t[0][1] + ts[0][2] * t[0][2] + 0.3f;
  *b = ts[0][0] * t[1][0] + ts[0][1] * t[1][1] + ts[0][2] * t[1][2];
  *c = ts[1][0] * t[1][0] + ts[1][1] * t[1][1] + ts[1][2] * t[1][2] + 0.3f;
}

// filter_preprocess for anchors [begin, begin + count), count <= kLanes.
void PrefilterBlock(const ScaffoldGsModel& model, std::size_t begin, int count, const ProjectionCamera& camera,
                    uint8_t* flags) {
  const AnchorLanes in = Gather(model, begin, count);
  const float* rot = camera.rotation;
  Lanes p_cam[3];
  for (int k = 0; k < 3; ++k)
    p_cam[k] = rot[k * 3 + 0] * in.p[0] + rot[k * 3 + 1] * in.p[1] + rot[k * 3 + 2] * in.p[2] + camera.translation[k];
  Lanes cov3d[6];
  Covariance3d(in, cov3d);
  Lanes ca, cb, cc;
  Covariance2d(p_cam, cov3d, camera, &ca, &cb, &cc);
  const Lanes det = ca * cc - cb * cb;
  const Lanes mid = 0.5f * (ca + cc);
  const Lanes root = Sqrt((mid * mid - det).max(0.1f));
  const Lanes lambda = (mid + root).max(mid - root);
  const Lanes radius = (3.0f * Sqrt(lambda)).ceil();
  // Pixel coordinates in the project convention (INRIA's ndc2Pix gives the
  // same for a centred principal point).
  const Lanes u = camera.fx * p_cam[0] / p_cam[2] + camera.cx;
  const Lanes v = camera.fy * p_cam[1] / p_cam[2] + camera.cy;
  const int grid_x = (camera.width + kTile - 1) / kTile;
  const int grid_y = (camera.height + kTile - 1) / kTile;
  // in_frustum: `if (p_view.z <= 0.2f) return false` (the fork has no x/y
  // test); then `if (det == 0.0f) return false`, then getRect.
  const Eigen::Array<bool, kLanes, 1> pass = !(p_cam[2] <= camera.near_plane) && det != 0.0f &&
                                            TileRangeNonEmpty(u, radius, grid_x) &&
                                            TileRangeNonEmpty(v, radius, grid_y);
  for (int l = 0; l < count; ++l) flags[l] = pass[l];
}

}  // namespace

void PrefilterScaffold(const ScaffoldGsModel& model, const ProjectionCamera& camera, std::vector<uint8_t>* flags,
                       std::vector<std::size_t>* chunk_counts, std::vector<uint32_t>* visible) {
  const std::size_t n = model.num_anchors();
  const std::size_t num_chunks = (n + kPrefilterChunk - 1) / kPrefilterChunk;
  flags->resize(n);
  chunk_counts->assign(num_chunks + 1, 0);
  tbb::parallel_for(std::size_t{0}, num_chunks, [&](std::size_t c) {
    const std::size_t begin = c * kPrefilterChunk, end = std::min(n, begin + kPrefilterChunk);
    for (std::size_t a = begin; a < end; a += kLanes)
      PrefilterBlock(model, a, static_cast<int>(std::min<std::size_t>(kLanes, end - a)), camera, flags->data() + a);
    (*chunk_counts)[c + 1] = std::count(flags->begin() + begin, flags->begin() + end, uint8_t{1});
  });
  for (std::size_t c = 0; c < num_chunks; ++c) (*chunk_counts)[c + 1] += (*chunk_counts)[c];
  visible->resize(chunk_counts->back());
  tbb::parallel_for(std::size_t{0}, num_chunks, [&](std::size_t c) {
    const std::size_t begin = c * kPrefilterChunk, end = std::min(n, begin + kPrefilterChunk);
    uint32_t* out = visible->data() + (*chunk_counts)[c];
    for (std::size_t a = begin; a < end; ++a)
      if ((*flags)[a]) *out++ = static_cast<uint32_t>(a);
  });
}

}  // namespace ugs::render_internal
