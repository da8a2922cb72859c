#include "ugs/query_sets/prior_errors.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>

#include "eval_test_util.h"
#include "ugs/eval/pose_eval.h"
#include "ugs/query_sets/prior_catalog.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

using namespace eval_test;  // Perturbed, PoseText, SomePose, TempDir, WriteText

FormatError ReadError(const TempDir& dir, const std::string& text) {
  const std::string path = dir.File("poses.txt");
  WriteText(path, text);
  try {
    ReadPoseLines(path);
  } catch (const FormatError& e) {
    return e;
  }
  ADD_FAILURE() << "no error for " << text;
  return FormatError("", "", "");
}

TEST(PriorErrorsTest, NormalisedNamesMeetAcrossStyles) {
  EXPECT_EQ(NormalizeImageName("seq-03-frame-000000.color.png"), "seq-03-frame-000000.color.png");
  EXPECT_EQ(NormalizeImageName("seq-03/frame-000000.color.png"), "seq-03-frame-000000.color.png");
  EXPECT_EQ(NormalizeImageName("./seq-03/frame-000000.color.png"), "seq-03-frame-000000.color.png");
  EXPECT_EQ(NormalizeImageName("seq2_frame00001.png"), NormalizeImageName("seq2/frame00001.png"));
  EXPECT_EQ(NormalizeImageName("data/frame-000361.color.jpg"), "frame-000361.color.jpg");
  EXPECT_NE(NormalizeImageName("seq-03-frame-000000.color.png"), NormalizeImageName("seq-04-frame-000000.color.png"));
}

TEST(PriorErrorsTest, ReadsBothFileKinds) {
  const TempDir dir;
  const std::string path = dir.File("poses.txt");
  WriteText(path, "# comment\n\n" + PoseText("seq-03-frame-000000.color.png", SomePose(1), " 0.07 0.0034 4221") +
                      "seq-03/frame-000001.color.png 0.970878 0.238647 -0.0010699 -0.0210307 -0.330594 1.023402 "
                      "-0.834216 526.22\n");
  const std::vector<PoseLine> lines = ReadPoseLines(path);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0].line, 3);
  EXPECT_EQ(lines[0].extra, (std::vector<double>{0.07, 0.0034, 4221}));
  EXPECT_LT(lines[0].cam_from_world.rotation.angularDistance(SomePose(1).rotation), 1e-15);
  EXPECT_EQ(lines[1].name, "seq-03/frame-000001.color.png");
  EXPECT_EQ(lines[1].extra, std::vector<double>{526.22});
  EXPECT_NEAR(lines[1].cam_from_world.rotation.norm(), 1.0, 1e-15);  // 6-digit quaternion normalised
  EXPECT_EQ(lines[1].cam_from_world.translation.z(), -0.834216);
}

TEST(PriorErrorsTest, MalformedLinesNameFileLineAndField) {
  const TempDir dir;
  const std::string good = "seq-03-frame-000000.color.png 1 0 0 0 0 0 0\n";
  struct Case {
    std::string text, field, message_part;
  };
  const Case cases[] = {
      {good + "a.png 1 0 0 0 0 0\n", "line 2", "7 fields"},
      {"a.png 1 0 0 0 0 x 0\n", "line 1 ty", "not a finite number: \"x\""},
      {"a.png 1 0 0 0 0 0 nan\n", "line 1 tz", "not a finite number"},
      {"a.png 0 0 0 0 0 0 0\n", "line 1 qvec", "zero quaternion"},
      {"a.png 0.5 0 0 0 0 0 0\n", "line 1 qvec", "norm 0.5"},
      {"a.png 1 0 0 0 0 0 0 0.1 abc\n", "line 1 field 10", "abc"},
      {good + "seq-03/frame-000000.color.png 1 0 0 0 0 0 0\n", "line 2", "duplicate"},
  };
  for (const Case& c : cases) {
    const FormatError error = ReadError(dir, c.text);
    EXPECT_EQ(error.file(), dir.File("poses.txt"));
    EXPECT_EQ(error.field(), c.field) << error.what();
    EXPECT_NE(std::string(error.what()).find(c.message_part), std::string::npos) << error.what();
  }
  EXPECT_THROW(ReadPoseLines(dir.File("absent.txt")), FormatError);
}

