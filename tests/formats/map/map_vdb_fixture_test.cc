// Files built with OpenVDB directly: the documented layout is what plain
// OpenVDB sees, and maps with a changed version, missing or mistyped grids,
// attributes or metadata, inconsistent counts or indices, or non-finite values
// are rejected with a FormatError saying what is wrong. The only test file
// that includes OpenVDB (its headers are heavy).
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/points/PointAttribute.h>
#include <openvdb/points/PointCount.h>
#include <openvdb/points/PointDataGrid.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <vector>
#include <string>

#include "formats/map/map_test_util.h"
#include "ugs/formats/map_file.h"

namespace ugs {
namespace {

using test::Cloud;

namespace vdb = openvdb;
namespace vdbp = openvdb::points;

constexpr std::size_t kCount = 300;

using Mutation = std::function<void(vdb::MetaMap&, vdb::GridPtrVec&)>;

// insertMeta refuses to change a value's type.
void Retyped(vdb::MetaMap& meta, const std::string& key, const vdb::Metadata& value) {
  meta.removeMeta(key);
  meta.insertMeta(key, value);
}

class MapFixtureTest : public ::testing::Test {
 protected:
  void SetUp() override {
    vdb::initialize();
    map_ = test::RandomMap(kCount, 1, 17);
    map_.provenance = test::FullProvenance();
    WriteMapFile(good_, map_);
  }

  // The good map read with plain OpenVDB, changed by mutate, written back and
  // (unless told otherwise) sealed; returns its path.
  std::string Rewritten(const Mutation& mutate, bool seal = true) {
    vdb::io::File in(good_);
    in.open(false);
    vdb::MetaMap::Ptr meta = in.getMetadata();
    vdb::GridPtrVecPtr grids = in.getGrids();
    in.close();
    mutate(*meta, *grids);
    const std::string plain = dir_.Path("plain.vdb");
    vdb::io::File out(plain);
    out.write(*grids, *meta);
    out.close();
    const std::string path = dir_.Path("changed.vdb");
    test::WriteBytes(path, seal ? test::Sealed(test::ReadBytes(plain)) : test::ReadBytes(plain));
    return path;
  }

  static vdbp::PointDataGrid& Points(vdb::GridPtrVec& grids) {
    for (const vdb::GridBase::Ptr& grid : grids) {
      if (grid->getName() == "gaussians") return *vdb::gridPtrCast<vdbp::PointDataGrid>(grid);
    }
    throw std::runtime_error("no gaussians grid");
  }

  static void Remove(vdb::GridPtrVec& grids, const std::string& name) {
    std::erase_if(grids, [&](const vdb::GridBase::Ptr& grid) { return grid->getName() == name; });
  }

  // The first leaf holding at least two points.
  static vdbp::PointDataTree::LeafNodeType& BusyLeaf(vdb::GridPtrVec& grids) {
    for (auto leaf = Points(grids).tree().beginLeaf(); leaf; ++leaf) {
      if (leaf->pointCount() >= 2) return *leaf;
    }
    throw std::runtime_error("no leaf with two points");
  }

  ::testing::AssertionResult ReadFails(const Mutation& mutate, const std::vector<std::string_view>& parts) {
    const std::string path = Rewritten(mutate);
    return test::FailsWith([&] { ReadMapFile(path); }, path, parts);
  }

