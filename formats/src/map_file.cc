// The baked map file (layout: docs/map-format.md). Every OpenVDB include of
// the project lives in this file: its headers are heavy to compile.
#include "ugs/formats/map_file.h"

#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <openvdb/points/PointConversion.h>
#include <openvdb/points/PointCount.h>
#include <openvdb/points/PointDataGrid.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/PointIndexGrid.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <new>
#include <sstream>
#include <string_view>
#include <utility>

#include "ply_header.h"  // whole-file reads into huge-page-backed memory
#include "ugs/formats/error.h"

namespace ugs {

struct UncertaintyField::Grid {
  openvdb::FloatGrid::ConstPtr grid;
};

namespace {

namespace vdb = openvdb;
namespace vdbp = openvdb::points;

constexpr char kPointsGrid[] = "gaussians";
constexpr char kFieldGrid[] = "uncertainty";

constexpr char kPositionAttribute[] = "P";  // OpenVDB's name: tools expect it
constexpr char kIndexAttribute[] = "index";
constexpr char kLogScaleAttribute[] = "log_scale";
constexpr char kRotationAttribute[] = "rotation";
constexpr char kOpacityAttribute[] = "opacity_logit";
constexpr char kUncertaintyAttribute[] = "uncertainty";
constexpr char kInformationAttribute[] = "information";
constexpr vdb::Index kRotationStride = 4;

std::string ShAttribute(int k) { return "sh_" + std::to_string(k); }

constexpr char kVersionKey[] = "ugs_format_version";
constexpr char kShDegreeKey[] = "ugs_sh_degree";
constexpr char kCountKey[] = "ugs_num_gaussians";
constexpr char kNumViewsKey[] = "ugs_num_views";
constexpr char kLambdaKey[] = "ugs_lambda";

struct StringField {
  const char* key;
  std::string MapProvenance::*member;
};
constexpr StringField kStringFields[] = {
    {"ugs_source", &MapProvenance::source},
    {"ugs_source_format", &MapProvenance::source_format},
    {"ugs_cameras", &MapProvenance::cameras},
    {"ugs_parameter_set", &MapProvenance::parameter_set},
    {"ugs_output", &MapProvenance::output},
    {"ugs_uncertainty_definition", &MapProvenance::uncertainty_definition},
    {"ugs_created_by", &MapProvenance::created_by},
    {"ugs_created_at", &MapProvenance::created_at},
};

// Integrity trailer appended after the OpenVDB content: magic, the content's
// length (uint64 LE) and its CRC-32 (uint32 LE). OpenVDB does not check the
// sizes it reads (a truncated file makes it allocate from garbage lengths and
// read uninitialised memory), so nothing reaches OpenVDB before the trailer
// has proven the bytes are exactly those written. OpenVDB tools ignore bytes
// after the last grid, so the file stays a plain .vdb for them.
constexpr char kSealMagic[8] = {'U', 'G', 'S', 'M', 'A', 'P', 'C', 'K'};
constexpr std::size_t kSealBytes = 8 + 8 + 4;
constexpr std::size_t kVdbMagicBytes = 8;  // OpenVDB starts with OPENVDB_MAGIC as int64 LE

// Opacity floor of a Gaussian's weight in the field: near-transparent
// Gaussians still define the voxels they alone reach.
constexpr double kMinFieldWeight = 1e-6;
// Field voxel edge in units of the median nearest-neighbour spacing: a
// surface voxel then averages about four Gaussians, at the map's resolution.
constexpr double kFieldVoxelsPerSpacing = 2.0;
// Point grid voxel edge in units of that spacing: a leaf (8^3 voxels) then
// holds about a thousand points (biker: 158 leaves), so there are few, large
// attribute buffers; 4x (728 leaves) loaded a third slower, 16x no faster.
constexpr double kPointVoxelsPerSpacing = 8.0;
// Index coordinates stay well inside int32 (OpenVDB's Coord).
constexpr double kMaxIndexCoordinate = 1 << 30;
constexpr std::size_t kSpacingSamples = 4096;

void InitializeOpenVdb() {
  static std::once_flag once;
  std::call_once(once, [] { vdb::initialize(); });
}

// Runs fn, turning OpenVDB's and the allocator's exceptions into a
// FormatError naming path and what was being read or written.
template <typename Fn>
auto Guarded(const std::string& path, const std::string& what, Fn&& fn) -> decltype(fn()) {
  try {
    return fn();
  } catch (const FormatError&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw FormatError(path, what, "out of memory (inconsistent sizes in the file?)");
  } catch (const std::exception& error) {
    throw FormatError(path, what, std::string("OpenVDB: ") + error.what());
  }
}

std::string Quoted(const std::string& kind, const std::string& name) {
  return kind + " \"" + name + "\"";
}

// ---------------------------------------------------------------- checks

template <typename T>
std::string NonFinite(const char* name, const std::vector<T>& values) {
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      std::ostringstream out;
      out << name << "[" << i << "] is " << values[i] << ", not a finite number.";
      return out.str();
    }
  }
  return {};
}