// Priors with known errors in ACE style, truths in pgt style: the join finds
// each, in prior order, and measures the constructed errors.
TEST(PriorErrorsTest, JoinsFixtureAndMeasuresKnownErrors) {
  const TempDir dir;
  std::string priors_text, truths_text;
  for (int i = 0; i < 6; ++i) {
    const Rigid3d truth = SomePose(i);
    const Rigid3d prior = Perturbed(truth, 0.5 + i, Eigen::Vector3d(1, -i, 2), Eigen::Vector3d(0.01 * (i + 1), 0, 0.02));
    char name[64];
    std::snprintf(name, sizeof(name), "seq-0%d-frame-00000%d.color.png", i % 2 + 1, i);
    priors_text += PoseText(name, prior);
    std::string pgt_name = name;
    pgt_name[6] = '/';  // "seq-01/frame-..."
    if (i != 4) truths_text += PoseText(pgt_name, truth, " 526.22");
  }
  truths_text += PoseText("seq-09/frame-000000.color.png", SomePose(9), " 526.22");  // truth without prior
  WriteText(dir.File("priors.txt"), priors_text);
  WriteText(dir.File("truth.txt"), truths_text);
  const PriorJoin join = JoinPriorsWithTruth(ReadPoseLines(dir.File("priors.txt")), ReadPoseLines(dir.File("truth.txt")));
  EXPECT_EQ(join.priors, 6u);
  EXPECT_EQ(join.truths, 6u);
  EXPECT_EQ(join.unmatched_priors, std::vector<std::string>{"seq-01-frame-000004.color.png"});
  ASSERT_EQ(join.errors.size(), 5u);
  const int expected_index[] = {0, 1, 2, 3, 5};
  for (std::size_t k = 0; k < join.errors.size(); ++k) {
    const int i = expected_index[k];
    EXPECT_NEAR(join.errors[k].rotation_deg, 0.5 + i, 1e-9);
    EXPECT_NEAR(join.errors[k].translation_m, std::hypot(0.01 * (i + 1), 0.02), 1e-12);
    EXPECT_TRUE(join.errors[k].has_direction);
    // E * T_gt reproduces the prior.
    const Rigid3d truth = SomePose(i);
    const Rigid3d prior = Perturbed(truth, 0.5 + i, Eigen::Vector3d(1, -i, 2), Eigen::Vector3d(0.01 * (i + 1), 0, 0.02));
    const PoseError back = ComputePoseError(ApplyPriorError(join.errors[k], truth, 1.0, 0), prior);
    EXPECT_LT(back.translation_m, 1e-12);
    EXPECT_LT(back.rotation_deg, 1e-9);
  }
}

// E does not depend on the world frame: moving and turning the world (the same
// rigid change on both poses) leaves it unchanged.
TEST(PriorErrorsTest, ErrorIsIndependentOfTheWorldFrame) {
  const Rigid3d truth = SomePose(3);
  const Rigid3d prior = Perturbed(truth, 4, Eigen::Vector3d(0, 1, 1), Eigen::Vector3d(0.3, -0.1, 0.05));
  const Rigid3d old_from_new(Eigen::Quaterniond(Eigen::AngleAxisd(1.1, Eigen::Vector3d(1, 2, 3).normalized())),
                             Eigen::Vector3d(100, -40, 7));
  const PriorError a = MakePriorError("a", prior, truth);
  const PriorError b = MakePriorError("a", prior * old_from_new, truth * old_from_new);
  EXPECT_LT(a.prior_from_truth.rotation.angularDistance(b.prior_from_truth.rotation), 1e-12);
  EXPECT_LT((a.prior_from_truth.translation - b.prior_from_truth.translation).norm(), 1e-10);
  EXPECT_NEAR(a.translation_m, b.translation_m, 1e-10);
}

