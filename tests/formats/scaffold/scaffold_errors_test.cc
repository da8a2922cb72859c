// Malformed checkpoints: each test mutates a temp copy of a fixture case and
// checks that ReadScaffoldCheckpoint throws a FormatError naming the file and
// the field, with a specific one-line message.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <limits>
#include <string>

#include "formats/scaffold/scaffold_test_util.h"
#include "ugs/formats/scaffold_checkpoint.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;
using scaffold_test::CaseCopy;
using scaffold_test::FailsWith;
using scaffold_test::FloatBytes;

const std::string kIt30000 = "point_cloud/iteration_30000/";
const std::string kIt7000 = "point_cloud/iteration_7000/";

auto Reader(const std::string& folder, int iteration = -1) {
  return [folder, iteration] { ReadScaffoldCheckpoint(folder, {.iteration = iteration}); };
}

// --- folder, cfg_args, iterations ---

TEST(ScaffoldErrorsTest, MissingFolder) {
  scaffold_test::TempDir dir;
  EXPECT_TRUE(FailsWith(Reader(dir.Path("absent")), dir.Path("absent"), "folder", {"missing"}));
}

TEST(ScaffoldErrorsTest, MissingCfgArgs) {
  CaseCopy c("default");
  fs::remove(c.Path("cfg_args"));
  EXPECT_TRUE(FailsWith(Reader(c.Path()), c.Path("cfg_args"), "file", {"missing"}));
}

TEST(ScaffoldErrorsTest, CfgArgsMissingKey) {
  CaseCopy c("default");
  scaffold_test::ReplaceInFile(c.Path("cfg_args"), "n_offsets=10, ", "");
  EXPECT_TRUE(FailsWith(Reader(c.Path()), c.Path("cfg_args"), "n_offsets", {"missing"}));
}

TEST(ScaffoldErrorsTest, CfgArgsWrongType) {
  CaseCopy c("default");
  scaffold_test::ReplaceInFile(c.Path("cfg_args"), "use_feat_bank=False", "use_feat_bank='no'");
  EXPECT_TRUE(FailsWith(Reader(c.Path()), c.Path("cfg_args"), "use_feat_bank", {"a string", "expected True or False"}));
}

TEST(ScaffoldErrorsTest, NoPointCloudFolder) {
  CaseCopy c("default");
  fs::remove_all(c.Path("point_cloud"));
  EXPECT_TRUE(FailsWith(Reader(c.Path()), c.Path("point_cloud"), "folder", {"missing"}));
}

TEST(ScaffoldErrorsTest, NoIterationFolder) {
  CaseCopy c("default");
  fs::remove_all(c.Path(kIt7000));
  fs::remove_all(c.Path(kIt30000));
  EXPECT_TRUE(FailsWith(Reader(c.Path()), c.Path("point_cloud"), "iteration_*", {"no iteration_<N> folder"}));
}

TEST(ScaffoldErrorsTest, IterationNotFoundListsThePresentOnes) {
  CaseCopy c("default");
  EXPECT_TRUE(FailsWith(Reader(c.Path(), 12345), c.Path("point_cloud"), "iteration_12345",
                        {"not present (present: iteration_7000, iteration_30000)"}));
}

// --- point_cloud.ply ---

TEST(ScaffoldErrorsTest, MissingPly) {
  CaseCopy c("default");
  fs::remove(c.Path(kIt30000 + "point_cloud.ply"));
  EXPECT_TRUE(FailsWith(Reader(c.Path()), c.Path(kIt30000 + "point_cloud.ply"), "file", {"missing"}));
}

TEST(ScaffoldErrorsTest, PlyWithTheWrongAttributeCount) {
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "point_cloud.ply");
  scaffold_test::FloatPly ply = scaffold_test::ReadFloatPly(path);
  const std::size_t column = ply.Column("f_anchor_feat_31");
  ply.names.erase(ply.names.begin() + static_cast<std::ptrdiff_t>(column));
  for (auto& row : ply.rows) row.erase(row.begin() + static_cast<std::ptrdiff_t>(column));
  scaffold_test::WriteFloatPly(path, ply);
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "element vertex properties f_anchor_feat_*",
                        {"31 properties, expected 32 (feat_dim 32 in cfg_args)"}));
}