std::string SizeMismatch(const char* name, std::size_t size, std::size_t n) {
  return std::string(name) + " holds " + std::to_string(size) + " values but the map has " +
         std::to_string(n) + " Gaussians.";
}

// Throws FormatError(label, array, ...) for the first array of map with a
// wrong size or a non-finite value.
void ValidateMap(const std::string& label, const UncertaintyMap& map) {
  const std::string cloud_error = map.gaussians.Validate();
  if (!cloud_error.empty()) throw FormatError(label, "gaussians", cloud_error);
  const std::size_t n = map.gaussians.size();
  if (n > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max())) {
    throw FormatError(label, "gaussians", std::to_string(n) + " Gaussians exceed int32 indices.");
  }
  if (map.uncertainty.size() != n) {
    throw FormatError(label, "uncertainty", SizeMismatch("uncertainty", map.uncertainty.size(), n));
  }
  if (!map.information.empty() && map.information.size() != n) {
    throw FormatError(label, "information",
                      SizeMismatch("information", map.information.size(), n) +
                          " (leave it empty to store none)");
  }
  if (std::string e = NonFinite("uncertainty", map.uncertainty); !e.empty()) {
    throw FormatError(label, "uncertainty", e);
  }
  if (std::string e = NonFinite("information", map.information); !e.empty()) {
    throw FormatError(label, "information", e);
  }
  if (!std::isfinite(map.voxel_size) || map.voxel_size < 0) {
    throw FormatError(label, "voxel_size",
                      std::to_string(map.voxel_size) + " is not a size (0 chooses one).");
  }
}

// ---------------------------------------------------------------- voxel sizes

double MaxAbsCoordinate(const std::vector<float>& means) {
  double max_abs = 0;
  for (float v : means) max_abs = std::max(max_abs, std::abs(static_cast<double>(v)));
  return max_abs;
}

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

struct VoxelSizes {
  double field;
  double points;
};

// The field's voxel: map.voxel_size, or twice the typical spacing. The point
// grid's: a power of two near eight times that spacing, so that world <->
// index scaling is exact, and so is a float mean split into voxel + offset and
// joined again; at most 1 where the coordinates allow, because scaling up
// never loses bits (scaling down could, for subnormal coordinates). Throws
// FormatError(label, ...) for a voxel_size that would overflow the indices.
VoxelSizes ChooseVoxelSizes(const std::string& label, const UncertaintyMap& map) {
  const std::vector<float>& means = map.gaussians.means;
  const double spacing = TypicalSpacing(means);
  const double min_size = MinVoxelSize(means);
  VoxelSizes sizes;
  sizes.field = map.voxel_size > 0 ? map.voxel_size : std::max(kFieldVoxelsPerSpacing * spacing, min_size);
  if (sizes.field < min_size) {
    throw FormatError(label, "voxel_size",
                      std::to_string(sizes.field) +
                          " is too small for the scene: voxel indices would overflow int32.");
  }
  sizes.points = std::min(1.0, std::exp2(std::round(std::log2(kPointVoxelsPerSpacing * spacing))));
  while (sizes.points < min_size) sizes.points *= 2;
  return sizes;
}

// ---------------------------------------------------------------- point grid

// Views of the cloud's arrays as OpenVDB point attribute lists (the interface
// of points::PointAttributeVector) without copying them.
struct MeansList {
  using PosType = vdb::Vec3f;
  using value_type = vdb::Vec3f;
  const std::vector<float>& means;
  std::size_t size() const { return means.size() / 3; }
  void getPos(std::size_t n, vdb::Vec3f& xyz) const {
    xyz = vdb::Vec3f(means[3 * n], means[3 * n + 1], means[3 * n + 2]);
  }
};

// Vec3f number n is values[n * pitch + first + 0..2].
struct Vec3List {
  using value_type = vdb::Vec3f;
  const float* values;
  std::size_t pitch;
  std::size_t first;
  void get(vdb::Vec3f& v, std::size_t n) const {
    const float* p = values + n * pitch + first;
    v = vdb::Vec3f(p[0], p[1], p[2]);
  }
  void get(vdb::Vec3f& v, std::size_t n, vdb::Index) const { get(v, n); }
};

// Element m of point n is values[n * stride + m].
struct FloatList {
  using value_type = float;
  const float* values;
  std::size_t stride;
  void get(float& v, std::size_t n) const { v = values[n * stride]; }
  void get(float& v, std::size_t n, vdb::Index m) const { v = values[n * stride + m]; }
};

// Point n's value is n: its original index.
struct IndexList {
  using value_type = std::int32_t;
  void get(std::int32_t& v, std::size_t n) const { v = static_cast<std::int32_t>(n); }
  void get(std::int32_t& v, std::size_t n, vdb::Index) const { get(v, n); }
};