  test::MapTempDir dir_;
  const std::string good_ = dir_.Path("good.vdb");
  UncertaintyMap map_;
};

TEST_F(MapFixtureTest, PlainOpenVdbSeesTheDocumentedLayout) {
  vdb::io::File file(good_);
  file.open(false);
  const vdb::MetaMap::Ptr meta = file.getMetadata();
  EXPECT_EQ(meta->metaValue<std::int32_t>("ugs_format_version"), kMapFormatVersion);
  EXPECT_EQ(meta->metaValue<std::int32_t>("ugs_sh_degree"), 1);
  EXPECT_EQ(meta->metaValue<std::int64_t>("ugs_num_gaussians"), static_cast<std::int64_t>(kCount));
  EXPECT_EQ(meta->metaValue<std::int32_t>("ugs_num_views"), map_.provenance.num_views);
  EXPECT_EQ(meta->metaValue<double>("ugs_lambda"), map_.provenance.lambda);
  EXPECT_EQ(meta->metaValue<std::string>("ugs_source"), map_.provenance.source);
  EXPECT_EQ(meta->metaValue<std::string>("ugs_created_by"), map_.provenance.created_by);

  const auto points = vdb::gridPtrCast<vdbp::PointDataGrid>(file.readGrid("gaussians"));
  ASSERT_TRUE(points);
  EXPECT_EQ(vdbp::pointCount(points->tree()), kCount);
  const double voxel = points->voxelSize()[0];
  EXPECT_EQ(std::exp2(std::round(std::log2(voxel))), voxel) << "the point grid's voxel is a power of two";
  const auto leaf = points->tree().cbeginLeaf();
  ASSERT_TRUE(leaf);
  const vdbp::AttributeSet::Descriptor& descriptor = leaf->attributeSet().descriptor();
  const struct {
    const char* name;
    const char* type;
    vdb::Index stride;
  } expected[] = {{"P", "vec3s", 1},          {"index", "int32", 1},       {"log_scale", "vec3s", 1},
                  {"rotation", "float", 4},    {"opacity_logit", "float", 1}, {"sh_0", "vec3s", 1},
                  {"sh_1", "vec3s", 1},        {"sh_2", "vec3s", 1},        {"sh_3", "vec3s", 1},
                  {"uncertainty", "float", 1}, {"information", "float", 1}};
  EXPECT_EQ(descriptor.size(), std::size(expected));
  for (const auto& attribute : expected) {
    const std::size_t at = descriptor.find(attribute.name);
    ASSERT_NE(at, vdbp::AttributeSet::INVALID_POS) << attribute.name;
    const vdbp::AttributeArray& array = leaf->constAttributeArray(at);
    EXPECT_EQ(array.valueType(), attribute.type) << attribute.name;
    EXPECT_EQ(array.codecType(), "null") << attribute.name << " must be lossless";
    EXPECT_EQ(array.stride(), attribute.stride) << attribute.name;
  }

  const auto field = vdb::gridPtrCast<vdb::FloatGrid>(file.readGrid("uncertainty"));
  ASSERT_TRUE(field);
  EXPECT_GT(field->activeVoxelCount(), 0u);
  EXPECT_EQ(field->background(), *std::max_element(map_.uncertainty.begin(), map_.uncertainty.end()));
}

TEST_F(MapFixtureTest, OtherVersionIsNamedBeforeAnythingElse) {
  // The grids are gone too: the version must still be the reported problem.
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec& grids) {
        meta.insertMeta("ugs_format_version", vdb::Int32Metadata(kMapFormatVersion + 1));
        grids.clear();
      },
      {"ugs_format_version", "version " + std::to_string(kMapFormatVersion + 1),
       "reads versions " + std::to_string(kOldestReadableMapFormatVersion) + " to " +
           std::to_string(kMapFormatVersion)}));
}

TEST_F(MapFixtureTest, VersionMismatchAlsoStopsTheFieldLoader) {
  const std::string path = Rewritten([](vdb::MetaMap& meta, vdb::GridPtrVec&) {
    meta.insertMeta("ugs_format_version", vdb::Int32Metadata(0));
  });
  EXPECT_TRUE(test::FailsWith([&] { UncertaintyField::Load(path); }, path, {"version 0"}));
}

TEST_F(MapFixtureTest, OpenVdbFileThatIsNotAMap) {
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec& grids) {
        meta.clearMetadata();
        grids = {vdb::FloatGrid::create(0.0f)};
      },
      {"ugs_format_version", "not a UGS map"}));
}