PriorErrorDistribution FixtureDistribution() {
  PriorErrorDistribution d;
  d.estimator = "fixture";
  d.dataset = "7Scenes_pgt";
  for (int i = 0; i < 7; ++i) {
    const Rigid3d truth = SomePose(i);
    d.errors.push_back(MakePriorError(
        "e" + std::to_string(i), Perturbed(truth, 1 + 3 * i, Eigen::Vector3d(i, 1, 0), Eigen::Vector3d(0.05 * i, 0.1, 0)),
        truth));
  }
  PriorError magnitude_only;
  magnitude_only.name = "columns";
  magnitude_only.rotation_deg = 7.5;
  magnitude_only.translation_m = 0.4;
  magnitude_only.has_direction = false;
  d.errors.push_back(magnitude_only);
  return d;
}

TEST(PriorErrorsTest, DrawingIsSeededDeterministicAndPreservesMagnitudes) {
  const PriorErrorDistribution d = FixtureDistribution();
  DrawOptions options;
  options.seed = 42;
  options.translation_scale = 2.5;
  std::vector<std::size_t> used(d.errors.size(), 0);
  for (uint64_t q = 0; q < 40; ++q) {
    const Rigid3d truth = SomePose(int(q % 9));
    for (uint64_t k = 0; k < 3; ++k) {
      const DrawnPrior a = DrawPrior(d, truth, q, k, options);
      const DrawnPrior b = DrawPrior(d, truth, q, k, options);  // same key: same draw
      EXPECT_EQ(a.error_index, b.error_index);
      EXPECT_EQ(a.cam_from_world.translation, b.cam_from_world.translation);
      ++used[a.error_index];
      const PriorError& e = d.errors[a.error_index];
      const PoseError drawn = ComputePoseError(a.cam_from_world, truth);
      EXPECT_NEAR(drawn.rotation_deg, e.rotation_deg, 1e-9);
      EXPECT_NEAR(drawn.translation_m, 2.5 * e.translation_m, 1e-11);
    }
  }
  for (std::size_t i = 0; i < used.size(); ++i) EXPECT_GT(used[i], 0u) << "error " << i << " never drawn";
  // Another seed, other draws.
  DrawOptions other = options;
  other.seed = 43;
  int differ = 0;
  for (uint64_t q = 0; q < 20; ++q) {
    differ += DrawPrior(d, SomePose(1), q, 0, options).error_index != DrawPrior(d, SomePose(1), q, 0, other).error_index;
  }
  EXPECT_GT(differ, 5);
  // Magnitude-only errors get random directions that still depend only on the key.
  PriorErrorDistribution columns;
  columns.errors = {d.errors.back()};
  const Rigid3d p1 = DrawPrior(columns, SomePose(2), 0, 0, options).cam_from_world;
  const Rigid3d p2 = DrawPrior(columns, SomePose(2), 1, 0, options).cam_from_world;
  EXPECT_GT((CameraCentreInWorld(p1) - CameraCentreInWorld(p2)).norm(), 1e-3);
  EXPECT_EQ(DrawPrior(columns, SomePose(2), 1, 0, options).cam_from_world.translation, p2.translation);
  // Invalid input.
  EXPECT_THROW(DrawPrior(PriorErrorDistribution{}, SomePose(0), 0, 0, options), std::invalid_argument);
  other.translation_scale = -1;
  EXPECT_FALSE(other.Validate().empty());
  EXPECT_THROW(DrawPrior(d, SomePose(0), 0, 0, other), std::invalid_argument);
}

