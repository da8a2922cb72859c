// The map file (layout: docs/map-format.md): writing, reading and the checks
// in between. The grids, the metadata, the voxel sizes and the integrity
// trailer each have a file of their own (map_file_*.cc).
#include "ugs/formats/map_file.h"

#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <string_view>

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
  if (!map.retrieval.empty()) {
    if (std::string e = map.retrieval.Validate(); !e.empty()) throw FormatError(label, "retrieval", e);
  }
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
    vdb::GridCPtrVec grids = {BuildPointGrid(map, layout.voxel_sizes.points),
                              BuildFieldGrid(layout.samples, map.uncertainty, layout.voxel_sizes.field)};
    if (!map.retrieval.empty()) grids.push_back(BuildRetrievalGrid(map.retrieval));
    vdb::io::File file(file_path);
    file.setCompression(CompressionFlags(options.compression));
    file.write(grids, MapMetadata(map));
    file.close();
  });
  Seal(path, file_path);
}

// An io::Archive that lends its protected header reader.
class HeaderReader : public vdb::io::Archive {
 public:
  using vdb::io::Archive::readHeader;
};

// The file-level metadata, parsed from the verified bytes exactly as
// io::File::open and io::Stream parse it (header, then the MetaMap), without
// reading a grid. Never from the disk again: the bytes the seal proved are the
// only bytes parsed, so a file replaced after the check cannot slip through.
// OpenVDB's MetaMap::readMeta sizes each string from a 32-bit length it
// reads (up to 4 GiB each) and trusts every value's recorded size. So the
// entries are walked first, every length against the bytes left, and only the
// value types a map file holds are admitted, each of exactly its size: the
// walk then consumes exactly what OpenVDB's parse will.
void CheckMetadataLengths(const std::string& path, std::string_view bytes) {
  static const std::pair<std::string_view, std::uint32_t> kTypes[] = {
      {"bool", 1}, {"int32", 4}, {"int64", 8}, {"float", 4}, {"double", 8}, {"string", 0}};
  std::size_t pos = 0;
  const auto fail = [&](const std::string& what) {
    throw FormatError(path, "metadata", what + " at byte " + std::to_string(pos) + " of the metadata");
  };
  const auto length = [&](const char* what) {
    if (bytes.size() - pos < 4) fail(std::string("truncated before the ") + what);
    std::uint32_t n = 0;
    for (int i = 3; i >= 0; --i) n = (n << 8) | static_cast<unsigned char>(bytes[pos + i]);
    pos += 4;
    if (n > bytes.size() - pos) {
      fail(std::string(what) + " of " + std::to_string(n) + " bytes, but only " + std::to_string(bytes.size() - pos) +
           " remain");
    }
    return n;
  };
  const std::uint32_t count = length("entry count");  // each entry takes at least 12 bytes
  for (std::uint32_t i = 0; i < count; ++i) {
    pos += length("key");
    const std::uint32_t type_bytes = length("type name");
    const std::string_view type = bytes.substr(pos, type_bytes);
    pos += type_bytes;
    const std::uint32_t value_bytes = length("value");
    const auto known = std::find_if(std::begin(kTypes), std::end(kTypes), [&](const auto& t) { return t.first == type; });
    if (known == std::end(kTypes)) fail("value type \"" + std::string(type.substr(0, 40)) + "\" is not one a map file holds");
    if (known->second != 0 && value_bytes != known->second) {
      fail("a " + std::string(type) + " value of " + std::to_string(value_bytes) + " bytes");
    }
    pos += value_bytes;
  }
  // The grid count and the first grid's descriptor follow: its name, type
  // and instance parent are three more strings OpenVDB sizes from their
  // lengths (later descriptors lie behind grid data this walk cannot parse).
  if (bytes.size() - pos < 4) fail("truncated before the grid count");
  std::uint32_t grids = 0;
  for (int i = 3; i >= 0; --i) grids = (grids << 8) | static_cast<unsigned char>(bytes[pos + i]);
  pos += 4;
  if (static_cast<std::int32_t>(grids) <= 0) return;
  for (const char* what : {"grid name", "grid type", "grid instance parent"}) pos += length(what);
}

