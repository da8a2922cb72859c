#include "ugs/query_sets/query_builder.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "eval_test_util.h"
#include "ugs/eval/pose_eval.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

using namespace eval_test;  // Perturbed, SomePose, TempDir, WriteText

// The query part of a `ugs-map synth` folder: scene.json's file lists and the
// CAMERA.json files they name.
void WriteSceneFixture(const TempDir& dir, int count) {
  nlohmann::json cameras = nlohmann::json::array(), images = nlohmann::json::array();
  for (int i = 0; i < count; ++i) {
    const std::string stem = "000" + std::to_string(i);
    CameraJson camera;
    camera.camera = {320, 240, 262.5, 262.5, 159.5, 119.5, {}};
    camera.cam_from_world = SomePose(i);
    WriteCameraJson(dir.File("query/cameras/" + stem + ".json"), camera);
    cameras.push_back("query/cameras/" + stem + ".json");
    images.push_back("query/images/" + stem + ".png");
  }
  const nlohmann::json scene = {{"generator", "ugs-map synth"},
                                {"files", {{"query", {{"cameras", cameras}, {"images", images}}}}}};
  WriteText(dir.File("scene.json"), scene.dump(2));
}

PriorErrorDistribution Distribution() {
  PriorErrorDistribution d;
  d.estimator = "dfnet";
  d.dataset = "7Scenes_pgt";
  d.scene = "chess";
  for (int i = 0; i < 5; ++i) {
    const Rigid3d truth = SomePose(i + 3);
    d.errors.push_back(MakePriorError(
        "e", Perturbed(truth, 0.5 * (i + 1), Eigen::Vector3d(1, 0, i), Eigen::Vector3d(0.02 * (i + 1), 0.01, 0)),
        truth));
  }
  return d;
}

TEST(QueryBuilderTest, ReadsTheSynthSceneQueries) {
  const TempDir dir;
  WriteSceneFixture(dir, 3);
  const std::vector<PosedImage> images = ReadSynthSceneQueries(dir.path().string());
  ASSERT_EQ(images.size(), 3u);
  EXPECT_EQ(images[1].name, "0001");
  EXPECT_EQ(std::filesystem::path(images[1].image_path), dir.path() / "query/images/0001.png");
  EXPECT_EQ(images[1].camera.fx, 262.5);
  EXPECT_LT(ComputePoseError(images[2].cam_from_world, SomePose(2)).rotation_deg, 1e-9);

  WriteText(dir.File("scene.json"), R"({"files": {"query": {"cameras": ["query/cameras/0000.json"], "images": []}}})");
  EXPECT_THROW(ReadSynthSceneQueries(dir.path().string()), FormatError);
  WriteText(dir.File("scene.json"), R"({"files": {}})");
  EXPECT_THROW(ReadSynthSceneQueries(dir.path().string()), FormatError);
  EXPECT_THROW(ReadSynthSceneQueries(dir.File("absent")), FormatError);
}

TEST(QueryBuilderTest, DrawsPriorsPerQueryDeterministically) {
  const TempDir dir;
  WriteSceneFixture(dir, 6);
  const std::vector<PosedImage> images = ReadSynthSceneQueries(dir.path().string());
  const PriorErrorDistribution errors = Distribution();
  MakeQueriesOptions options;
  options.priors_per_query = 3;
  options.draw.seed = 7;
  options.draw.translation_scale = 0.5;
  MakeQueriesSummary summary;
  const QuerySet set = MakeQueriesWithDrawnPriors(images, errors, options, &summary);
  ASSERT_EQ(set.queries.size(), 6u);
  EXPECT_EQ(summary.priors, 18u);
  ASSERT_EQ(summary.drawn_errors.size(), 18u);
  for (std::size_t i = 0; i < set.queries.size(); ++i) {
    const Query& q = set.queries[i];
    ASSERT_TRUE(q.ground_truth.has_value());
    EXPECT_LT(ComputePoseError(*q.ground_truth, images[i].cam_from_world).translation_m, 1e-15);
    ASSERT_EQ(q.priors.size(), 3u);
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(q.priors[k].source, "drawn:dfnet/7Scenes_pgt/chess");
      const DrawnPrior expected = DrawPrior(errors, images[i].cam_from_world, i, k, options.draw);
      EXPECT_EQ(q.priors[k].cam_from_world.translation, expected.cam_from_world.translation);
      const PoseError e = ComputePoseError(q.priors[k].cam_from_world, *q.ground_truth);
      EXPECT_NEAR(e.translation_m, 0.5 * errors.errors[expected.error_index].translation_m, 1e-12);
      EXPECT_NEAR(e.rotation_deg, errors.errors[expected.error_index].rotation_deg, 1e-9);
    }
  }
  // The same options give the same set; another seed other priors.
  const QuerySet again = MakeQueriesWithDrawnPriors(images, errors, options);
  EXPECT_EQ(again.queries[4].priors[2].cam_from_world.translation, set.queries[4].priors[2].cam_from_world.translation);
  options.draw.seed = 8;
  const QuerySet other = MakeQueriesWithDrawnPriors(images, errors, options);
  int differ = 0;
  for (std::size_t i = 0; i < set.queries.size(); ++i)
    for (int k = 0; k < 3; ++k)
      differ += other.queries[i].priors[k].cam_from_world.translation != set.queries[i].priors[k].cam_from_world.translation;
  EXPECT_GT(differ, 6);
  options.priors_per_query = 0;
  EXPECT_THROW(MakeQueriesWithDrawnPriors(images, errors, options), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