TEST_F(MapFixtureTest, MetadataOfTheWrongTypeOrMissing) {
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) { Retyped(meta, "ugs_sh_degree", vdb::StringMetadata("1")); },
      {"metadata \"ugs_sh_degree\"", "has type string, expected int32"}));
  EXPECT_TRUE(ReadFails([](vdb::MetaMap& meta, vdb::GridPtrVec&) { meta.removeMeta("ugs_created_at"); },
                        {"metadata \"ugs_created_at\"", "missing"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) { Retyped(meta, "ugs_lambda", vdb::FloatMetadata(1e-6f)); },
      {"metadata \"ugs_lambda\"", "expected double"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) { meta.insertMeta("ugs_sh_degree", vdb::Int32Metadata(4)); },
      {"ugs_sh_degree", "outside 0..3"}));
}

// A crafted count (valid CRC, hostile content) is checked against the grid's
// own points before any array is sized by it: no 2^31-Gaussian allocation.
TEST_F(MapFixtureTest, AbsurdPointCountIsCheckedAgainstTheGridBeforeAllocating) {
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) {
        meta.insertMeta("ugs_num_gaussians", vdb::Int64Metadata(std::numeric_limits<std::int32_t>::max()));
      },
      {"grid \"gaussians\"", "holds 300 points but the metadata says 2147483647"}));
}

TEST_F(MapFixtureTest, MissingGrids) {
  EXPECT_TRUE(ReadFails([](vdb::MetaMap&, vdb::GridPtrVec& grids) { Remove(grids, "uncertainty"); },
                        {"grid \"uncertainty\"", "missing"}));
  EXPECT_TRUE(ReadFails([](vdb::MetaMap&, vdb::GridPtrVec& grids) { Remove(grids, "gaussians"); },
                        {"grid \"gaussians\"", "missing"}));
  const std::string path = Rewritten([](vdb::MetaMap&, vdb::GridPtrVec& grids) { Remove(grids, "uncertainty"); });
  EXPECT_TRUE(test::FailsWith([&] { UncertaintyField::Load(path); }, path, {"grid \"uncertainty\"", "missing"}));
}

TEST_F(MapFixtureTest, GridsOfTheWrongType) {
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) {
        Remove(grids, "gaussians");
        auto impostor = vdb::FloatGrid::create(0.0f);
        impostor->setName("gaussians");
        grids.push_back(impostor);
      },
      {"grid \"gaussians\"", "has type Tree_float_5_4_3", "expected Tree_ptdataidx32_5_4_3"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) {
        Remove(grids, "uncertainty");
        auto impostor = vdb::DoubleGrid::create(0.0);
        impostor->setName("uncertainty");
        grids.push_back(impostor);
      },
      {"grid \"uncertainty\"", "has type Tree_double_5_4_3"}));
}

TEST_F(MapFixtureTest, MissingAttributes) {
  for (const char* name : {"index", "log_scale", "rotation", "opacity_logit", "sh_3", "uncertainty"}) {
    EXPECT_TRUE(ReadFails(
        [&](vdb::MetaMap&, vdb::GridPtrVec& grids) { vdbp::dropAttribute(Points(grids).tree(), name); },
        {"attribute \"" + std::string(name) + "\"", "missing"}));
  }
  // The SH degree in the metadata asks for more coefficients than stored.
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) { meta.insertMeta("ugs_sh_degree", vdb::Int32Metadata(2)); },
      {"attribute \"sh_4\"", "missing"}));
}

TEST_F(MapFixtureTest, AttributesOfTheWrongTypeOrStride) {
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) {
        vdbp::dropAttribute(Points(grids).tree(), "opacity_logit");
        vdbp::appendAttribute<double>(Points(grids).tree(), "opacity_logit");
      },
      {"attribute \"opacity_logit\"", "has type double", "expected float"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) {
        vdbp::dropAttribute(Points(grids).tree(), "rotation");
        vdbp::appendAttribute<float>(Points(grids).tree(), "rotation");
      },
      {"attribute \"rotation\"", "stride 1", "expected float with stride 4"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) {
        vdbp::dropAttribute(Points(grids).tree(), "index");
        vdbp::appendAttribute<std::int64_t>(Points(grids).tree(), "index");
      },
      {"attribute \"index\"", "has type int64"}));
}

