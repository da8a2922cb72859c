// The map file's grids, built from and read into an UncertaintyMap
// (docs/map-format.md): the point grid of an explicit map ("gaussians"), of a
// Scaffold-GS map ("anchors"), and the uncertainty field. Internal to
// ugs_formats_map; the only header of the project that includes OpenVDB.
#pragma once

#include <openvdb/openvdb.h>
#include <openvdb/points/PointConversion.h>
#include <openvdb/points/PointDataGrid.h>
#include <openvdb/tools/PointIndexGrid.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "finite_values.h"
#include "ugs/formats/error.h"
#include "ugs/formats/map_file.h"

namespace ugs {

struct UncertaintyField::Grid {
  openvdb::FloatGrid::ConstPtr grid;
};

}  // namespace ugs

namespace ugs::map_internal {

namespace vdb = openvdb;
namespace vdbp = openvdb::points;

inline constexpr char kGaussiansGrid[] = "gaussians";
inline constexpr char kAnchorsGrid[] = "anchors";
inline constexpr char kFieldGrid[] = "uncertainty";

inline constexpr char kPositionAttribute[] = "P";  // OpenVDB's name: tools expect it
inline constexpr char kIndexAttribute[] = "index";
inline constexpr char kUncertaintyAttribute[] = "uncertainty";
inline constexpr char kInformationAttribute[] = "information";

inline std::string Quoted(const std::string& kind, const std::string& name) {
  return kind + " \"" + name + "\"";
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

// "<name>[i] is <value>, not a finite number.", or empty.
inline std::string NonFinite(const std::string& name, const std::vector<float>& values) {
  return formats_internal::FirstNonFinite(name, values);
}

// What the readers check the grids against (from the metadata).
struct GridShape {
  std::size_t num_points = 0;  // Gaussians or anchors
  int sh_degree = 0;           // explicit maps
  ScaffoldGsConfig scaffold;   // Scaffold-GS maps
  bool has_uncertainty = true;
  std::string retrieval;  // the retrieval index's metadata text; empty: none
};

// ---- point grids (map_file_points.cc): "gaussians" or "anchors", by model.
vdbp::PointDataGrid::Ptr BuildPointGrid(const UncertaintyMap& map, double voxel_size);
// Fills map->model's arrays (whose kind and config the caller has set from
// the metadata), map->uncertainty and map->information from the grid.
void ReadPointGrid(const std::string& path, const vdbp::PointDataGrid& grid, const GridShape& shape,
                   UncertaintyMap* map);
// The grid's point count (its leaves' offsets validated) against
// shape.num_points, before anything is sized by the metadata.
void CheckPointCount(const std::string& path, const vdbp::PointDataGrid& grid, const GridShape& shape);
// The name of the point grid of a model kind.
const char* PointGridName(SplatModelKind kind);

// ---- the uncertainty field (map_file_field.cc).
// The points the field is splatted from and their weights: Gaussian means
// with their opacity, or a Scaffold-GS map's neural-Gaussian centres
// (anchor + offset * exp(scaling)) with weight 1 (their opacity depends on
// the view). Both NumElements(map.model) long.
struct FieldSamples {
  std::vector<float> points;   // 3 per element
  std::vector<float> weights;  // 1 per element
};
FieldSamples FieldSamplesOf(const SplatModel& model);
vdb::FloatGrid::Ptr BuildFieldGrid(const FieldSamples& samples, const std::vector<float>& uncertainty,
                                   double voxel_size);
// The field's voxel size, after checking what the sampler relies on.
// The field's voxel size, from its transform (linear, uniform, positive).
double CheckFieldTransform(const std::string& path, const vdb::FloatGrid& field);
// CheckFieldTransform, then the background and every active voxel finite.
double CheckField(const std::string& path, const vdb::FloatGrid& field);

// ---- the retrieval index (map_file_retrieval.cc): grid "retrieval_views",
// one point per view at its camera centre, and the metadata key
// "ugs_retrieval" (recipe, vocabulary, view names).
inline constexpr char kRetrievalGrid[] = "retrieval_views";
inline constexpr char kRetrievalKey[] = "ugs_retrieval";
vdbp::PointDataGrid::Ptr BuildRetrievalGrid(const RetrievalIndex& index);
std::string RetrievalMetadata(const RetrievalIndex& index);
// The index from its metadata text and grid (nullptr: missing, an error);
// every failure a FormatError naming the key, the grid or the attribute.
RetrievalIndex ReadRetrievalIndex(const std::string& path, const std::string& metadata,
                                  const vdbp::PointDataGrid* grid);

// ---- metadata (map_file_metadata.cc).
vdb::MetaMap MapMetadata(const UncertaintyMap& map);
// The version first; then every key of that version, with its type. Sets
// map->model's kind (and, for Scaffold-GS, its config and MLPs) and
// map->provenance; returns what the point grid must hold.
GridShape ReadMapMetadata(const std::string& path, const vdb::MetaMap& meta, int* version, UncertaintyMap* map);

}  // namespace ugs::map_internal
