// The map file: the one file the runtime (ugs-loc) loads. An OpenVDB file
// holding the map's Gaussians (an explicit cloud, or a Scaffold-GS model's
// anchors and MLPs), the per-element uncertainty when the map was baked, a
// sparse voxel field of that uncertainty for point queries, and where it all
// came from. Layout and rationale: docs/map-format.md.
//
// OpenVDB stays behind this header (it is heavy to compile): callers see
// plain arrays and Eigen points.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "ugs/formats/retrieval_index.h"
#include "ugs/formats/splat_model.h"

namespace ugs {

// Bumped whenever a reader of the previous version would misread a new file.
// Version 2 added Scaffold-GS models and maps without uncertainty; version 1
// files (explicit Gaussians, always baked) still read.
inline constexpr int kMapFormatVersion = 2;
inline constexpr int kOldestReadableMapFormatVersion = 1;

// Where the map came from and how its uncertainty was computed; stored as file
// metadata so that a map file explains itself.
struct MapProvenance {
  std::string source;         // input map path
  std::string source_format;  // e.g. "inria-ply"
  int num_views = 0;          // training views summed into the Fisher information
  std::string cameras;        // camera set path
  std::string parameter_set;  // parameters the information covers, e.g. "mean,log_scale"
  std::string output;         // rendered output the likelihood is on: rgb | depth | rgb+depth
  double lambda = 0;          // damping of variance = 1 / (information + lambda)
  std::string uncertainty_definition;  // one sentence: what `uncertainty` is
  std::string created_by;              // "ugs-map <version>"
  std::string created_at;              // ISO 8601 time
  // Scaffold-GS: the mean fraction of neural Gaussians kept (opacity > 0) at
  // the views the information was summed over; -1 when not measured.
  double kept_fraction = -1;

  bool operator==(const MapProvenance&) const = default;
};

struct UncertaintyMap {
  SplatModel model;
  // Per element (NumElements(model): Gaussians, or neural Gaussians a * k + j):
  std::vector<float> uncertainty;  // the baked scalar (higher: less certain); empty: not baked
  std::vector<float> information;  // e.g. the Fisher trace; empty: not stored
  // Edge of the uncertainty field's voxels, world units; 0 when writing: chosen
  // from the Gaussians' spacing (docs/map-format.md). ReadMapFile fills in the
  // stored value.
  double voxel_size = 0;
  MapProvenance provenance;
  // Global descriptors of the training views, for localization without a
  // prior (ugs/retrieval/retrieval.h); empty: the map has none.
  RetrievalIndex retrieval;
};

enum class MapCompression {
  kNone,   // raw buffers (of the field, its active voxels only)
  kBlosc,  // blosc (lz4) on every buffer: the smallest file, loads as fast as kNone
  kZip,    // zlib on the voxel field only (OpenVDB compresses no point attributes with zip)
};

struct MapWriteOptions {
  MapCompression compression = MapCompression::kBlosc;
};

class UncertaintyField;

// Writes map to path (via a temporary file renamed into place, so a failed
// write never leaves a partial map under path). Throws FormatError naming path
// and the array when an array has the wrong size or a non-finite value.
void WriteMapFile(const std::string& path, const UncertaintyMap& map,
                  const MapWriteOptions& options = {});

// Reads a map written by WriteMapFile (this version or an older readable one),
// restoring the Gaussians' (or anchors') original order. Throws FormatError
// naming path and what is wrong for a file that is not a map, of an unknown
// format version, truncated, corrupt, or inconsistent. field, if given,
// receives the file's uncertainty field (no second read), whose every voxel
// is then checked; without it only the field's transform is (the runtime
// uses the per-element arrays, never the field).
UncertaintyMap ReadMapFile(const std::string& path, UncertaintyField* field = nullptr);

// True when path starts with the OpenVDB magic number: a cheap sniff to tell a
// map file from a splat file. ReadMapFile still checks it is a UGS map.
bool IsMapFile(const std::string& path);

// Point queries into the sparse voxel uncertainty field. Immutable; copies
// share the grid; At may be called from any number of threads at once.
class UncertaintyField {
 public:
  // An empty field: every query reads 0.
  UncertaintyField();

  // The field of a map file, after ReadMapFile's checks of the file, its
  // version and the field grid (the Gaussians are not checked or kept).
  static UncertaintyField Load(const std::string& path);
  // The field WriteMapFile would store for map (an empty field when the map
  // has no uncertainty); a bad map throws FormatError as WriteMapFile does,
  // naming the file "(in-memory map)".
  static UncertaintyField Build(const UncertaintyMap& map);

  // Trilinear interpolation of the voxel values at a world point. Voxels
  // without a Gaussian nearby read background(), so empty space reads as
  // uncertain as the least certain Gaussian. (A Scaffold-GS map's field is
  // splatted from its neural Gaussians' centres, which do not depend on the
  // view.)
  float At(const Eigen::Vector3d& point_in_world) const;
  // At for many points, sharing one accessor's cache of the last tree nodes
  // visited (pays off for spatially coherent points).
  std::vector<float> At(const std::vector<Eigen::Vector3d>& points_in_world) const;

  double voxel_size() const;
  std::size_t active_voxels() const;
  // Value of every voxel that no Gaussian reaches: the largest uncertainty.
  float background() const;

 private:
  struct Grid;  // the OpenVDB grid, defined in map_file.cc
  friend UncertaintyMap ReadMapFile(const std::string& path, UncertaintyField* field);

  explicit UncertaintyField(std::shared_ptr<const Grid> grid);

  std::shared_ptr<const Grid> grid_;
};

}  // namespace ugs
