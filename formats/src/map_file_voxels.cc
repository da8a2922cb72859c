#include "map_file_voxels.h"

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

#include "ugs/formats/error.h"

namespace ugs::map_internal {
namespace {

// Field voxel edge in units of the median nearest-neighbour spacing: a
// surface voxel then averages about four Gaussians, at the map's resolution.
constexpr double kFieldVoxelsPerSpacing = 2.0;
// Point grid voxel edge in units of that spacing: a leaf (8^3 voxels) then
// holds about a thousand points (biker: 158 leaves), so there are few, large
// attribute buffers; 4x (728 leaves) loaded a third slower, 16x no faster.
constexpr double kPointVoxelsPerSpacing = 8.0;
constexpr std::size_t kSpacingSamples = 4096;

}  // namespace

double MaxAbsCoordinate(const std::vector<float>& means) {
  double max_abs = 0;
  for (float v : means) max_abs = std::max(max_abs, std::abs(static_cast<double>(v)));
  return max_abs;
}

namespace {

// Edge of the box holding the middle 80% of the means along each axis: the
// scale of the scene without its far floaters.
Eigen::Vector3d RobustExtent(const std::vector<float>& means) {
  const std::size_t n = means.size() / 3;
  Eigen::Vector3d extent;
  std::vector<float> axis(n);
  for (int a = 0; a < 3; ++a) {
    for (std::size_t i = 0; i < n; ++i) axis[i] = means[3 * i + a];
    const auto at = [&](double q) {
      auto it = axis.begin() + static_cast<std::ptrdiff_t>(q * static_cast<double>(n - 1));
      std::nth_element(axis.begin(), it, axis.end());
      return static_cast<double>(*it);
    };
    const double low = at(0.1);
    extent[a] = at(0.9) - low;
  }
  return extent;
}

// Means sorted into cubic cells, for neighbour searches.
class CellIndex {
 public:
  static constexpr int kKeyBits = 21;

  // Cell edges below this would overflow the cell keys.
  static double MinCell(double full_extent) {
    return full_extent / static_cast<double>((1 << kKeyBits) - 2);
  }

  CellIndex(const std::vector<float>& means, double cell) : means_(means), cell_(cell) {
    const std::size_t n = means.size() / 3;
    for (int a = 0; a < 3; ++a) origin_[a] = means[a];
    for (std::size_t i = 0; i < n; ++i) {
      for (int a = 0; a < 3; ++a) origin_[a] = std::min(origin_[a], double{means[3 * i + a]});
    }
    entries_.reserve(n);
    for (std::size_t i = 0; i < n; ++i) entries_.emplace_back(Key(CellOf(i)), i);
    std::sort(entries_.begin(), entries_.end());
  }

  // Distance from mean i to the nearest other mean if it is within one cell
  // edge (then it is exact: every closer mean lies in the 27 cells around i's);
  // infinity otherwise.
  double NearestWithinCell(std::size_t i) const {
    const std::array<std::int64_t, 3> c = CellOf(i);
    double best = std::numeric_limits<double>::infinity();
    for (std::int64_t dx = -1; dx <= 1; ++dx) {
      for (std::int64_t dy = -1; dy <= 1; ++dy) {
        for (std::int64_t dz = -1; dz <= 1; ++dz) {
          const std::array<std::int64_t, 3> neighbour = {c[0] + dx, c[1] + dy, c[2] + dz};
          if (std::min({neighbour[0], neighbour[1], neighbour[2]}) < 0) continue;
          const std::uint64_t key = Key(neighbour);
          auto it = std::lower_bound(entries_.begin(), entries_.end(),
                                     std::pair<std::uint64_t, std::size_t>(key, 0));
          for (; it != entries_.end() && it->first == key; ++it) {
            if (it->second != i) best = std::min(best, Distance(i, it->second));
          }
        }
      }
    }
    return best <= cell_ ? best : std::numeric_limits<double>::infinity();
  }

