// The map file (layout: docs/map-format.md): writing, reading and the checks
// in between. The grids, the metadata, the voxel sizes and the integrity
// trailer each have a file of their own (map_file_*.cc).
#include "ugs/formats/map_file.h"

#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>

#include "map_file_grids.h"
#include "map_file_seal.h"
#include "map_file_voxels.h"
#include "ply_header.h"  // whole-file reads into huge-page-backed memory

namespace ugs {
namespace {

using namespace map_internal;

void InitializeOpenVdb() {
  static std::once_flag once;
  std::call_once(once, [] { vdb::initialize(); });
}

std::string SizeMismatch(const char* name, std::size_t size, std::size_t n, const char* elements) {
  return std::string(name) + " holds " + std::to_string(size) + " values but the map has " + std::to_string(n) + " " +
         elements + ".";
}

// Throws FormatError(label, array, ...) for the first array of map with a
// wrong size or a non-finite value.
void ValidateMap(const std::string& label, const UncertaintyMap& map) {
  const bool scaffold = KindOf(map.model) == SplatModelKind::kScaffoldGs;
  const char* model_name = scaffold ? "scaffold-gs model" : "gaussians";
  if (std::string e = ValidateSplatModel(map.model); !e.empty()) throw FormatError(label, model_name, e);
  const std::size_t points = scaffold ? std::get<ScaffoldGsModel>(map.model).num_anchors()
                                      : std::get<GaussianCloud>(map.model).size();
  if (points > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max())) {
    throw FormatError(label, model_name, std::to_string(points) + " points exceed int32 indices.");
  }
  const std::size_t n = NumElements(map.model);
  const char* elements = scaffold ? "neural Gaussians" : "Gaussians";
  if (!map.uncertainty.empty() && map.uncertainty.size() != n) {
    throw FormatError(label, "uncertainty",
                      SizeMismatch("uncertainty", map.uncertainty.size(), n, elements) + " (leave it empty for none)");
  }
  if (!map.information.empty() && map.information.size() != n) {
    throw FormatError(label, "information",
                      SizeMismatch("information", map.information.size(), n, elements) + " (leave it empty for none)");
  }
  if (std::string e = NonFinite("uncertainty", map.uncertainty); !e.empty()) throw FormatError(label, "uncertainty", e);
  if (std::string e = NonFinite("information", map.information); !e.empty()) throw FormatError(label, "information", e);
  if (!std::isfinite(map.voxel_size) || map.voxel_size < 0) {
    throw FormatError(label, "voxel_size", std::to_string(map.voxel_size) + " is not a size (0 chooses one).");
  }
}

const std::vector<float>& PointPositions(const SplatModel& model) {
  if (const auto* scaffold = std::get_if<ScaffoldGsModel>(&model)) return scaffold->anchors;
  return std::get<GaussianCloud>(model).means;
}

struct Layout {
  FieldSamples samples;
  VoxelSizes voxel_sizes;
};

Layout ChooseLayout(const std::string& label, const UncertaintyMap& map) {
  Layout layout;
  layout.samples = FieldSamplesOf(map.model);
  const std::vector<float>& grid_points = PointPositions(map.model);
  // Explicit maps splat their means: the same points, one spacing estimate.
  const bool same = KindOf(map.model) == SplatModelKind::kGaussians;
  layout.voxel_sizes =
      ChooseVoxelSizes(label, grid_points, same ? grid_points : layout.samples.points, map.voxel_size);
  return layout;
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
                     const Layout& layout, const MapWriteOptions& options) {
  Guarded(path, "file", [&] {
    const vdb::GridCPtrVec grids = {BuildPointGrid(map, layout.voxel_sizes.points),
                                    BuildFieldGrid(layout.samples, map.uncertainty, layout.voxel_sizes.field)};
    vdb::io::File file(file_path);
    file.setCompression(CompressionFlags(options.compression));
    file.write(grids, MapMetadata(map));
    file.close();
  });
  Seal(path, file_path);
}

// The grids of a verified map file, and what its metadata says.
struct OpenMap {
  UncertaintyMap map;  // model kind, config, MLPs and provenance; arrays not yet read
  GridShape shape;
  int version = 0;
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
  // The metadata on its own first (io::File reads no grid on open), so that a
  // file of another version gets the version message even where this build
  // cannot parse its grids.
  Guarded(path, "file", [&] {
    vdb::io::File file(path);
    file.open(/*delayLoad=*/false);
    open.shape = ReadMapMetadata(path, *file.getMetadata(), &open.version, &open.map);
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

void CheckValues(const std::string& path, const char* grid_name, const UncertaintyMap& map) {
  if (std::string e = ValidateSplatModel(map.model); !e.empty()) throw FormatError(path, Quoted("grid", grid_name), e);
  if (std::string e = NonFinite("uncertainty", map.uncertainty); !e.empty()) {
    throw FormatError(path, Quoted("attribute", kUncertaintyAttribute), e);
  }
  if (std::string e = NonFinite("information", map.information); !e.empty()) {
    throw FormatError(path, Quoted("attribute", kInformationAttribute), e);
  }
}

}  // namespace

void WriteMapFile(const std::string& path, const UncertaintyMap& map, const MapWriteOptions& options) {
  ValidateMap(path, map);
  InitializeOpenVdb();
  const Layout layout = ChooseLayout(path, map);
  const std::string temporary = path + ".partial";
  try {
    WriteSealedFile(path, temporary, map, layout, options);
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
  UncertaintyMap& map = open.map;
  const char* grid_name = PointGridName(KindOf(map.model));
  const auto points = FindGrid<vdbp::PointDataGrid>(path, open, grid_name);
  Guarded(path, Quoted("grid", grid_name), [&] { ReadPointGrid(path, *points, open.shape, &map); });
  CheckValues(path, grid_name, map);
  const auto field_grid = FindGrid<vdb::FloatGrid>(path, open, kFieldGrid);
  map.voxel_size = CheckField(path, *field_grid);
  if (field) *field = UncertaintyField(std::make_shared<const UncertaintyField::Grid>(field_grid));
  return std::move(map);
}

bool IsMapFile(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::string magic(kVdbMagicBytes, '\0');
  return file.read(magic.data(), kVdbMagicBytes) && magic == VdbMagic();
}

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
  const Layout layout = ChooseLayout(label, map);
  return UncertaintyField(
      std::make_shared<const Grid>(Grid{BuildFieldGrid(layout.samples, map.uncertainty, layout.voxel_sizes.field)}));
}

}  // namespace ugs
