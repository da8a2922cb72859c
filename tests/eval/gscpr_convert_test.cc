#include "ugs/query_sets/gscpr_convert.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "eval_test_util.h"
#include "ugs/eval/pose_eval.h"
#include "ugs/query_sets/prior_catalog.h"
#include "ugs/formats/error.h"
#include "ugs/formats/results.h"

namespace ugs {
namespace {

using namespace eval_test;  // Perturbed, PoseText, SomePose, TempDir, WriteText

TEST(GscprConvertTest, ImageNamesInBothLayouts) {
  const auto k7 = BenchmarkDataset::k7Scenes, k12 = BenchmarkDataset::k12Scenes, kc = BenchmarkDataset::kCambridge;
  EXPECT_EQ(DatasetImageName(k7, "seq-03-frame-000000.color.png"), "seq-03/frame-000000.color.png");
  EXPECT_EQ(DatasetImageName(k7, "seq-03/frame-000000.color.png"), "seq-03/frame-000000.color.png");
  EXPECT_EQ(FlatImageName(k7, "seq-03/frame-000000.color.png"), "seq-03-frame-000000.color.png");
  EXPECT_EQ(DatasetImageName(k12, "frame-000000.color.jpg"), "data/frame-000000.color.jpg");
  EXPECT_EQ(FlatImageName(k12, "data/frame-000000.color.jpg"), "frame-000000.color.jpg");
  EXPECT_EQ(DatasetImageName(kc, "seq2_frame00001.png"), "seq2/frame00001.png");
  EXPECT_EQ(DatasetImageName(kc, "seq2/frame00001.png"), "seq2/frame00001.png");
  EXPECT_EQ(FlatImageName(kc, "seq2/frame00001.png"), "seq2_frame00001.png");
  EXPECT_THROW(DatasetImageName(k7, "frame-000000.color.png"), std::invalid_argument);
  EXPECT_THROW(DatasetImageName(kc, "img.png"), std::invalid_argument);
}

TEST(GscprConvertTest, CamerasAndDatasetNames) {
  EXPECT_EQ(ParseBenchmarkDataset("7Scenes"), BenchmarkDataset::k7Scenes);
  EXPECT_EQ(ParseBenchmarkDataset("12scenes_pgt"), BenchmarkDataset::k12Scenes);
  EXPECT_EQ(ParseBenchmarkDataset("Cambridge"), BenchmarkDataset::kCambridge);
  EXPECT_THROW(ParseBenchmarkDataset("kitti"), std::invalid_argument);
  EXPECT_EQ(SevenScenesFocal("chess"), 526.22);
  EXPECT_EQ(SevenScenesFocal("Stairs"), 525.505);
  EXPECT_THROW(SevenScenesFocal("kitchen"), std::invalid_argument);
  const PinholeCamera c = BenchmarkCamera(BenchmarkDataset::kCambridge, 1670);
  EXPECT_EQ(c.width, 1920);
  EXPECT_EQ(c.height, 1080);
  EXPECT_EQ(c.cx, 959.5);
  EXPECT_EQ(c.cy, 539.5);
  EXPECT_EQ(BenchmarkCamera(BenchmarkDataset::k12Scenes, 1172.29).cx, 647.5);
}

TEST(GscprConvertTest, SevenScenesWithGroundTruth) {
  const TempDir dir;
  const Rigid3d truth0 = SomePose(0), truth1 = SomePose(1);
  const Rigid3d prior0 = Perturbed(truth0, 2, Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0.05, 0, 0));
  WriteText(dir.File("poses_pgt_7scenes_chess_.txt"),
            PoseText("seq-03-frame-000000.color.png", prior0, " 2.0 0.05 3000") +
                PoseText("seq-03-frame-000001.color.png", truth1, " 0 0 3000") +
                PoseText("seq-05-frame-000000.color.png", truth1, " 0 0 3000"));
  WriteText(dir.File("chess_test.txt"), PoseText("seq-03/frame-000000.color.png", truth0, " 526.22") +
                                            PoseText("seq-03/frame-000001.color.png", truth1, " 526.22"));
  GscprConvertOptions options;
  options.coarse_path = dir.File("poses_pgt_7scenes_chess_.txt");
  options.scene = "chess";
  options.images_root = "/data/7scenes/chess";
  options.ground_truth_path = dir.File("chess_test.txt");
  options.source = "ace";
  GscprConvertSummary summary;
  const QuerySet set = ConvertGscprPriors(options, &summary);
  ASSERT_EQ(set.queries.size(), 3u);
  EXPECT_EQ(summary.with_ground_truth, 2u);
  EXPECT_EQ(summary.focal_min, 526.22);
  const Query& q = set.queries[0];
  EXPECT_EQ(q.name, "seq-03/frame-000000.color.png");
  EXPECT_EQ(q.image_path, "/data/7scenes/chess/seq-03/frame-000000.color.png");
  EXPECT_EQ(q.camera.width, 640);
  EXPECT_EQ(q.camera.fx, 526.22);
  EXPECT_EQ(q.camera.cx, 319.5);
  EXPECT_EQ(q.camera.cy, 239.5);
  ASSERT_EQ(q.priors.size(), 1u);
  EXPECT_EQ(q.priors[0].source, "ace");
  ASSERT_TRUE(q.ground_truth.has_value());
  const PoseError error = ComputePoseError(q.priors[0].cam_from_world, *q.ground_truth);
  EXPECT_NEAR(error.rotation_deg, 2, 1e-9);
  EXPECT_NEAR(error.translation_m, 0.05, 1e-12);
  EXPECT_FALSE(set.queries[2].ground_truth.has_value());
  EXPECT_EQ(set.queries[2].name, "seq-05/frame-000000.color.png");