template <typename T, typename List>
void AddAttribute(vdbp::PointDataTree& tree, const vdb::tools::PointIndexTree& index_tree,
                  const std::string& name, const List& list, vdb::Index stride = 1) {
  vdbp::appendAttribute<T, vdbp::NullCodec>(tree, name, T(0), stride);
  vdbp::populateAttribute(tree, index_tree, name, list, stride, /*insertMetadata=*/false);
}

vdbp::PointDataGrid::Ptr BuildPointGrid(const UncertaintyMap& map, double voxel_size) {
  const GaussianCloud& cloud = map.gaussians;
  const auto transform = vdb::math::Transform::createLinearTransform(voxel_size);
  const MeansList means{cloud.means};
  const auto index_grid = vdb::tools::createPointIndexGrid<vdb::tools::PointIndexGrid>(means, *transform);
  // NullCodec keeps positions (and every attribute below) bit exact.
  auto grid = vdbp::createPointDataGrid<vdbp::NullCodec, vdbp::PointDataGrid>(*index_grid, means,
                                                                               *transform);
  vdbp::PointDataTree& tree = grid->tree();
  const auto& index_tree = index_grid->tree();
  AddAttribute<std::int32_t>(tree, index_tree, kIndexAttribute, IndexList{});
  AddAttribute<vdb::Vec3f>(tree, index_tree, kLogScaleAttribute,
                           Vec3List{cloud.log_scales.data(), 3, 0});
  AddAttribute<float>(tree, index_tree, kRotationAttribute,
                      FloatList{cloud.rotations.data(), kRotationStride}, kRotationStride);
  AddAttribute<float>(tree, index_tree, kOpacityAttribute, FloatList{cloud.opacity_logits.data(), 1});
  const int k_count = cloud.num_sh_coefficients();
  for (int k = 0; k < k_count; ++k) {
    AddAttribute<vdb::Vec3f>(tree, index_tree, ShAttribute(k),
                             Vec3List{cloud.sh.data(), static_cast<std::size_t>(3 * k_count),
                                      static_cast<std::size_t>(3 * k)});
  }
  AddAttribute<float>(tree, index_tree, kUncertaintyAttribute, FloatList{map.uncertainty.data(), 1});
  if (!map.information.empty()) {
    AddAttribute<float>(tree, index_tree, kInformationAttribute,
                        FloatList{map.information.data(), 1});
  }
  grid->setName(kPointsGrid);
  return grid;
}

// ---------------------------------------------------------------- field grid

float FieldBackground(const std::vector<float>& uncertainty) {
  return uncertainty.empty() ? 0.0f : *std::max_element(uncertainty.begin(), uncertainty.end());
}

// Each Gaussian splats opacity x trilinear weight into the 8 voxels around
// its mean (the corners of the trilinear cell it lies in, so a query at any
// mean interpolates only voxels it reached); each voxel then holds the
// weighted mean uncertainty. A mean, not a max: near-transparent floaters
// are where the Fisher information is weakest, and a max would let them
// paint over the opaque surface they float near; Eq. 7 weights rendered
// uncertainty by alpha too.
vdb::FloatGrid::Ptr BuildFieldGrid(const UncertaintyMap& map, double voxel_size) {
  const auto transform = vdb::math::Transform::createLinearTransform(voxel_size);
  auto weights = vdb::DoubleGrid::create(0.0);
  auto weighted = vdb::DoubleGrid::create(0.0);
  auto weight_access = weights->getAccessor();
  auto weighted_access = weighted->getAccessor();
  const GaussianCloud& cloud = map.gaussians;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const vdb::Vec3d x = transform->worldToIndex(
        vdb::Vec3d(cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]));
    const vdb::Coord base(static_cast<std::int32_t>(std::floor(x[0])),
                          static_cast<std::int32_t>(std::floor(x[1])),
                          static_cast<std::int32_t>(std::floor(x[2])));
    const vdb::Vec3d f = x - base.asVec3d();
    const double alpha = 1.0 / (1.0 + std::exp(-double{cloud.opacity_logits[i]}));
    const double w = std::max(alpha, kMinFieldWeight);
    for (int corner = 0; corner < 8; ++corner) {
      double t = w;
      vdb::Coord ijk = base;
      for (int a = 0; a < 3; ++a) {
        const bool upper = (corner >> a) & 1;
        t *= upper ? f[a] : 1.0 - f[a];
        ijk[a] += upper;
      }
      if (t <= 0) continue;  // a mean on a voxel plane does not reach the far side
      weight_access.setValue(ijk, weight_access.getValue(ijk) + t);
      weighted_access.setValue(ijk, weighted_access.getValue(ijk) + t * map.uncertainty[i]);
    }
  }
  auto field = vdb::FloatGrid::create(FieldBackground(map.uncertainty));
  auto field_access = field->getAccessor();
  for (auto it = weights->cbeginValueOn(); it; ++it) {
    field_access.setValue(it.getCoord(),
                          static_cast<float>(weighted_access.getValue(it.getCoord()) / *it));
  }
  field->setTransform(transform);
  field->setName(kFieldGrid);
  field->setGridClass(vdb::GRID_FOG_VOLUME);
  return field;
}