TEST_F(MapFixtureTest, CountThatDisagreesWithThePoints) {
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) {
        meta.insertMeta("ugs_num_gaussians", vdb::Int64Metadata(kCount + 1));
      },
      {"grid \"gaussians\"", "holds 300 points", "says 301"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) {
        meta.insertMeta("ugs_num_gaussians", vdb::Int64Metadata(kCount - 1));
      },
      {"grid \"gaussians\"", "holds 300 points", "says 299"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) { meta.insertMeta("ugs_num_gaussians", vdb::Int64Metadata(-3)); },
      {"ugs_num_gaussians", "-3"}));
}

TEST_F(MapFixtureTest, DuplicateOrOutOfRangeIndices) {
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) {
        auto& leaf = BusyLeaf(grids);
        vdbp::AttributeWriteHandle<std::int32_t> index(leaf.attributeArray("index"));
        index.set(1, index.get(0));
      },
      {"attribute \"index\"", "appears twice"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) {
        vdbp::AttributeWriteHandle<std::int32_t> index(BusyLeaf(grids).attributeArray("index"));
        index.set(0, static_cast<std::int32_t>(kCount) + 5);
      },
      {"attribute \"index\"", "305 is outside 0..299"}));
}

TEST_F(MapFixtureTest, NonFiniteValuesInTheFile) {
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) {
        vdbp::AttributeWriteHandle<float> uncertainty(BusyLeaf(grids).attributeArray("uncertainty"));
        uncertainty.set(0, std::numeric_limits<float>::quiet_NaN());
      },
      {"attribute \"uncertainty\"", "not a finite number"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) {
        vdbp::AttributeWriteHandle<vdb::Vec3f> log_scale(BusyLeaf(grids).attributeArray("log_scale"));
        log_scale.set(0, vdb::Vec3f(0.0f, std::numeric_limits<float>::infinity(), 0.0f));
      },
      {"grid \"gaussians\"", "log_scales", "not a finite number"}));
  // A NaN voxel in the field: refused wherever the field is read (inspect,
  // UncertaintyField::Load); a plain load, which reads the per-element arrays
  // only, does not look at the voxels.
  const std::string nan_field = Rewritten([](vdb::MetaMap&, vdb::GridPtrVec& grids) {
    for (const vdb::GridBase::Ptr& grid : grids) {
      if (auto field = vdb::gridPtrCast<vdb::FloatGrid>(grid)) {
        field->tree().setValue(field->tree().cbeginValueOn().getCoord(), std::numeric_limits<float>::quiet_NaN());
      }
    }
  });
  UncertaintyField field;
  EXPECT_TRUE(test::FailsWith([&] { ReadMapFile(nan_field, &field); }, nan_field,
                              {"grid \"uncertainty\"", "not a finite number"}));
  EXPECT_TRUE(test::FailsWith([&] { UncertaintyField::Load(nan_field); }, nan_field,
                              {"grid \"uncertainty\"", "not a finite number"}));
  EXPECT_EQ(ReadMapFile(nan_field).uncertainty, map_.uncertainty);
}

TEST_F(MapFixtureTest, UnsealedOpenVdbFileIsRejected) {
  const std::string path = Rewritten([](vdb::MetaMap&, vdb::GridPtrVec&) {}, /*seal=*/false);
  EXPECT_TRUE(test::FailsWith([&] { ReadMapFile(path); }, path, {"no UGS integrity trailer"}));
}

TEST_F(MapFixtureTest, ResealedUnchangedMapReadsBack) {
  // The fixture path itself works: without a change the rewritten map loads.
  const std::string path = Rewritten([](vdb::MetaMap&, vdb::GridPtrVec&) {});
  const UncertaintyMap read = ReadMapFile(path);
  EXPECT_EQ(Cloud(read).means, Cloud(map_).means);
  EXPECT_EQ(read.uncertainty, map_.uncertainty);
}