TEST(PriorErrorsTest, DrawnPriorKeepsTheDirectionInTheCameraFrame) {
  // A prior 10 cm in front of the true camera stays in front of a new camera,
  // whatever that camera's pose in its world.
  const Rigid3d truth = SomePose(0);
  const Eigen::Vector3d forward = truth.rotation.conjugate() * Eigen::Vector3d(0, 0, 1);
  PriorErrorDistribution d;
  d.errors.push_back(MakePriorError("f", Perturbed(truth, 0, Eigen::Vector3d(0, 0, 1), 0.1 * forward), truth));
  const Rigid3d other = SomePose(5);
  const Rigid3d drawn = DrawPrior(d, other, 0, 0, DrawOptions{}).cam_from_world;
  const Eigen::Vector3d offset_in_cam = other.rotation * (CameraCentreInWorld(drawn) - CameraCentreInWorld(other));
  EXPECT_LT((offset_in_cam - Eigen::Vector3d(0, 0, 0.1)).norm(), 1e-12);
}

TEST(PriorErrorsTest, StatsAreNumpyMedianAndPercentile) {
  std::vector<PriorError> errors;
  for (double t : {0.05, 0.01, 0.03, 0.02, 0.04, 0.10, 1.5, 0.06, 0.07, 0.08}) {
    PriorError e;
    e.translation_m = t;
    e.rotation_deg = 10 * t;
    errors.push_back(e);
  }
  const ErrorStats s = ComputeErrorStats(errors);
  EXPECT_EQ(s.count, 10u);
  EXPECT_NEAR(s.median_translation_m, 0.055, 1e-15);  // (0.05 + 0.06) / 2
  EXPECT_NEAR(s.p90_translation_m, 0.10 + 0.1 * (1.5 - 0.10), 1e-12);  // position 8.1
  EXPECT_EQ(s.max_translation_m, 1.5);
  EXPECT_NEAR(s.median_rotation_deg, 0.55, 1e-12);
  EXPECT_EQ(ComputeErrorStats({}).count, 0u);
}

TEST(PriorErrorsTest, ErrorColumnsAndTheirCheck) {
  const TempDir dir;
  const Rigid3d truth = SomePose(2);
  const Rigid3d prior = Perturbed(truth, 1.25, Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 0.03, 0.04));
  WriteText(dir.File("p.txt"), PoseText("a.png", prior, " 1.25 0.05 900") + PoseText("b.png", prior, " 1.5 0.05 900"));
  WriteText(dir.File("t.txt"), PoseText("a.png", truth) + PoseText("b.png", truth));
  const std::vector<PoseLine> priors = ReadPoseLines(dir.File("p.txt"));
  const std::vector<PriorError> columns = PriorErrorsFromColumns(priors);
  ASSERT_EQ(columns.size(), 2u);
  EXPECT_FALSE(columns[0].has_direction);
  EXPECT_EQ(columns[1].rotation_deg, 1.5);
  const ErrorColumnCheck check = CheckErrorColumns(priors, ReadPoseLines(dir.File("t.txt")));
  EXPECT_EQ(check.compared, 2u);
  EXPECT_NEAR(check.max_rotation_diff_deg, 0.25, 1e-9);  // b's column is 0.25 deg off
  EXPECT_LT(check.max_translation_diff_m, 1e-12);
  WriteText(dir.File("bad.txt"), PoseText("a.png", prior, " 1.25"));
  EXPECT_THROW(PriorErrorsFromColumns(ReadPoseLines(dir.File("bad.txt"))), std::invalid_argument);
}