// ---------------------------------------------------------------- metadata

vdb::MetaMap MapMetadata(const UncertaintyMap& map) {
  vdb::MetaMap meta;
  meta.insertMeta(kVersionKey, vdb::Int32Metadata(kMapFormatVersion));
  meta.insertMeta(kShDegreeKey, vdb::Int32Metadata(map.gaussians.sh_degree));
  meta.insertMeta(kCountKey, vdb::Int64Metadata(static_cast<std::int64_t>(map.gaussians.size())));
  meta.insertMeta(kNumViewsKey, vdb::Int32Metadata(map.provenance.num_views));
  meta.insertMeta(kLambdaKey, vdb::DoubleMetadata(map.provenance.lambda));
  for (const StringField& field : kStringFields) {
    meta.insertMeta(field.key, vdb::StringMetadata(map.provenance.*field.member));
  }
  return meta;
}

template <typename T>
T RequireMeta(const std::string& path, const vdb::MetaMap& meta, const std::string& key) {
  using MetaT = vdb::TypedMetadata<T>;
  const vdb::Metadata::ConstPtr value = meta[key];
  if (!value) throw FormatError(path, Quoted("metadata", key), "missing.");
  const auto* typed = dynamic_cast<const MetaT*>(value.get());
  if (!typed) {
    throw FormatError(path, Quoted("metadata", key),
                      "has type " + value->typeName() + ", expected " + MetaT::staticTypeName() + ".");
  }
  return typed->value();
}

struct MapHeader {
  int sh_degree = 0;
  std::size_t num_gaussians = 0;
  MapProvenance provenance;
};

// The version first: a newer file gets the version message, not a complaint
// about whatever it changed.
MapHeader ReadHeader(const std::string& path, const vdb::MetaMap& meta) {
  if (!meta[kVersionKey]) {
    throw FormatError(path, Quoted("metadata", kVersionKey),
                      "missing: an OpenVDB file but not a UGS map.");
  }
  const int version = RequireMeta<std::int32_t>(path, meta, kVersionKey);
  if (version != kMapFormatVersion) {
    throw FormatError(path, Quoted("metadata", kVersionKey),
                      "map format version " + std::to_string(version) +
                          " is not supported; this build reads version " +
                          std::to_string(kMapFormatVersion) + ".");
  }
  MapHeader header;
  header.sh_degree = RequireMeta<std::int32_t>(path, meta, kShDegreeKey);
  if (header.sh_degree < 0 || header.sh_degree > 3) {
    throw FormatError(path, Quoted("metadata", kShDegreeKey),
                      std::to_string(header.sh_degree) + " is outside 0..3.");
  }
  const std::int64_t count = RequireMeta<std::int64_t>(path, meta, kCountKey);
  if (count < 0 || count > std::numeric_limits<std::int32_t>::max()) {
    throw FormatError(path, Quoted("metadata", kCountKey),
                      std::to_string(count) + " is outside 0..2^31-1.");
  }
  header.num_gaussians = static_cast<std::size_t>(count);
  header.provenance.num_views = RequireMeta<std::int32_t>(path, meta, kNumViewsKey);
  header.provenance.lambda = RequireMeta<double>(path, meta, kLambdaKey);
  for (const StringField& field : kStringFields) {
    header.provenance.*field.member = RequireMeta<std::string>(path, meta, field.key);
  }
  return header;
}

// ---------------------------------------------------------------- file bytes

void PutLittleEndian(std::string& bytes, std::uint64_t value, int count) {
  for (int b = 0; b < count; ++b) bytes.push_back(static_cast<char>((value >> (8 * b)) & 0xff));
}

std::uint64_t GetLittleEndian(const char* bytes, int count) {
  std::uint64_t value = 0;
  for (int b = 0; b < count; ++b) {
    value |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes[b])) << (8 * b);
  }
  return value;
}

std::string VdbMagic() {
  std::string magic;
  PutLittleEndian(magic, vdb::OPENVDB_MAGIC, kVdbMagicBytes);
  return magic;
}

std::string SystemError(const std::string& what) { return what + ": " + std::strerror(errno); }

std::uint32_t Crc32(std::string_view bytes) {
  uLong crc = crc32(0L, Z_NULL, 0);
  constexpr std::size_t kBlock = std::size_t{1} << 30;  // crc32 takes a uInt length
  for (std::size_t at = 0; at < bytes.size(); at += kBlock) {
    const std::size_t take = std::min(kBlock, bytes.size() - at);
    crc = crc32(crc, reinterpret_cast<const Bytef*>(bytes.data() + at), static_cast<uInt>(take));
  }
  return static_cast<std::uint32_t>(crc);
}