 private:
  std::array<std::int64_t, 3> CellOf(std::size_t i) const {
    std::array<std::int64_t, 3> c;
    for (int a = 0; a < 3; ++a) {
      c[a] = static_cast<std::int64_t>(std::floor((means_[3 * i + a] - origin_[a]) / cell_));
    }
    return c;
  }
  static std::uint64_t Key(const std::array<std::int64_t, 3>& c) {
    return (static_cast<std::uint64_t>(c[0]) << (2 * kKeyBits)) |
           (static_cast<std::uint64_t>(c[1]) << kKeyBits) | static_cast<std::uint64_t>(c[2]);
  }
  double Distance(std::size_t i, std::size_t j) const {
    double sum = 0;
    for (int a = 0; a < 3; ++a) {
      const double d = double{means_[3 * i + a]} - double{means_[3 * j + a]};
      sum += d * d;
    }
    return std::sqrt(sum);
  }

  const std::vector<float>& means_;
  double cell_;
  Eigen::Vector3d origin_;
  std::vector<std::pair<std::uint64_t, std::size_t>> entries_;
};

// Median, over an evenly strided sample, of the distance from a mean to its
// nearest other mean; 0 when most sampled means coincide with another.
// Starts from the spacing of n means spread over a square with the robust
// extent's edge (splats lie on surfaces) and doubles the cell until over half
// the sample found its neighbour within it.
double MedianNearestNeighbourSpacing(const std::vector<float>& means) {
  const std::size_t n = means.size() / 3;
  if (n < 2) return 0;
  const double full_extent = 2 * MaxAbsCoordinate(means);
  if (full_extent == 0) return 0;
  const double robust = RobustExtent(means).maxCoeff();
  double cell = std::max(robust > 0 ? robust / std::sqrt(static_cast<double>(n)) : full_extent,
                         CellIndex::MinCell(full_extent));
  const std::size_t samples = std::min(n, kSpacingSamples);
  std::vector<double> nearest(samples);
  while (true) {
    const CellIndex index(means, cell);
    for (std::size_t s = 0; s < samples; ++s) nearest[s] = index.NearestWithinCell(s * n / samples);
    auto median = nearest.begin() + static_cast<std::ptrdiff_t>(samples / 2);
    std::nth_element(nearest.begin(), median, nearest.end());
    if (std::isfinite(*median)) return *median;
    cell *= 2;
  }
}

// Smallest voxel edge that keeps every index coordinate inside int32.
double MinVoxelSize(const std::vector<float>& means) {
  return MaxAbsCoordinate(means) / kMaxIndexCoordinate;
}

// The distance the voxel sizes scale with: the median nearest-neighbour
// spacing or, where most means coincide, 1/512 of the extent (1/2 if that is 0).
double TypicalSpacing(const std::vector<float>& means) {
  const double spacing = MedianNearestNeighbourSpacing(means);
  if (spacing > 0) return spacing;
  const double extent = 2 * MaxAbsCoordinate(means);
  return extent > 0 ? extent / 512 : 0.5;
}

}  // namespace

VoxelSizes ChooseVoxelSizes(const std::string& label, const std::vector<float>& grid_points,
                            const std::vector<float>& field_points, double requested_field) {
  const double field_min = MinVoxelSize(field_points);
  const double grid_spacing = TypicalSpacing(grid_points);
  const double field_spacing = &field_points == &grid_points ? grid_spacing : TypicalSpacing(field_points);
  VoxelSizes sizes;
  sizes.field = requested_field > 0 ? requested_field : std::max(kFieldVoxelsPerSpacing * field_spacing, field_min);
  if (sizes.field < field_min) {
    throw FormatError(label, "voxel_size",
                      std::to_string(sizes.field) +
                          " is too small for the scene: voxel indices would overflow int32.");
  }
  const double points_min = MinVoxelSize(grid_points);
  sizes.points = std::min(1.0, std::exp2(std::round(std::log2(kPointVoxelsPerSpacing * grid_spacing))));
  while (sizes.points < points_min) sizes.points *= 2;
  return sizes;
}

}  // namespace ugs::map_internal