// A Scaffold-GS map file changed with plain OpenVDB.
class ScaffoldMapFixtureTest : public MapFixtureTest {
 protected:
  void SetUp() override {
    vdb::initialize();
    map_ = test::RandomScaffoldMap(40, ScaffoldGsConfig{}, 5);
    map_.provenance = test::FullProvenance();
    WriteMapFile(good_, map_);
  }

  static vdbp::PointDataGrid& Anchors(vdb::GridPtrVec& grids) {
    for (const vdb::GridBase::Ptr& grid : grids) {
      if (grid->getName() == "anchors") return *vdb::gridPtrCast<vdbp::PointDataGrid>(grid);
    }
    throw std::runtime_error("no anchors grid");
  }
};

TEST_F(ScaffoldMapFixtureTest, PlainOpenVdbSeesTheAnchorsAndTheModelAsJson) {
  vdb::io::File file(good_);
  file.open(false);
  const vdb::MetaMap::Ptr meta = file.getMetadata();
  EXPECT_EQ(meta->metaValue<std::string>("ugs_model"), "scaffold-gs");
  EXPECT_EQ(meta->metaValue<std::int64_t>("ugs_num_anchors"), 40);
  EXPECT_NE(meta->metaValue<std::string>("ugs_scaffold_config").find("\"n_offsets\":10"), std::string::npos);
  EXPECT_NE(meta->metaValue<std::string>("ugs_scaffold_mlps").find("\"cov_mlp\""), std::string::npos);
  const auto anchors = vdb::gridPtrCast<vdbp::PointDataGrid>(file.readGrid("anchors"));
  ASSERT_TRUE(anchors);
  EXPECT_EQ(vdbp::pointCount(anchors->tree()), 40u);
  const vdbp::AttributeSet::Descriptor& d = anchors->tree().cbeginLeaf()->attributeSet().descriptor();
  const struct {
    const char* name;
    vdb::Index stride;
  } expected[] = {{"offset", 30}, {"feature", 32}, {"scaling", 6}, {"rotation", 4},
                  {"opacity_logit", 1}, {"uncertainty", 10}, {"information", 10}};
  for (const auto& e : expected) {
    const std::size_t at = d.find(e.name);
    ASSERT_NE(at, vdbp::AttributeSet::INVALID_POS) << e.name;
    EXPECT_EQ(anchors->tree().cbeginLeaf()->constAttributeArray(at).stride(), e.stride) << e.name;
  }
}

TEST_F(ScaffoldMapFixtureTest, BrokenModelMetadataIsNamed) {
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) { meta.insertMeta("ugs_model", vdb::StringMetadata("octree-gs")); },
      {"metadata \"ugs_model\"", "octree-gs", "not a model kind"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) {
        meta.insertMeta("ugs_scaffold_config", vdb::StringMetadata("{\"feat_dim\": 32,"));
      },
      {"metadata \"ugs_scaffold_config\"", "not valid JSON"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) {
        meta.insertMeta("ugs_scaffold_config", vdb::StringMetadata("{\"feat_dim\": 32}"));
      },
      {"metadata \"ugs_scaffold_config\"", "missing \"n_offsets\""}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) {
        const std::string mlps = meta.metaValue<std::string>("ugs_scaffold_mlps");
        meta.insertMeta("ugs_scaffold_mlps", vdb::StringMetadata(mlps.substr(0, mlps.size() / 2)));
      },
      {"metadata \"ugs_scaffold_mlps\"", "not valid JSON"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) {
        meta.insertMeta("ugs_scaffold_mlps", vdb::StringMetadata("{\"opacity_mlp\": {}}"));
      },
      {"metadata \"ugs_scaffold_mlps\" at opacity_mlp", "missing \"0\""}));
  // MLP shapes that disagree with the config reach the model's checks.
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) {
        std::string config = meta.metaValue<std::string>("ugs_scaffold_config");
        config.replace(config.find("\"n_offsets\":10"), 14, "\"n_offsets\":9");
        meta.insertMeta("ugs_scaffold_config", vdb::StringMetadata(config));
      },
      {"metadata \"ugs_scaffold_mlps\"", "opacity_mlp.2", "expected 9x32"}));
}