// An input stream buffer over bytes held elsewhere: OpenVDB parses the file
// in place, without the copy an istringstream would make.
class MemoryStreamBuf : public std::streambuf {
 public:
  explicit MemoryStreamBuf(std::string_view bytes) {
    char* begin = const_cast<char*>(bytes.data());  // the get area is only read from
    setg(begin, begin, begin + bytes.size());
  }

 protected:
  pos_type seekoff(off_type offset, std::ios_base::seekdir dir, std::ios_base::openmode which) override {
    const off_type base = dir == std::ios_base::beg   ? 0
                          : dir == std::ios_base::cur ? gptr() - eback()
                                                      : egptr() - eback();
    return seekpos(pos_type(base + offset), which);
  }
  pos_type seekpos(pos_type position, std::ios_base::openmode which) override {
    const off_type at = off_type(position);
    if (!(which & std::ios_base::in) || at < 0 || at > egptr() - eback()) return pos_type(off_type(-1));
    setg(eback(), eback() + at, egptr());
    return position;
  }
};

// Appends the integrity trailer to the OpenVDB file at file_path; errors name path.
void Seal(const std::string& path, const std::string& file_path) {
  const ply::FileBytes content = ply::ReadFileBytes(file_path);
  std::string trailer(kSealMagic, sizeof(kSealMagic));
  PutLittleEndian(trailer, content.size(), 8);
  PutLittleEndian(trailer, Crc32(content), 4);
  std::ofstream file(file_path, std::ios::binary | std::ios::app);
  if (!file.write(trailer.data(), static_cast<std::streamsize>(trailer.size())) || !file.flush()) {
    throw FormatError(path, "file", SystemError("cannot write"));
  }
}

// Proves that bytes (the file at path) are exactly what a writer sealed;
// throws FormatError saying what is wrong otherwise.
void VerifySeal(const std::string& path, std::string_view bytes) {
  if (!bytes.starts_with(VdbMagic())) {
    throw FormatError(path, "file", "not an OpenVDB file (no OpenVDB magic number at its start).");
  }
  const std::string size_text = " (the file holds " + std::to_string(bytes.size()) + " bytes)";
  if (bytes.size() < kVdbMagicBytes + kSealBytes ||
      !bytes.substr(bytes.size() - kSealBytes).starts_with(std::string_view(kSealMagic, sizeof(kSealMagic)))) {
    throw FormatError(path, "file",
                      "truncated, or not written by WriteMapFile: no UGS integrity trailer at its "
                      "end" + size_text + ".");
  }
  const std::string_view content = bytes.substr(0, bytes.size() - kSealBytes);
  const char* trailer = bytes.data() + content.size();
  const std::uint64_t content_bytes = GetLittleEndian(trailer + 8, 8);
  if (content_bytes != content.size()) {
    throw FormatError(path, "file",
                      "the trailer records " + std::to_string(content_bytes) +
                          " bytes of content before it, but " + std::to_string(content.size()) +
                          " are there" + size_text + ".");
  }
  const auto stored_crc = static_cast<std::uint32_t>(GetLittleEndian(trailer + 16, 4));
  const std::uint32_t crc = Crc32(content);
  if (crc != stored_crc) {
    std::ostringstream out;
    out << "corrupt: the content's CRC-32 is " << std::hex << crc << ", the trailer records "
        << stored_crc << ".";
    throw FormatError(path, "file", out.str());
  }
}

// Every choice writes only the field's active voxels (COMPRESS_ACTIVE_MASK):
// lossless, and without it each leaf stores all 512 values.
vdb::Index32 CompressionFlags(MapCompression compression) {
  switch (compression) {
    case MapCompression::kNone: return vdb::io::COMPRESS_ACTIVE_MASK;
    case MapCompression::kZip: return vdb::io::COMPRESS_ZIP | vdb::io::COMPRESS_ACTIVE_MASK;
    case MapCompression::kBlosc: break;
  }
  return vdb::io::COMPRESS_BLOSC | vdb::io::COMPRESS_ACTIVE_MASK;
}

// Writes the grids and metadata of map to file_path and seals the file;
// errors name path.
void WriteSealedFile(const std::string& path, const std::string& file_path, const UncertaintyMap& map,
                     const VoxelSizes& voxel_sizes, const MapWriteOptions& options) {
  Guarded(path, "file", [&] {
    const vdb::GridCPtrVec grids = {BuildPointGrid(map, voxel_sizes.points),
                                    BuildFieldGrid(map, voxel_sizes.field)};
    vdb::io::File file(file_path);
    file.setCompression(CompressionFlags(options.compression));
    file.write(grids, MapMetadata(map));
    file.close();
  });
  Seal(path, file_path);
}

// ---------------------------------------------------------------- reading

// The grids of a verified map file, and its header.
struct OpenMap {
  MapHeader header;
  vdb::GridPtrVecPtr grids;
};