TEST(ScaffoldErrorsTest, PlyOffsetsDoNotMatchTheConfig) {
  CaseCopy c("default");
  scaffold_test::ReplaceInFile(c.Path("cfg_args"), "n_offsets=10", "n_offsets=9");
  EXPECT_TRUE(FailsWith(Reader(c.Path()), c.Path(kIt30000 + "point_cloud.ply"), "element vertex properties f_offset_*",
                        {"30 properties, expected 27 (3 x n_offsets 9 in cfg_args)"}));
}

TEST(ScaffoldErrorsTest, PlyNonFiniteValue) {
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "point_cloud.ply");
  scaffold_test::FloatPly ply = scaffold_test::ReadFloatPly(path);
  ply.rows[3][ply.Column("f_offset_12")] = std::numeric_limits<float>::quiet_NaN();
  scaffold_test::WriteFloatPly(path, ply);
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "element vertex property f_offset_12", {"at vertex 3", "not finite"}));
}

TEST(ScaffoldErrorsTest, PlyPropertyWithoutNumericSuffix) {
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "point_cloud.ply");
  scaffold_test::FloatPly ply = scaffold_test::ReadFloatPly(path);
  ply.names[ply.Column("rot_3")] = "rot_w";
  scaffold_test::WriteFloatPly(path, ply);
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "element vertex property rot_w", {"no numeric suffix"}));
}

TEST(ScaffoldErrorsTest, PlyPropertyOrderIsFreeAsInTheReference) {
  // load_ply_sparse_gaussian selects by prefix and sorts by suffix: a header in
  // another order (reversed here) reads the same.
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "point_cloud.ply");
  scaffold_test::FloatPly ply = scaffold_test::ReadFloatPly(path);
  std::reverse(ply.names.begin(), ply.names.end());
  for (auto& row : ply.rows) std::reverse(row.begin(), row.end());
  scaffold_test::WriteFloatPly(path, ply);
  EXPECT_EQ(ReadScaffoldCheckpoint(c.Path()), ReadScaffoldCheckpoint(scaffold_test::FixturePath("default")));
}

// --- the MLP archives ---

TEST(ScaffoldErrorsTest, TruncatedPt) {
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "cov_mlp.pt");
  const std::string bytes = scaffold_test::ReadFile(path);
  scaffold_test::WriteFile(path, bytes.substr(0, bytes.size() * 2 / 3));
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "file", {"truncated or corrupt zip archive"}));
}

TEST(ScaffoldErrorsTest, PtThatIsNotAZip) {
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "opacity_mlp.pt");
  scaffold_test::WriteFile(path, "version https://git-lfs.github.com/spec/v1\n");  // a Git LFS pointer
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "file", {"not a zip archive"}));
}

TEST(ScaffoldErrorsTest, MissingMlp) {
  CaseCopy c("default");
  fs::remove(c.Path(kIt30000 + "color_mlp.pt"));
  EXPECT_TRUE(FailsWith(Reader(c.Path()), c.Path(kIt30000 + "color_mlp.pt"), "file",
                        {"missing", "save_mlp_checkpoints"}));
}

TEST(ScaffoldErrorsTest, MissingFeatureBankAndEmbedding) {
  CaseCopy c("full");
  fs::remove(c.Path(kIt30000 + "feature_bank_mlp.pt"));
  EXPECT_TRUE(FailsWith(Reader(c.Path()), c.Path(kIt30000 + "feature_bank_mlp.pt"), "file",
                        {"missing", "use_feat_bank True"}));
  CaseCopy d("full");
  fs::remove(d.Path(kIt30000 + "embedding_appearance.pt"));
  EXPECT_TRUE(FailsWith(Reader(d.Path()), d.Path(kIt30000 + "embedding_appearance.pt"), "file",
                        {"missing", "appearance_dim 8"}));
}

