// ReadScaffoldCheckpoint on the committed fixtures (tools/make_scaffold_fixtures.py):
// config, counts, iteration choice, layouts, and stored values checked against
// expected/reference_values.json, which torch wrote from the files as the
// reference implementation loads them.
#include "ugs/formats/scaffold_checkpoint.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "formats/scaffold/scaffold_test_util.h"

namespace ugs {
namespace {

using scaffold_test::CaseCopy;
using scaffold_test::FixturePath;

nlohmann::json ReferenceValues(const std::string& case_name, int iteration) {
  const auto all =
      nlohmann::json::parse(scaffold_test::ReadFile(FixturePath(case_name + "/expected/reference_values.json")));
  for (const auto& entry : all.at("iterations"))
    if (entry.at("iteration") == iteration) return entry;
  ADD_FAILURE() << "no reference values for iteration " << iteration;
  return {};
}

// The model array that holds the torch tensor of this name (same row-major
// layout in both: offsets are [N, k, 3], weights [out, in]).
const std::vector<float>* ModelArray(const ScaffoldGsModel& m, const std::string& name) {
  if (name == "anchor") return &m.anchors;
  if (name == "offset") return &m.offsets;
  if (name == "anchor_feat") return &m.features;
  if (name == "scaling") return &m.scalings;
  if (name == "rotation") return &m.rotations;
  if (name == "opacity") return &m.opacity_logits;
  if (name == "appearance.embedding.weight") return &m.appearance_embedding;
  const std::pair<const char*, const TwoLayerMlp*> mlps[] = {{"opacity_mlp.", &m.opacity_mlp},
                                                             {"cov_mlp.", &m.cov_mlp},
                                                             {"color_mlp.", &m.color_mlp},
                                                             {"feature_bank_mlp.", &m.feature_bank_mlp}};
  for (const auto& [prefix, mlp] : mlps) {
    if (!name.starts_with(prefix)) continue;
    const std::string rest = name.substr(std::string(prefix).size());
    if (rest == "0.weight") return &mlp->hidden.weight;
    if (rest == "0.bias") return &mlp->hidden.bias;
    if (rest == "2.weight") return &mlp->output.weight;
    if (rest == "2.bias") return &mlp->output.bias;
  }
  return nullptr;
}

void ExpectReferenceValues(const ScaffoldGsModel& model, const std::string& case_name, int iteration) {
  const nlohmann::json ref = ReferenceValues(case_name, iteration);
  EXPECT_EQ(model.num_anchors(), ref.at("num_anchors").get<std::size_t>());
  int checked = 0;
  for (const auto& [name, tensor] : ref.at("tensors").items()) {
    const std::vector<float>* array = ModelArray(model, name);
    ASSERT_NE(array, nullptr) << name;
    std::size_t numel = 1;
    for (const auto& d : tensor.at("shape")) numel *= d.get<std::size_t>();
    EXPECT_EQ(array->size(), numel) << name;
    for (const auto& [index, value] : tensor.at("values").items()) {
      const std::size_t i = std::stoul(index);
      ASSERT_LT(i, array->size()) << name;
      EXPECT_EQ((*array)[i], value.get<float>()) << case_name << " " << name << "[" << index << "]";
      ++checked;
    }
  }
  EXPECT_GT(checked, 60);
}

TEST(ScaffoldCheckpointTest, DefaultCaseReadsTheHighestIteration) {
  ScaffoldCheckpointInfo info;
  const ScaffoldGsModel model = ReadScaffoldCheckpoint(FixturePath("default"), {}, &info);
  EXPECT_EQ(info.iteration, 30000);
  EXPECT_EQ(info.iterations, (std::vector<int>{7000, 30000}));
  EXPECT_EQ(info.mlp_layout, "split");
  EXPECT_EQ(info.folder, FixturePath("default"));
  const std::string it = FixturePath("default/point_cloud/iteration_30000/");
  EXPECT_EQ(info.files, (std::vector<std::string>{FixturePath("default/cfg_args"), it + "point_cloud.ply",
                                                  it + "opacity_mlp.pt", it + "cov_mlp.pt", it + "color_mlp.pt"}));
  ScaffoldGsConfig expected;
  expected.feat_dim = 32;
  expected.n_offsets = 10;
  expected.voxel_size = 0.01;
  expected.appearance_dim = 0;
  EXPECT_EQ(model.config, expected);
  EXPECT_EQ(model.num_anchors(), 36u);
  EXPECT_EQ(model.num_neural_gaussians(), 360u);
  EXPECT_TRUE(model.feature_bank_mlp.empty());
  EXPECT_EQ(model.num_appearance_embeddings, 0);
  EXPECT_EQ(model.Validate(), "");
  ExpectReferenceValues(model, "default", 30000);
}

TEST(ScaffoldCheckpointTest, DefaultCaseReadsTheRequestedIteration) {
  ScaffoldCheckpointInfo info;
  const ScaffoldGsModel model = ReadScaffoldCheckpoint(FixturePath("default"), {.iteration = 7000}, &info);
  EXPECT_EQ(info.iteration, 7000);
  EXPECT_EQ(model.num_anchors(), 24u);
  ExpectReferenceValues(model, "default", 7000);
  EXPECT_NE(model, ReadScaffoldCheckpoint(FixturePath("default")));
}

TEST(ScaffoldCheckpointTest, FullCaseHasFeatureBankEmbeddingAndDistances) {
  ScaffoldCheckpointInfo info;
  const ScaffoldGsModel model = ReadScaffoldCheckpoint(FixturePath("full"), {}, &info);
  const ScaffoldGsConfig& c = model.config;
  EXPECT_EQ(c.feat_dim, 16);
  EXPECT_EQ(c.n_offsets, 5);
  EXPECT_EQ(c.appearance_dim, 8);
  EXPECT_TRUE(c.use_feat_bank && c.add_opacity_dist && c.add_cov_dist && c.add_color_dist);
  EXPECT_EQ(model.num_anchors(), 30u);
  EXPECT_EQ(model.opacity_mlp.hidden.in, 20);  // 16 + 3 + distance
  EXPECT_EQ(model.color_mlp.hidden.in, 28);    // 16 + 3 + distance + 8
  EXPECT_EQ(model.feature_bank_mlp.hidden.in, 4);
  EXPECT_EQ(model.feature_bank_mlp.output.out, 3);
  EXPECT_EQ(model.num_appearance_embeddings, 6);
  EXPECT_EQ(info.files.size(), 7u);
  EXPECT_TRUE(info.files.back().ends_with("embedding_appearance.pt"));
  ExpectReferenceValues(model, "full", 30000);
}

TEST(ScaffoldCheckpointTest, UniteEqualsSplitForTheSameWeights) {
  // The unite case is the default case's iteration_7000 saved with mode='unite'.
  ScaffoldCheckpointInfo info;
  const ScaffoldGsModel unite = ReadScaffoldCheckpoint(FixturePath("unite"), {}, &info);
  EXPECT_EQ(info.mlp_layout, "unite");
  EXPECT_EQ(info.iteration, 7000);
  EXPECT_TRUE(info.files.back().ends_with("iteration_7000/checkpoints.pth"));
  EXPECT_EQ(unite, ReadScaffoldCheckpoint(FixturePath("default"), {.iteration = 7000}));
  ExpectReferenceValues(unite, "unite", 7000);
}

TEST(ScaffoldCheckpointTest, SplitFilesWinOverCheckpointsPth) {
  CaseCopy copy("unite");
  const std::string it = copy.Path("point_cloud/iteration_7000/");
  for (const char* name : {"opacity_mlp.pt", "cov_mlp.pt", "color_mlp.pt"})
    std::filesystem::copy_file(FixturePath(std::string("default/point_cloud/iteration_7000/") + name), it + name);
  ScaffoldCheckpointInfo info;
  const ScaffoldGsModel model = ReadScaffoldCheckpoint(copy.Path(), {}, &info);
  EXPECT_EQ(info.mlp_layout, "split");
  EXPECT_EQ(model, ReadScaffoldCheckpoint(FixturePath("unite")));
}

TEST(ScaffoldCheckpointTest, OtherFolderEntriesAreIgnored) {
  CaseCopy copy("default");
  std::filesystem::create_directories(copy.Path("point_cloud/iteration_final"));
  std::filesystem::create_directories(copy.Path("point_cloud/iteration_-5"));
  scaffold_test::WriteFile(copy.Path("point_cloud/iteration_99999"), "a file, not a folder");
  ScaffoldCheckpointInfo info;
  ReadScaffoldCheckpoint(copy.Path(), {}, &info);
  EXPECT_EQ(info.iterations, (std::vector<int>{7000, 30000}));
}

TEST(ScaffoldCheckpointTest, IsScaffoldCheckpoint) {
  for (const char* name : {"default", "full", "unite"}) EXPECT_TRUE(IsScaffoldCheckpoint(FixturePath(name))) << name;
  EXPECT_FALSE(IsScaffoldCheckpoint(FixturePath("default/expected")));
  EXPECT_FALSE(IsScaffoldCheckpoint(FixturePath("default/cfg_args")));
  EXPECT_FALSE(IsScaffoldCheckpoint(FixturePath("no_such_case")));
  CaseCopy copy("default");
  std::filesystem::remove_all(copy.Path("point_cloud/iteration_7000"));
  std::filesystem::remove_all(copy.Path("point_cloud/iteration_30000"));
  EXPECT_FALSE(IsScaffoldCheckpoint(copy.Path()));
}

}  // namespace
}  // namespace ugs