OpenMap OpenMapFile(const std::string& path) {
  InitializeOpenVdb();
  // One read into huge-page-backed memory, then everything is parsed from
  // memory: OpenVDB's reads through an ifstream cost a seek and a read
  // syscall per leaf buffer, and 4 KiB page faults on a fresh buffer cost
  // more than the parsing (see ply::AdviseHugePages).
  const ply::FileBytes bytes = ply::ReadFileBytes(path);
  VerifySeal(path, bytes);
  OpenMap open;
  // The header on its own first (io::File reads no grid on open), so that a
  // file of another version gets the version message even where this build
  // cannot parse its grids.
  Guarded(path, "file", [&] {
    vdb::io::File file(path);
    file.open(/*delayLoad=*/false);
    open.header = ReadHeader(path, *file.getMetadata());
  });
  Guarded(path, "file", [&] {
    MemoryStreamBuf buffer(bytes);
    std::istream in(&buffer);
    open.grids = vdb::io::Stream(in, /*delayLoad=*/false).getGrids();
  });
  return open;
}

// Grid `name` of the file, which must exist and be a GridT.
template <typename GridT>
typename GridT::Ptr FindGrid(const std::string& path, const OpenMap& open, const std::string& name) {
  const std::string what = Quoted("grid", name);
  for (const vdb::GridBase::Ptr& grid : *open.grids) {
    if (!grid || grid->getName() != name) continue;
    if (!grid->isType<GridT>()) {
      throw FormatError(path, what, "has type " + grid->type() + ", expected " + GridT::gridType() + ".");
    }
    return vdb::gridPtrCast<GridT>(grid);
  }
  throw FormatError(path, what, "missing.");
}

// Read handle on one attribute of a leaf, checked for value type and stride.
template <typename T>
std::unique_ptr<vdbp::AttributeHandle<T>> RequireAttribute(const std::string& path,
                                                           const vdbp::PointDataTree::LeafNodeType& leaf,
                                                           const std::string& name,
                                                           vdb::Index stride = 1) {
  const std::size_t position = leaf.attributeSet().find(name);
  if (position == vdbp::AttributeSet::INVALID_POS) {
    throw FormatError(path, Quoted("attribute", name), "missing.");
  }
  const vdbp::AttributeArray& array = leaf.constAttributeArray(position);
  if (!array.hasValueType<T>() || array.stride() != stride || !array.hasConstantStride()) {
    throw FormatError(path, Quoted("attribute", name),
                      "has type " + array.type().first + " with stride " +
                          std::to_string(array.stride()) + ", expected " +
                          vdb::typeNameAsString<T>() + " with stride " + std::to_string(stride) + ".");
  }
  return std::make_unique<vdbp::AttributeHandle<T>>(array);
}

// Every attribute of one leaf.
struct LeafAttributes {
  std::unique_ptr<vdbp::AttributeHandle<vdb::Vec3f>> position;
  std::unique_ptr<vdbp::AttributeHandle<std::int32_t>> index;
  std::unique_ptr<vdbp::AttributeHandle<vdb::Vec3f>> log_scale;
  std::unique_ptr<vdbp::AttributeHandle<float>> rotation;
  std::unique_ptr<vdbp::AttributeHandle<float>> opacity;
  std::vector<std::unique_ptr<vdbp::AttributeHandle<vdb::Vec3f>>> sh;
  std::unique_ptr<vdbp::AttributeHandle<float>> uncertainty;
  std::unique_ptr<vdbp::AttributeHandle<float>> information;  // null: not stored

  LeafAttributes(const std::string& path, const vdbp::PointDataTree::LeafNodeType& leaf,
                 int sh_coefficients)
      : position(RequireAttribute<vdb::Vec3f>(path, leaf, kPositionAttribute)),
        index(RequireAttribute<std::int32_t>(path, leaf, kIndexAttribute)),
        log_scale(RequireAttribute<vdb::Vec3f>(path, leaf, kLogScaleAttribute)),
        rotation(RequireAttribute<float>(path, leaf, kRotationAttribute, kRotationStride)),
        opacity(RequireAttribute<float>(path, leaf, kOpacityAttribute)),
        uncertainty(RequireAttribute<float>(path, leaf, kUncertaintyAttribute)) {
    for (int k = 0; k < sh_coefficients; ++k) {
      sh.push_back(RequireAttribute<vdb::Vec3f>(path, leaf, ShAttribute(k)));
    }
    if (leaf.attributeSet().find(kInformationAttribute) != vdbp::AttributeSet::INVALID_POS) {
      information = RequireAttribute<float>(path, leaf, kInformationAttribute);
    }
  }
};

// Copies the points of the grid into map at their original indices.
class GaussianReader {
 public:
  GaussianReader(const std::string& path, const MapHeader& header, UncertaintyMap& map)
      : path_(path), n_(header.num_gaussians), map_(map), seen_(n_, 0) {
    map_.gaussians.sh_degree = header.sh_degree;
    map_.gaussians.resize(n_);
    map_.uncertainty.assign(n_, 0.0f);
  }