TEST(ScaffoldErrorsTest, OutputShapeDoesNotMatchNOffsets) {
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "cov_mlp.pt");
  std::string pkl = scaffold_test::ReadZipEntry(path, "data.pkl");
  const std::string size_70_32 = "(K\x46K\x20t";  // 2.weight's size tuple (70, 32)
  ASSERT_NE(pkl.find(size_70_32), std::string::npos);
  pkl.replace(pkl.find(size_70_32), size_70_32.size(), "(K\x3cK\x20t");  // (60, 32)
  scaffold_test::ReplaceZipEntry(path, "data.pkl", pkl);
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "2.weight",
                        {"shape [60, 32], expected [70, 32] for n_offsets 10, feat_dim 32"}));
}

TEST(ScaffoldErrorsTest, InputShapeDoesNotMatchTheDistanceFlag) {
  CaseCopy c("default");
  scaffold_test::ReplaceInFile(c.Path("cfg_args"), "add_cov_dist=False", "add_cov_dist=True");
  EXPECT_TRUE(FailsWith(Reader(c.Path()), c.Path(kIt30000 + "cov_mlp.pt"), "0.weight",
                        {"shape [32, 35], expected [32, 36] for feat_dim 32, add_cov_dist True"}));
}

TEST(ScaffoldErrorsTest, SwappedMlpFilesAreNamed) {
  CaseCopy c("default");
  const std::string opacity = c.Path(kIt30000 + "opacity_mlp.pt");
  const std::string color = c.Path(kIt30000 + "color_mlp.pt");
  fs::rename(opacity, c.Path("tmp.pt"));
  fs::rename(color, opacity);
  fs::rename(c.Path("tmp.pt"), color);
  EXPECT_TRUE(FailsWith(Reader(c.Path()), opacity, "3", {"Sigmoid", "expected torch.nn.Tanh"}));
}

TEST(ScaffoldErrorsTest, NanWeights) {
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "cov_mlp.pt");
  std::string storage = scaffold_test::ReadZipEntry(path, "data/2");  // 2.weight's storage (key "2")
  ASSERT_EQ(storage.size(), 70u * 32u * 4u);
  const std::string nan = FloatBytes({std::numeric_limits<float>::quiet_NaN()});
  storage.replace(7 * 4, 4, nan);
  scaffold_test::ReplaceZipEntry(path, "data/2", storage);
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "2.weight", {"element 7 (index [0, 7]) is nan"}));
}

TEST(ScaffoldErrorsTest, InfiniteEmbedding) {
  CaseCopy c("full");
  const std::string path = c.Path(kIt30000 + "embedding_appearance.pt");
  std::string storage = scaffold_test::ReadZipEntry(path, "data/0");
  storage.replace(9 * 4, 4, FloatBytes({-std::numeric_limits<float>::infinity()}));
  scaffold_test::ReplaceZipEntry(path, "data/0", storage);
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "embedding.weight", {"element 9 (index [1, 1]) is -inf"}));
}

TEST(ScaffoldErrorsTest, EmbeddingWidthDoesNotMatchAppearanceDim) {
  CaseCopy c("full");
  const std::string path = c.Path(kIt30000 + "embedding_appearance.pt");
  std::string pkl = scaffold_test::ReadZipEntry(path, "data.pkl");
  const std::string size_6_8 = "(K\x06K\x08t";
  ASSERT_NE(pkl.find(size_6_8), std::string::npos);
  pkl.replace(pkl.find(size_6_8), size_6_8.size(), "(K\x06K\x04t");
  scaffold_test::ReplaceZipEntry(path, "data.pkl", pkl);
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "embedding.weight",
                        {"shape [6, 4], expected [num_cameras, 8] for appearance_dim 8"}));
}

TEST(ScaffoldErrorsTest, MissingDataPkl) {
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "cov_mlp.pt");
  scaffold_test::DeleteZipEntry(path, "data.pkl");
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "data.pkl", {"no entry <folder>/data.pkl"}));
}

