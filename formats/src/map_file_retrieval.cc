// The retrieval index in the map file (docs/map-format.md, "Retrieval
// index"): the per-view arrays in grid "retrieval_views" (one point per view
// at its camera centre, so any OpenVDB viewer shows where the views were
// taken), the recipe, vocabulary and view names as JSON in the metadata key
// "ugs_retrieval" (the vocabulary is a few thousand floats, exact as JSON).
#include <nlohmann/json.hpp>

#include <cmath>

#include "map_file_grids.h"
#include "map_file_point_grid.h"
#include "ugs/formats/pose.h"

namespace ugs::map_internal {
namespace {

using Json = nlohmann::json;

constexpr char kPoseAttribute[] = "cam_from_world";    // double x 7: qw qx qy qz tx ty tz
constexpr char kIntrinsicsAttribute[] = "intrinsics";  // double x 4: fx fy cx cy
constexpr char kSizeAttribute[] = "image_size";        // int32 x 2: width height
constexpr char kDescriptorAttribute[] = "descriptor";  // float x K*D
// A view count the metadata may claim before the grid has confirmed it.
constexpr std::size_t kMaxViews = std::size_t{1} << 24;


[[noreturn]] void FailKey(const std::string& path, const std::string& where, const std::string& message) {
  throw FormatError(path, Quoted("metadata", kRetrievalKey) + (where.empty() ? "" : " at " + where), message);
}

const Json& Field(const std::string& path, const Json& object, const char* name) {
  if (!object.is_object() || !object.contains(name)) FailKey(path, "", std::string("missing \"") + name + "\".");
  return object.at(name);
}

int IntField(const std::string& path, const Json& object, const char* name) {
  const Json& v = Field(path, object, name);
  if (!v.is_number_integer()) FailKey(path, name, "not an integer.");
  return v.get<int>();
}

std::string StringField(const std::string& path, const Json& object, const char* name) {
  const Json& v = Field(path, object, name);
  if (!v.is_string()) FailKey(path, name, "not a string.");
  return v.get<std::string>();
}

}  // namespace

std::string RetrievalMetadata(const RetrievalIndex& index) {
  Json names = Json::array();
  for (const RetrievalView& view : index.views) names.push_back(view.name);
  return Json{{"recipe", index.recipe},
              {"source", index.source},
              {"working_width", index.working_width},
              {"num_words", index.num_words},
              {"feature_dim", index.feature_dim},
              {"num_views", index.views.size()},
              {"view_names", names},
              {"vocabulary", index.vocabulary}}
      .dump();
}

vdbp::PointDataGrid::Ptr BuildRetrievalGrid(const RetrievalIndex& index) {
  std::vector<float> centres;
  std::vector<double> poses, intrinsics;
  std::vector<std::int32_t> sizes;
  for (const RetrievalView& view : index.views) {
    const Eigen::Vector3d c = CameraCentreInWorld(view.cam_from_world);
    centres.insert(centres.end(), {float(c.x()), float(c.y()), float(c.z())});
    const Eigen::Quaterniond& q = view.cam_from_world.rotation;
    const Eigen::Vector3d& t = view.cam_from_world.translation;
    poses.insert(poses.end(), {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()});
    intrinsics.insert(intrinsics.end(), {view.camera.fx, view.camera.fy, view.camera.cx, view.camera.cy});
    sizes.insert(sizes.end(), {view.camera.width, view.camera.height});
  }
  // The centres only place the points for viewers (the poses are stored
  // exactly beside them): a unit voxel is as good as any.
  GridBuilder b(centres, 1.0, kRetrievalGrid);
  b.AddValues(kPoseAttribute, poses, 7);
  b.AddValues(kIntrinsicsAttribute, intrinsics, 4);
  b.AddValues(kSizeAttribute, sizes, 2);
  // Half floats (OpenVDB's TruncateCodec): half the bytes, and a cosine
  // between two descriptors moves by about 1e-3 at most, far below the gaps
  // that rank views (docs/retrieval.md).
  b.AddValues<float, vdbp::TruncateCodec>(kDescriptorAttribute, index.descriptors, index.descriptor_dim());
  return b.grid();
}

RetrievalIndex ReadRetrievalIndex(const std::string& path, const std::string& metadata,
                                  const vdbp::PointDataGrid* grid) {
  Json j;
  try {
    j = Json::parse(metadata);
  } catch (const Json::exception& e) {
    FailKey(path, "", std::string("not valid JSON: ") + e.what());
  }
  RetrievalIndex index;
  index.recipe = StringField(path, j, "recipe");
  if (index.recipe != kVladRootSiftRecipe) {
    FailKey(path, "recipe", "\"" + index.recipe + "\" is not a descriptor this build computes (\"" +
                                kVladRootSiftRecipe + "\"): rebake the map with this build's ugs-map.");
  }
  index.source = StringField(path, j, "source");
  index.working_width = IntField(path, j, "working_width");
  index.num_words = IntField(path, j, "num_words");
  index.feature_dim = IntField(path, j, "feature_dim");
  const Json& count = Field(path, j, "num_views");
  if (!count.is_number_unsigned() || count.get<std::size_t>() == 0 || count.get<std::size_t>() > kMaxViews) {
    FailKey(path, "num_views", "not a view count in 1.." + std::to_string(kMaxViews) + ".");
  }
  const std::size_t n = count.get<std::size_t>();
  const Json& names = Field(path, j, "view_names");
  if (!names.is_array() || names.size() != n) FailKey(path, "view_names", "not an array of num_views names.");
  const Json& words = Field(path, j, "vocabulary");
  if (!words.is_array()) FailKey(path, "vocabulary", "not an array.");
  index.vocabulary.reserve(words.size());
  for (const Json& x : words) {
    if (!x.is_number()) FailKey(path, "vocabulary", "holds a value that is not a number.");
    index.vocabulary.push_back(static_cast<float>(x.get<double>()));
  }
  if (index.num_words < 1 || index.feature_dim < 1 || index.vocabulary.size() != index.descriptor_dim()) {
    FailKey(path, "vocabulary", std::to_string(index.vocabulary.size()) + " values are not num_words x feature_dim.");
  }
  if (!grid) throw FormatError(path, Quoted("grid", kRetrievalGrid), "missing, but the metadata has an index.");

  // The grid's own point count first: nothing below is sized by a count the
  // grid does not hold.
  GridShape shape;
  shape.num_points = n;
  CheckPointCount(path, *grid, shape);
  index.views.resize(n);
  for (std::size_t v = 0; v < n; ++v) {
    if (!names[v].is_string()) FailKey(path, "view_names", "holds a value that is not a string.");
    index.views[v].name = names[v].get<std::string>();
  }
  const std::size_t dim = index.descriptor_dim();
  PointGridWalker(path, kRetrievalGrid, n).Walk(*grid, [&](const auto& leaf) {
    auto pose = RequireAttribute<double>(path, leaf, kPoseAttribute, 7);
    auto intrinsics = RequireAttribute<double>(path, leaf, kIntrinsicsAttribute, 4);
    auto size = RequireAttribute<std::int32_t>(path, leaf, kSizeAttribute, 2);
    auto descriptor = RequireAttribute<float>(path, leaf, kDescriptorAttribute, static_cast<vdb::Index>(dim));
    // Sized only once the grid's attribute has shown the metadata's stride
    // (every leaf shares one attribute layout): what OpenVDB already holds.
    if (index.descriptors.empty()) index.descriptors.assign(n * dim, 0.f);
    return [&index, dim, pose = std::move(pose), intrinsics = std::move(intrinsics), size = std::move(size),
            descriptor = std::move(descriptor)](vdb::Index p, std::size_t i, const vdb::Vec3d&) {
      RetrievalView& view = index.views[i];
      const auto d = [&](const auto& handle, int m) { return handle->get(p, static_cast<vdb::Index>(m)); };
      // As stored (a unit quaternion, written from one): normalising again
      // would change its last bits; Validate checks the norm.
      view.cam_from_world.rotation = Eigen::Quaterniond(d(pose, 0), d(pose, 1), d(pose, 2), d(pose, 3));
      view.cam_from_world.translation = Eigen::Vector3d(d(pose, 4), d(pose, 5), d(pose, 6));
      view.camera.fx = d(intrinsics, 0);
      view.camera.fy = d(intrinsics, 1);
      view.camera.cx = d(intrinsics, 2);
      view.camera.cy = d(intrinsics, 3);
      view.camera.width = d(size, 0);
      view.camera.height = d(size, 1);
      for (std::size_t m = 0; m < dim; ++m) index.descriptors[i * dim + m] = d(descriptor, static_cast<int>(m));
    };
  });
  // Stored as half floats: unit length again, exactly in float, before the
  // check (a zero descriptor, of a view without features, stays zero).
  for (std::size_t v = 0; v < n; ++v) {
    float* d = index.descriptors.data() + v * dim;
    double norm2 = 0;
    for (std::size_t m = 0; m < dim; ++m) norm2 += double(d[m]) * d[m];
    // Half rounding moves a unit norm by < 1e-3; anything further off was
    // not written as a unit vector and is left for Validate to name.
    if (norm2 > 0 && std::isfinite(norm2) && std::abs(std::sqrt(norm2) - 1) < 2e-3) {
      const float scale = static_cast<float>(1 / std::sqrt(norm2));
      for (std::size_t m = 0; m < dim; ++m) d[m] *= scale;
    }
  }
  if (std::string e = index.Validate(); !e.empty()) throw FormatError(path, Quoted("grid", kRetrievalGrid), e);
  return index;
}

}  // namespace ugs::map_internal