  void Read(const vdbp::PointDataGrid& grid) {
    // Offsets and counts first: every read below then stays inside its leaf.
    std::size_t total = 0;
    for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) {
      leaf->validateOffsets();
      total += leaf->pointCount();
    }
    if (total != n_) {
      Fail("holds " + std::to_string(total) + " points but " + kCountKey + " says " +
           std::to_string(n_) + ".");
    }
    bool first_leaf = true;
    for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) {
      const LeafAttributes attributes(path_, *leaf, map_.gaussians.num_sh_coefficients());
      CheckInformationPresence(attributes, first_leaf);
      first_leaf = false;
      ReadLeaf(*leaf, attributes, grid.transform());
    }
  }

 private:
  [[noreturn]] void Fail(const std::string& message) const {
    throw FormatError(path_, Quoted("grid", kPointsGrid), message);
  }

  // information is optional, but all or nothing.
  void CheckInformationPresence(const LeafAttributes& attributes, bool first_leaf) {
    const bool present = attributes.information != nullptr;
    if (first_leaf) {
      if (present) map_.information.assign(n_, 0.0f);
    } else if (present != !map_.information.empty()) {
      throw FormatError(path_, Quoted("attribute", kInformationAttribute),
                        "present in some leaves of the grid only.");
    }
  }

  void ReadLeaf(const vdbp::PointDataTree::LeafNodeType& leaf, const LeafAttributes& a,
                const vdb::math::Transform& transform) {
    GaussianCloud& cloud = map_.gaussians;
    const std::size_t k_count = a.sh.size();
    vdb::Index begin = 0;
    for (vdb::Index voxel = 0; voxel < vdbp::PointDataTree::LeafNodeType::SIZE; ++voxel) {
      const vdb::Index end = leaf.getValue(voxel);
      const vdb::Vec3d centre = leaf.offsetToGlobalCoord(voxel).asVec3d();
      for (vdb::Index p = begin; p < end; ++p) {
        const std::size_t i = TakeIndex(a.index->get(p));
        const vdb::Vec3d world = transform.indexToWorld(centre + vdb::Vec3d(a.position->get(p)));
        const vdb::Vec3f log_scale = a.log_scale->get(p);
        for (int c = 0; c < 3; ++c) {
          cloud.means[3 * i + c] = static_cast<float>(world[c]);
          cloud.log_scales[3 * i + c] = log_scale[c];
        }
        for (vdb::Index m = 0; m < kRotationStride; ++m) cloud.rotations[4 * i + m] = a.rotation->get(p, m);
        cloud.opacity_logits[i] = a.opacity->get(p);
        for (std::size_t k = 0; k < k_count; ++k) {
          const vdb::Vec3f sh = a.sh[k]->get(p);
          for (int c = 0; c < 3; ++c) cloud.sh[(i * k_count + k) * 3 + c] = sh[c];
        }
        map_.uncertainty[i] = a.uncertainty->get(p);
        if (a.information) map_.information[i] = a.information->get(p);
      }
      begin = end;
    }
  }

  std::size_t TakeIndex(std::int32_t index) {
    if (index < 0 || static_cast<std::size_t>(index) >= n_) {
      throw FormatError(path_, Quoted("attribute", kIndexAttribute),
                        std::to_string(index) + " is outside 0.." + std::to_string(n_ - 1) + ".");
    }
    if (seen_[index]) {
      throw FormatError(path_, Quoted("attribute", kIndexAttribute),
                        "Gaussian " + std::to_string(index) + " appears twice.");
    }
    seen_[index] = 1;
    return static_cast<std::size_t>(index);
  }

  const std::string& path_;
  std::size_t n_;
  UncertaintyMap& map_;
  std::vector<std::uint8_t> seen_;
};

void CheckValues(const std::string& path, const UncertaintyMap& map) {
  if (std::string e = map.gaussians.Validate(); !e.empty()) {
    throw FormatError(path, Quoted("grid", kPointsGrid), e);
  }
  if (std::string e = NonFinite("uncertainty", map.uncertainty); !e.empty()) {
    throw FormatError(path, Quoted("attribute", kUncertaintyAttribute), e);
  }
  if (std::string e = NonFinite("information", map.information); !e.empty()) {
    throw FormatError(path, Quoted("attribute", kInformationAttribute), e);
  }
}