TEST(ScaffoldErrorsTest, MissingStorage) {
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "cov_mlp.pt");
  scaffold_test::DeleteZipEntry(path, "data/3");
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "2.bias", {"no entry <folder>/data/3"}));
}

TEST(ScaffoldErrorsTest, WrongTensorDtype) {
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "cov_mlp.pt");
  std::string pkl = scaffold_test::ReadZipEntry(path, "data.pkl");
  pkl.replace(pkl.find("FloatStorage"), 12, "HalfStorage");  // GLOBAL's text argument: any length
  scaffold_test::ReplaceZipEntry(path, "data.pkl", pkl);
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "0.weight", {"dtype is torch.HalfStorage, expected torch.FloatStorage"}));
}

TEST(ScaffoldErrorsTest, UnknownPickleOpcode) {
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "cov_mlp.pt");
  std::string pkl = scaffold_test::ReadZipEntry(path, "data.pkl");
  pkl[2] = '\xf0';  // the first opcode after PROTO 2
  scaffold_test::ReplaceZipEntry(path, "data.pkl", pkl);
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "cov_mlp/data.pkl", {"unknown pickle opcode 0xf0 at byte 2"}));
}

// --- checkpoints.pth (mode 'unite') ---

TEST(ScaffoldErrorsTest, UniteMissingStateDict) {
  CaseCopy c("unite");
  const std::string path = c.Path(kIt7000 + "checkpoints.pth");
  std::string pkl = scaffold_test::ReadZipEntry(path, "data.pkl");
  pkl.replace(pkl.find("cov_mlp"), 7, "cov_mlX");
  scaffold_test::ReplaceZipEntry(path, "data.pkl", pkl);
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "cov_mlp", {"missing", "mode='unite'"}));
}

TEST(ScaffoldErrorsTest, UniteShapeDoesNotMatchTheConfig) {
  CaseCopy c("unite");
  scaffold_test::ReplaceInFile(c.Path("cfg_args"), "add_color_dist=False", "add_color_dist=True");
  EXPECT_TRUE(FailsWith(Reader(c.Path()), c.Path(kIt7000 + "checkpoints.pth"), "color_mlp.0.weight",
                        {"shape [32, 35], expected [32, 36] for feat_dim 32, add_color_dist True, appearance_dim 0"}));
}

TEST(ScaffoldErrorsTest, UniteTruncated) {
  CaseCopy c("unite");
  const std::string path = c.Path(kIt7000 + "checkpoints.pth");
  scaffold_test::WriteFile(path, scaffold_test::ReadFile(path).substr(0, 100));
  EXPECT_TRUE(FailsWith(Reader(c.Path()), path, "file", {"truncated or corrupt zip archive"}));
}

// --- robustness: corrupted bytes give a FormatError or a valid model, never a crash ---

TEST(ScaffoldErrorsTest, CorruptedDataPklNeverCrashes) {
  CaseCopy c("default");
  const std::string path = c.Path(kIt30000 + "cov_mlp.pt");
  const std::string original = scaffold_test::ReadZipEntry(path, "data.pkl");
  int failures = 0, reads = 0;
  auto attempt = [&](const std::string& pkl) {
    scaffold_test::ReplaceZipEntry(path, "data.pkl", pkl);
    try {
      const ScaffoldGsModel model = ReadScaffoldCheckpoint(c.Path());
      EXPECT_EQ(model.Validate(), "");
      ++reads;
    } catch (const FormatError&) {
      ++failures;
    }
  };
  // Every 7th byte set to a few values, and a few truncations.
  for (std::size_t i = 2; i < original.size(); i += 7) {
    for (const char value : {'\x00', '\x7f', '\xff', 'h', 'q'}) {
      std::string pkl = original;
      pkl[i] = value;
      attempt(pkl);
    }
  }
  for (std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{3}, original.size() / 2, original.size() - 1})
    attempt(original.substr(0, n));
  EXPECT_GT(failures, 100);
  EXPECT_GT(reads, 0);  // some bytes (flags, the training attribute) do not matter
}

}  // namespace
}  // namespace ugs