  options.flat_names = true;
  EXPECT_EQ(ConvertGscprPriors(options).queries[0].image_path, "/data/7scenes/chess/seq-03-frame-000000.color.png");
  options.scene = "kitchen";  // unknown: no focal
  EXPECT_THROW(ConvertGscprPriors(options), std::invalid_argument);
  options.focal = 520;  // unless given
  EXPECT_EQ(ConvertGscprPriors(options).queries[0].camera.fx, 520);
}

TEST(GscprConvertTest, TwelveScenesFocalFromTheGroundTruth) {
  const TempDir dir;
  WriteText(dir.File("coarse.txt"), PoseText("frame-000000.color.jpg", SomePose(2)));
  WriteText(dir.File("pgt.txt"), PoseText("data/frame-000000.color.jpg", SomePose(2), " 1172.29"));
  GscprConvertOptions options;
  options.coarse_path = dir.File("coarse.txt");
  options.dataset = BenchmarkDataset::k12Scenes;
  options.images_root = "root";
  options.source = "marepo";
  EXPECT_THROW(ConvertGscprPriors(options), std::invalid_argument);  // no focal source
  options.ground_truth_path = dir.File("pgt.txt");
  const QuerySet set = ConvertGscprPriors(options);
  ASSERT_EQ(set.queries.size(), 1u);
  EXPECT_EQ(set.queries[0].name, "data/frame-000000.color.jpg");
  EXPECT_EQ(set.queries[0].image_path, "root/data/frame-000000.color.jpg");
  EXPECT_EQ(set.queries[0].camera.fx, 1172.29);
  EXPECT_EQ(set.queries[0].camera.width, 1296);
  EXPECT_EQ(set.queries[0].camera.height, 968);
}

TEST(GscprConvertTest, CambridgeFocalFromAceCalibration) {
  const TempDir dir;
  WriteText(dir.File("coarse.txt"), PoseText("seq2/frame00001.png", SomePose(3)));
  GscprConvertOptions options;
  options.coarse_path = dir.File("coarse.txt");
  options.dataset = BenchmarkDataset::kCambridge;
  options.images_root = "cambridge/KingsCollege";
  options.source = "dfnet";
  EXPECT_THROW(ConvertGscprPriors(options), std::invalid_argument);  // no focal source
  options.calibration_dir = dir.File("calibration/x.txt");
  options.calibration_dir = std::filesystem::path(options.calibration_dir).parent_path().string();
  EXPECT_THROW(ConvertGscprPriors(options), FormatError);  // folder without the image's file
  WriteText(dir.File("calibration/seq2_frame00001.txt"), "744.0\n");
  const QuerySet set = ConvertGscprPriors(options);
  EXPECT_DOUBLE_EQ(set.queries[0].camera.fx, 744.0 * 2.25);
  EXPECT_EQ(set.queries[0].camera.width, 1920);
  EXPECT_EQ(set.queries[0].name, "seq2/frame00001.png");
  EXPECT_FALSE(set.queries[0].ground_truth.has_value());
}

// The converted real file, its priors evaluated as results, gives the same
// median as the prior error distribution: the two code paths agree.
TEST(GscprConvertTest, RealDfnetChessEvaluatesLikeItsDistribution) {
  const std::filesystem::path priors = eval_test::SharedPriorsDir();
  const std::filesystem::path coarse = priors / "gscpr_coarse_poses/dfnet/7Scenes_pgt/poses_pgt_7scenes_chess_.txt";
  const std::filesystem::path pgt = priors / "visloc_pgt/pgt/sfm/7scenes/chess_test.txt";
  if (!std::filesystem::exists(coarse) || !std::filesystem::exists(pgt)) {
    GTEST_SKIP() << "real prior files not found under " << priors << " (set UGS_SHARED_DATA)";
  }
  GscprConvertOptions options;
  options.coarse_path = coarse.string();
  options.scene = "chess";
  options.images_root = "/nonexistent/7scenes/chess";
  options.ground_truth_path = pgt.string();
  options.source = "dfnet";
  GscprConvertSummary summary;
  const QuerySet set = ConvertGscprPriors(options, &summary);
  EXPECT_EQ(set.queries.size(), 2000u);
  EXPECT_EQ(summary.with_ground_truth, 2000u);
  ResultSet results;
  for (const Query& q : set.queries) {
    QueryResult r;
    r.name = q.name;
    r.status = QueryStatus::kOk;
    r.cam_from_world = q.priors[0].cam_from_world;
    results.results.push_back(r);
  }
  const EvalReport report = Evaluate(set, results);
  const ErrorStats stats = LoadPriorErrorDistribution(priors.string(), "dfnet/7Scenes_pgt/chess").Stats();
  EXPECT_NEAR(report.refined.median_translation_m, stats.median_translation_m, 1e-12);
  EXPECT_NEAR(report.refined.median_rotation_deg, stats.median_rotation_deg, 1e-9);
  EXPECT_NEAR(report.prior.median_translation_m, stats.median_translation_m, 1e-12);
}

}  // namespace
}  // namespace ugs