// The field's voxel size, checking what the sampler relies on: a uniform
// linear transform and finite values.
double CheckField(const std::string& path, const vdb::FloatGrid& field) {
  const std::string what = Quoted("grid", kFieldGrid);
  const vdb::math::Transform& transform = field.transform();
  const vdb::Vec3d size = transform.voxelSize();
  if (!transform.isLinear() || !transform.hasUniformScale() || !(size[0] > 0) ||
      !std::isfinite(size[0])) {
    throw FormatError(path, what, "needs a linear transform with uniform, positive voxels.");
  }
  if (!std::isfinite(field.background())) {
    throw FormatError(path, what, "background is not a finite number.");
  }
  for (auto it = field.cbeginValueOn(); it; ++it) {
    if (!std::isfinite(*it)) {
      std::ostringstream out;
      out << "voxel " << it.getCoord() << " holds " << *it << ", not a finite number.";
      throw FormatError(path, what, out.str());
    }
  }
  return size[0];
}

// Trilinear lookup at a world point. A point whose index coordinates leave
// the int32 range (or are NaN) lies in no voxel: it reads the background.
template <typename Accessor>
float SampleField(const Accessor& access, const vdb::FloatGrid& grid, const Eigen::Vector3d& point) {
  const vdb::Vec3d x = grid.transform().worldToIndex(vdb::Vec3d(point.x(), point.y(), point.z()));
  for (int a = 0; a < 3; ++a) {
    if (!(std::abs(x[a]) < kMaxIndexCoordinate)) return grid.background();
  }
  return vdb::tools::BoxSampler::sample(access, x);
}

}  // namespace

// ---------------------------------------------------------------- public API

void WriteMapFile(const std::string& path, const UncertaintyMap& map, const MapWriteOptions& options) {
  ValidateMap(path, map);
  InitializeOpenVdb();
  const VoxelSizes voxel_sizes = ChooseVoxelSizes(path, map);
  const std::string temporary = path + ".partial";
  try {
    WriteSealedFile(path, temporary, map, voxel_sizes, options);
  } catch (...) {
    std::error_code ignored;
    std::filesystem::remove(temporary, ignored);
    throw;
  }
  std::error_code error;
  std::filesystem::rename(temporary, path, error);
  if (error) throw FormatError(path, "file", "cannot move the written file into place: " + error.message());
}

UncertaintyMap ReadMapFile(const std::string& path, UncertaintyField* field) {
  OpenMap open = OpenMapFile(path);
  UncertaintyMap map;
  map.provenance = open.header.provenance;
  const auto points = FindGrid<vdbp::PointDataGrid>(path, open, kPointsGrid);
  Guarded(path, Quoted("grid", kPointsGrid),
          [&] { GaussianReader(path, open.header, map).Read(*points); });
  CheckValues(path, map);
  const auto field_grid = FindGrid<vdb::FloatGrid>(path, open, kFieldGrid);
  map.voxel_size = CheckField(path, *field_grid);
  if (field) *field = UncertaintyField(std::make_shared<const UncertaintyField::Grid>(field_grid));
  return map;
}

bool IsMapFile(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::string magic(kVdbMagicBytes, '\0');
  return file.read(magic.data(), kVdbMagicBytes) && magic == VdbMagic();
}

UncertaintyField::UncertaintyField() = default;

UncertaintyField::UncertaintyField(std::shared_ptr<const Grid> grid) : grid_(std::move(grid)) {}

UncertaintyField UncertaintyField::Load(const std::string& path) {
  OpenMap open = OpenMapFile(path);
  const auto grid = FindGrid<vdb::FloatGrid>(path, open, kFieldGrid);
  CheckField(path, *grid);
  return UncertaintyField(std::make_shared<const Grid>(grid));
}

UncertaintyField UncertaintyField::Build(const UncertaintyMap& map) {
  const std::string label = "(in-memory map)";
  ValidateMap(label, map);
  InitializeOpenVdb();
  const VoxelSizes voxel_sizes = ChooseVoxelSizes(label, map);
  return UncertaintyField(std::make_shared<const Grid>(Grid{BuildFieldGrid(map, voxel_sizes.field)}));
}

float UncertaintyField::At(const Eigen::Vector3d& point_in_world) const {
  if (!grid_) return 0.0f;
  // An unsafe (unregistered) accessor per call: no shared mutable state, so
  // concurrent queries need no lock.
  return SampleField(grid_->grid->getConstUnsafeAccessor(), *grid_->grid, point_in_world);
}

std::vector<float> UncertaintyField::At(const std::vector<Eigen::Vector3d>& points_in_world) const {
  std::vector<float> values(points_in_world.size(), 0.0f);
  if (!grid_) return values;
  const auto access = grid_->grid->getConstUnsafeAccessor();
  for (std::size_t i = 0; i < points_in_world.size(); ++i) {
    values[i] = SampleField(access, *grid_->grid, points_in_world[i]);
  }
  return values;
}

double UncertaintyField::voxel_size() const {
  return grid_ ? grid_->grid->transform().voxelSize()[0] : 0.0;
}

std::size_t UncertaintyField::active_voxels() const {
  return grid_ ? static_cast<std::size_t>(grid_->grid->activeVoxelCount()) : 0;
}

float UncertaintyField::background() const { return grid_ ? grid_->grid->background() : 0.0f; }

}  // namespace ugs