// A priors folder in the shared layout, written by the test.
TEST(PriorErrorsTest, CatalogOnAFixtureFolder) {
  const TempDir dir;
  const std::string root = dir.path().string();
  std::string ace_cambridge, glace_cambridge, dfnet_cambridge, dfnet_chess, pgt_chess;
  for (int i = 0; i < 4; ++i) {
    const Rigid3d truth = SomePose(i);
    const Rigid3d near = Perturbed(truth, 0.2, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.1, 0, 0));
    const Rigid3d far = Perturbed(truth, 3, Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, 1.0 + i));
    ace_cambridge += PoseText("seq2_frame0000" + std::to_string(i) + ".png", near, " 0.2 0.1 2000");
    // GLACE: exact on image 0 (own error 0), worse than ACE elsewhere.
    glace_cambridge += PoseText("seq2_frame0000" + std::to_string(i) + ".png", i == 0 ? truth : far,
                                i == 0 ? " 0 0 2000" : " 3 1.5 2000");
    dfnet_cambridge += PoseText("seq2/frame0000" + std::to_string(i) + ".png", far);
    dfnet_chess += PoseText("seq-03/frame-00000" + std::to_string(i) + ".color.png", far);
    pgt_chess += PoseText("seq-03/frame-00000" + std::to_string(i) + ".color.png", truth, " 526.22");
  }
  WriteText(dir.File("gscpr_coarse_poses/ace/Cambridge/poses_Cambridge_KingsCollege_.txt"), ace_cambridge);
  WriteText(dir.File("gscpr_coarse_poses/glace/Cambridge/poses_Cambridge_KingsCollege_.txt"), glace_cambridge);
  WriteText(dir.File("gscpr_coarse_poses/dfnet/Cambridge/poses_Cambridge_KingsCollege_.txt"), dfnet_cambridge);
  WriteText(dir.File("gscpr_coarse_poses/dfnet/7Scenes_pgt/poses_pgt_7scenes_chess_.txt"), dfnet_chess);
  WriteText(dir.File("gscpr_coarse_poses/dfnet/7Scenes_pgt/README.md"), "not a pose file");
  WriteText(dir.File("visloc_pgt/pgt/sfm/7scenes/chess_test.txt"), pgt_chess);

  const std::vector<PriorSource> sources = ListPriorSources(root);
  ASSERT_EQ(sources.size(), 4u);
  EXPECT_EQ(sources[0].estimator, "ace");
  EXPECT_EQ(sources[1].dataset, "7Scenes_pgt");
  EXPECT_EQ(sources[1].scene, "chess");
  EXPECT_FALSE(sources[1].truth_path.empty());
  EXPECT_TRUE(sources[2].truth_path.empty());
  EXPECT_EQ(sources[3].estimator, "glace");

  const PriorErrorDistribution chess = LoadPriorErrorDistribution(root, "DFNet/7scenes/chess");
  EXPECT_EQ(chess.reference, ErrorReference::kPseudoGroundTruth);
  EXPECT_EQ(chess.Label(), "dfnet/7Scenes_pgt/chess");
  ASSERT_EQ(chess.errors.size(), 4u);
  EXPECT_NEAR(chess.errors[3].translation_m, 4.0, 1e-9);
  EXPECT_NEAR(chess.errors[3].rotation_deg, 3.0, 1e-9);

  const PriorErrorDistribution ace = LoadPriorErrorDistribution(root, "ace/cambridge");
  EXPECT_EQ(ace.reference, ErrorReference::kErrorColumns);
  EXPECT_EQ(ace.scene, "");
  EXPECT_FALSE(ace.errors[0].has_direction);

  // DFNet on Cambridge: per image against the reference with the smaller own
  // error: GLACE on image 0 (exact), ACE (0.1 m off the truth) elsewhere.
  const PriorErrorDistribution dfnet = LoadPriorErrorDistribution(root, "dfnet/Cambridge/KingsCollege");
  EXPECT_EQ(dfnet.reference, ErrorReference::kReferenceEstimator);
  ASSERT_EQ(dfnet.errors.size(), 4u);
  EXPECT_NEAR(dfnet.errors[0].translation_m, 1.0, 1e-9);
  EXPECT_NEAR(dfnet.errors[0].rotation_deg, 3.0, 1e-9);
  for (int i = 1; i < 4; ++i) {
    EXPECT_TRUE(dfnet.errors[i].has_direction);
    EXPECT_NEAR(dfnet.errors[i].translation_m, std::hypot(0.1, 1.0 + i), 1e-9);
  }
  EXPECT_NE(dfnet.reference_note.find("glace 1, ace 3"), std::string::npos) << dfnet.reference_note;

  EXPECT_THROW(LoadPriorErrorDistribution(root, "dfnet"), std::invalid_argument);
  EXPECT_THROW(LoadPriorErrorDistribution(root, "dfnet/8scenes"), std::invalid_argument);
  try {
    LoadPriorErrorDistribution(root, "dfnet/7Scenes_pgt/stairs");
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("chess"), std::string::npos) << e.what();  // names what exists
  }
  EXPECT_TRUE(ListPriorSources(root + "/absent").empty());
}