TEST_F(ScaffoldMapFixtureTest, AnchorGridThatDisagreesWithTheMetadata) {
  EXPECT_TRUE(ReadFails([](vdb::MetaMap&, vdb::GridPtrVec& grids) { Remove(grids, "anchors"); },
                        {"grid \"anchors\"", "missing"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) { meta.insertMeta("ugs_num_anchors", vdb::Int64Metadata(41)); },
      {"grid \"anchors\"", "holds 40 points", "says 41"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) {
        vdbp::dropAttribute(Anchors(grids).tree(), "offset");
        vdbp::appendAttribute<float>(Anchors(grids).tree(), "offset", 0.0f, 27);
      },
      {"attribute \"offset\"", "stride 27", "expected float with stride 30"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) { vdbp::dropAttribute(Anchors(grids).tree(), "feature"); },
      {"attribute \"feature\"", "missing"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) { meta.insertMeta("ugs_has_uncertainty", vdb::Int32Metadata(0)); },
      {"attribute \"uncertainty\"", "metadata says the map has no uncertainty"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) { vdbp::dropAttribute(Anchors(grids).tree(), "uncertainty"); },
      {"attribute \"uncertainty\"", "missing"}));
}

// ---- the retrieval index: a map with one, its grid or metadata changed.

class MapRetrievalFixtureTest : public MapFixtureTest {
 protected:
  void SetUp() override {
    vdb::initialize();
    map_ = test::RandomMap(kCount, 1, 17);
    map_.retrieval = test::RandomRetrievalIndex(kViews, 3);
    WriteMapFile(good_, map_);
  }

  static constexpr std::size_t kViews = 9;

  // The index's metadata JSON, changed by edit.
  static Mutation EditedJson(std::function<void(nlohmann::json&)> edit) {
    return [edit](vdb::MetaMap& meta, vdb::GridPtrVec&) {
      nlohmann::json j = nlohmann::json::parse(meta.metaValue<std::string>("ugs_retrieval"));
      edit(j);
      meta.insertMeta("ugs_retrieval", vdb::StringMetadata(j.dump()));
    };
  }

  static vdbp::PointDataGrid& Views(vdb::GridPtrVec& grids) {
    for (const vdb::GridBase::Ptr& grid : grids) {
      if (grid->getName() == "retrieval_views") return *vdb::gridPtrCast<vdbp::PointDataGrid>(grid);
    }
    throw std::runtime_error("no retrieval_views grid");
  }
};

TEST_F(MapRetrievalFixtureTest, PlainOpenVdbSeesOnePointPerViewAtItsCameraCentre) {
  vdb::io::File file(good_);
  file.open(false);
  const auto views = vdb::gridPtrCast<vdbp::PointDataGrid>(file.readGrid("retrieval_views"));
  ASSERT_TRUE(views);
  EXPECT_EQ(vdbp::pointCount(views->tree()), kViews);
  const auto leaf = views->tree().cbeginLeaf();
  ASSERT_TRUE(leaf);
  const vdbp::AttributeHandle<std::int32_t> index(leaf->constAttributeArray("index"));
  const vdbp::AttributeHandle<vdb::Vec3f> position(leaf->constAttributeArray("P"));
  EXPECT_EQ(leaf->constAttributeArray("descriptor").stride(), 12u);
  EXPECT_EQ(leaf->constAttributeArray("descriptor").codecType(), "trnc");
  EXPECT_EQ(leaf->constAttributeArray("cam_from_world").stride(), 7u);
  // The first point of the leaf: world position = its view's camera centre.
  vdb::Index voxel = 0;
  while (leaf->getValue(voxel) == 0) ++voxel;
  const vdb::Vec3d world = views->transform().indexToWorld(leaf->offsetToGlobalCoord(voxel).asVec3d() +
                                                           vdb::Vec3d(position.get(0)));
  const Rigid3d& pose = map_.retrieval.views[index.get(0)].cam_from_world;
  const Eigen::Vector3d centre = -(pose.rotation.inverse() * pose.translation);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(world[c], centre[c], 1e-5 * (1 + std::abs(centre[c])));
}