vdb::MetaMap::Ptr ReadFileMetadata(const std::string& path, std::string_view bytes) {
  MemoryStreamBuf buffer(bytes);
  std::istream in(&buffer);
  HeaderReader header;
  header.readHeader(in);
  const std::streamoff header_bytes = in.tellg();
  if (header_bytes < 0 || static_cast<std::size_t>(header_bytes) > bytes.size()) {
    throw FormatError(path, "file", "OpenVDB header runs past the end of the file");
  }
  if (header.fileVersion() < vdb::OPENVDB_FILE_VERSION_GRID_INSTANCING) {
    throw FormatError(path, "file", "OpenVDB file format " + std::to_string(header.fileVersion()) +
                                        " predates every map version (written by OpenVDB 10, format 224)");
  }
  CheckMetadataLengths(path, bytes.substr(static_cast<std::size_t>(header_bytes)));
  auto stream_metadata = std::make_shared<vdb::io::StreamMetadata>();
  vdb::io::setStreamMetadataPtr(in, stream_metadata, /*transfer=*/false);
  vdb::io::setVersion(in, header.libraryVersion(), header.fileVersion());
  vdb::io::setDataCompression(in, header.compression());
  auto metadata = std::make_shared<vdb::MetaMap>();
  metadata->readMeta(in);
  return metadata;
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
    open.shape = ReadMapMetadata(path, *ReadFileMetadata(path, bytes), &open.version, &open.map);
  });
  Guarded(path, "file", [&] {
    MemoryStreamBuf buffer(bytes);
    std::istream in(&buffer);
    open.grids = vdb::io::Stream(in, /*delayLoad=*/false).getGrids();
  });
  return open;
}

// Grid `name` of the file, which must be a GridT; nullptr when absent.
template <typename GridT>
typename GridT::Ptr FindOptionalGrid(const std::string& path, const OpenMap& open, const std::string& name) {
  for (const vdb::GridBase::Ptr& grid : *open.grids) {
    if (!grid || grid->getName() != name) continue;
    if (!grid->isType<GridT>()) {
      throw FormatError(path, Quoted("grid", name),
                        "has type " + grid->type() + ", expected " + GridT::gridType() + ".");
    }
    return vdb::gridPtrCast<GridT>(grid);
  }
  return nullptr;
}

// Grid `name` of the file, which must exist and be a GridT.
template <typename GridT>
typename GridT::Ptr FindGrid(const std::string& path, const OpenMap& open, const std::string& name) {
  if (auto grid = FindOptionalGrid<GridT>(path, open, name)) return grid;
  throw FormatError(path, Quoted("grid", name), "missing.");
}

// The retrieval index, where the metadata has one; a grid of views without
// it is an inconsistent file.
RetrievalIndex ReadRetrieval(const std::string& path, const OpenMap& open) {
  const auto grid = FindOptionalGrid<vdbp::PointDataGrid>(path, open, kRetrievalGrid);
  if (open.shape.retrieval.empty()) {
    if (grid) throw FormatError(path, Quoted("grid", kRetrievalGrid), "present, but the metadata has no \"ugs_retrieval\".");
    return {};
  }
  return Guarded(path, Quoted("grid", kRetrievalGrid),
                 [&] { return ReadRetrievalIndex(path, open.shape.retrieval, grid.get()); });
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
  // The field serves point queries (inspect, tools); the runtime reads the
  // per-element arrays only, so its voxels are checked where it is asked for.
  const auto field_grid = FindGrid<vdb::FloatGrid>(path, open, kFieldGrid);
  map.voxel_size = field ? CheckField(path, *field_grid) : CheckFieldTransform(path, *field_grid);
  map.retrieval = ReadRetrieval(path, open);
  if (field) {
    *field = UncertaintyField(std::make_shared<const UncertaintyField::Grid>(UncertaintyField::Grid{field_grid}));
  }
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
  return UncertaintyField(std::make_shared<const Grid>(Grid{grid}));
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