// ---- The real files (../shared/data/priors), skipped when absent ----

class RealPriorsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = eval_test::SharedPriorsDir().string();
    if (!std::filesystem::is_directory(dir_ + "/gscpr_coarse_poses") ||
        !std::filesystem::is_directory(dir_ + "/visloc_pgt")) {
      GTEST_SKIP() << "real prior files not found under " << dir_ << " (set UGS_SHARED_DATA)";
    }
  }
  std::string dir_;
};

// ACE's and GLACE's own error columns are errors against pgt/sfm: the errors
// computed here must reproduce them, for every scene of 7-Scenes and
// 12-Scenes, to the precision of their float32 poses.
TEST_F(RealPriorsTest, ComputedErrorsReproduceTheErrorColumns) {
  std::size_t files = 0;
  for (const PriorSource& source : ListPriorSources(dir_)) {
    if (source.truth_path.empty()) continue;
    const std::vector<PoseLine> priors = ReadPoseLines(source.prior_path);
    if (priors.empty() || priors.front().extra.size() < 2) continue;
    const ErrorColumnCheck check = CheckErrorColumns(priors, ReadPoseLines(source.truth_path));
    EXPECT_EQ(check.compared, priors.size()) << source.prior_path;
    // Measured: at most 2e-6 m and 5e-5 deg over all 38 files.
    EXPECT_LT(check.max_translation_diff_m, 1e-5) << source.prior_path;
    EXPECT_LT(check.max_rotation_diff_deg, 2e-3) << source.prior_path;
    ++files;
  }
  EXPECT_GE(files, 1u);
}

TEST_F(RealPriorsTest, EveryFileLoadsAndDfnetMatchesTheKnownFigures) {
  const std::vector<PriorSource> sources = ListPriorSources(dir_);
  EXPECT_GE(sources.size(), 4u);
  for (const PriorSource& source : sources) {
    const PriorErrorDistribution d = LoadPriorErrors(dir_, source);
    EXPECT_FALSE(d.errors.empty()) << source.prior_path;
  }
  // The data README: DFNet about 3 cm / 1.1 deg on chess, 12 cm / 2.6 deg on
  // stairs, 0.7 m / 2.4 deg on Kings College.
  const ErrorStats chess = LoadPriorErrorDistribution(dir_, "dfnet/7Scenes_pgt/chess").Stats();
  EXPECT_EQ(chess.count, 2000u);
  EXPECT_NEAR(chess.median_translation_m, 0.03, 0.01);
  EXPECT_NEAR(chess.median_rotation_deg, 1.1, 0.3);
  const ErrorStats stairs = LoadPriorErrorDistribution(dir_, "dfnet/7Scenes_pgt/stairs").Stats();
  EXPECT_NEAR(stairs.median_translation_m, 0.12, 0.03);
  EXPECT_NEAR(stairs.median_rotation_deg, 2.6, 0.5);
  const PriorErrorDistribution kings = LoadPriorErrorDistribution(dir_, "dfnet/Cambridge/KingsCollege");
  EXPECT_EQ(kings.reference, ErrorReference::kReferenceEstimator);
  EXPECT_NEAR(kings.Stats().median_translation_m, 0.7, 0.25);
  EXPECT_NEAR(kings.Stats().median_rotation_deg, 2.4, 0.8);
}

}  // namespace
}  // namespace ugs