TEST_F(MapRetrievalFixtureTest, InconsistentIndexesAreRefusedNamingWhere) {
  EXPECT_TRUE(ReadFails([](vdb::MetaMap&, vdb::GridPtrVec& grids) { Remove(grids, "retrieval_views"); },
                        {"grid \"retrieval_views\"", "missing, but the metadata has an index"}));
  EXPECT_TRUE(ReadFails([](vdb::MetaMap& meta, vdb::GridPtrVec&) { meta.removeMeta("ugs_retrieval"); },
                        {"grid \"retrieval_views\"", "present, but the metadata has no"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap& meta, vdb::GridPtrVec&) { meta.insertMeta("ugs_retrieval", vdb::StringMetadata("{\"recipe\":")); },
      {"metadata \"ugs_retrieval\"", "not valid JSON"}));
  EXPECT_TRUE(ReadFails(EditedJson([](nlohmann::json& j) { j["recipe"] = "netvlad-2"; }),
                        {"metadata \"ugs_retrieval\" at recipe", "\"netvlad-2\"", "rebake"}));
  EXPECT_TRUE(ReadFails(EditedJson([](nlohmann::json& j) { j.erase("vocabulary"); }), {"missing \"vocabulary\""}));
  EXPECT_TRUE(ReadFails(EditedJson([](nlohmann::json& j) { j["num_views"] = kViews + 1; }),
                        {"view_names", "not an array of num_views names"}));
  EXPECT_TRUE(ReadFails(EditedJson([](nlohmann::json& j) {
                          j["num_views"] = kViews + 1;
                          j["view_names"].push_back("extra.jpg");
                        }),
                        {"grid \"retrieval_views\"", "holds 9 points but the metadata says 10"}));
  EXPECT_TRUE(ReadFails(EditedJson([](nlohmann::json& j) { j["num_views"] = 1ll << 40; }), {"num_views"}));
  // Twice the words with twice the vocabulary: the metadata is consistent
  // in itself, the grid's descriptors are not that long.
  EXPECT_TRUE(ReadFails(EditedJson([](nlohmann::json& j) {
                          j["num_words"] = 6;
                          for (int i = 0; i < 12; ++i) j["vocabulary"].push_back(0.5);
                        }),
                        {"attribute \"descriptor\"", "stride 12, expected float with stride 24"}));
  EXPECT_TRUE(ReadFails(EditedJson([](nlohmann::json& j) { j["source"] = "video"; }), {"source \"video\""}));
}

TEST_F(MapRetrievalFixtureTest, ANonFiniteOrDenormalisedDescriptorIsRefused) {
  const auto set_descriptor = [](float value) {
    return [value](vdb::MetaMap&, vdb::GridPtrVec& grids) {
      auto leaf = Views(grids).tree().beginLeaf();
      vdbp::AttributeWriteHandle<float> d(leaf->attributeArray("descriptor"));
      d.set(0, 2, value);
    };
  };
  EXPECT_TRUE(ReadFails(set_descriptor(NAN), {"grid \"retrieval_views\"", "not a finite number"}));
  EXPECT_TRUE(ReadFails(
      [](vdb::MetaMap&, vdb::GridPtrVec& grids) {
        auto leaf = Views(grids).tree().beginLeaf();
        vdbp::AttributeWriteHandle<double> pose(leaf->attributeArray("cam_from_world"));
        for (vdb::Index m = 0; m < 4; ++m) pose.set(0, m, 0.0);
      },
      {"grid \"retrieval_views\"", "quaternion has norm 0"}));
  EXPECT_TRUE(ReadFails(set_descriptor(3.f), {"grid \"retrieval_views\"", "have norm", "not 1"}));
}

}  // namespace
}  // namespace ugs
