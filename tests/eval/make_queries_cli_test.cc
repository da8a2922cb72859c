// ugs-make-queries as a program: --split, --undistort-to, --reexpose-to, --scale-to-scene,
// --scene-distance, --errors-from exact, --max-queries, --no-priors and their errors; and
// ugs-reexpose-capture, on the same capture.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "eval_test_util.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/image.h"
#include "ugs/formats/queries.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

fs::path Tool(const std::string& name) {
  return fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "tools" / name;
}
fs::path MakeQueries() { return Tool("ugs-make-queries"); }

struct ProgramRun {
  int exit_code = -1;
  std::string out, err;
};

ProgramRun RunProgram(const fs::path& program, const std::string& args, const eval_test::TempDir& dir) {
  const std::string out = dir.File("stdout.txt"), err = dir.File("stderr.txt");
  const std::string command = "'" + program.string() + "' " + args + " >'" + out + "' 2>'" + err + "'";
  const int status = std::system(command.c_str());
  ProgramRun run;
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::stringstream o, e;
  o << std::ifstream(out).rdbuf();
  e << std::ifstream(err).rdbuf();
  run.out = o.str();
  run.err = e.str();
  return run;
}

ProgramRun RunMakeQueries(const std::string& args, const eval_test::TempDir& dir) {
  return RunProgram(MakeQueries(), args, dir);
}

// Six distorted 40 x 30 photos on a ring round the origin, a transforms.json
// and a split holding out two of them.
class MakeQueriesCli : public ::testing::Test {
 protected:
  void SetUp() override {
    // eval_tests depends on ugs-make-queries (tests/CMakeLists.txt): a missing
    // program is a broken build, never a skip.
    ASSERT_TRUE(fs::exists(MakeQueries())) << MakeQueries() << " is not built";
    CameraSet set;
    for (int i = 0; i < 6; ++i) {
      PosedImage image;
      image.name = "images/" + std::to_string(i) + ".png";
      image.camera.width = 40;
      image.camera.height = 30;
      image.camera.fx = image.camera.fy = 35;
      image.camera.cx = 20;
      image.camera.cy = 15;
      image.camera.distortion.k1 = 0.1;
      image.camera.distortion.p1 = 0.01;
      const double a = 2 * M_PI * i / 6;
      const Eigen::Vector3d centre(3 * std::cos(a), 3 * std::sin(a), 0.2 * i);
      const Eigen::Vector3d z = (-centre).normalized();
      const Eigen::Vector3d x = Eigen::Vector3d::UnitZ().cross(z).normalized();
      Eigen::Matrix3d world_from_cam;
      world_from_cam << x, z.cross(x), z;
      image.cam_from_world = Rigid3d(Eigen::Quaterniond(world_from_cam.transpose()),
                                     -(world_from_cam.transpose() * centre));
      Image photo(40, 30, 3);
      for (int y = 0; y < 30; ++y)
        for (int u = 0; u < 40; ++u)
          for (int c = 0; c < 3; ++c) photo.at(u, y, c) = float(((u / 4 + y / 4 + c) % 2) * 0.8 + 0.1);
      WritePng(dir_.File(image.name), photo);
      set.images.push_back(image);
    }
    transforms_ = dir_.File("transforms.json");
    WriteTransformsJson(transforms_, set);
    split_ = dir_.File("split.json");
    std::ofstream(split_) << R"({"train": ["images/0.png", "images/1.png", "images/3.png", "images/4.png"],
                               "test": ["images/5.png", "images/2.png"]})";
  }
  eval_test::TempDir dir_;
  std::string transforms_, split_;
};

TEST_F(MakeQueriesCli, SplitSelectsTheHeldOutPhotosInTheListsOrder) {
  const std::string q = dir_.File("q.json");
  const ProgramRun run = RunMakeQueries("--cameras " + transforms_ + " --split " + split_ +
                                     " --errors-from synthetic --seed 3 --out " + q,
                                 dir_);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const QuerySet set = ReadQueries(q);
  ASSERT_EQ(set.queries.size(), 2u);
  EXPECT_EQ(set.queries[0].name, "images/5.png");
  EXPECT_EQ(set.queries[1].name, "images/2.png");
  EXPECT_DOUBLE_EQ(set.queries[0].camera.distortion.k1, 0.1);

  const ProgramRun train = RunMakeQueries("--cameras " + transforms_ + " --split " + split_ +
                                       " --split-list train --errors-from synthetic --out " + q,
                                   dir_);
  ASSERT_EQ(train.exit_code, 0) << train.err;
  EXPECT_EQ(ReadQueries(q).queries.size(), 4u);
}

TEST_F(MakeQueriesCli, UndistortToWritesUndistortedPhotosAndDropsTheDistortion) {
  const std::string q = dir_.File("q.json"), folder = (dir_.path() / "undistorted").string();
  const ProgramRun run = RunMakeQueries("--cameras " + transforms_ + " --split " + split_ +
                                     " --errors-from synthetic --seed 3 --undistort-to " + folder + " --out " + q,
                                 dir_);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const QuerySet set = ReadQueries(q);
  ASSERT_EQ(set.queries.size(), 2u);
  for (const Query& query : set.queries) {
    EXPECT_TRUE(query.camera.distortion.IsZero()) << query.name;
    EXPECT_EQ(fs::path(query.image_path).parent_path(), fs::path(folder)) << query.image_path;
    const Image photo = ReadImage(query.image_path);
    EXPECT_EQ(photo.width, 40);
    EXPECT_EQ(photo.height, 30);
    // The undistorted photo is not the original (k1 = 0.1 moves its corners).
    const Image original = ReadImage((dir_.path() / query.name).string());
    double difference = 0;
    for (std::size_t e = 0; e < photo.data.size(); ++e) difference += std::abs(photo.data[e] - original.data[e]);
    EXPECT_GT(difference, 1.0) << query.name;
  }
}

TEST_F(MakeQueriesCli, ReexposeToWritesReexposedPhotos) {
  const std::string q = dir_.File("q.json"), folder = (dir_.path() / "reexposed").string();
  const ProgramRun run = RunMakeQueries("--cameras " + transforms_ + " --split " + split_ +
                                            " --errors-from synthetic --seed 3 --reexpose-to " + folder +
                                            " --exposure 0.5,0.6,0.7,0.05,0,0.02,2 --out " + q,
                                        dir_);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const QuerySet set = ReadQueries(q);
  ASSERT_EQ(set.queries.size(), 2u);
  const double gain[3] = {0.5, 0.6, 0.7}, offset[3] = {0.05, 0, 0.02};
  for (const Query& query : set.queries) {
    EXPECT_EQ(fs::path(query.image_path).parent_path(), fs::path(folder)) << query.image_path;
    EXPECT_DOUBLE_EQ(query.camera.distortion.k1, 0.1);  // the camera is the photo's own
    const Image photo = ReadImage(query.image_path);
    const Image original = ReadImage((dir_.path() / query.name).string());
    ASSERT_EQ(photo.data.size(), original.data.size());
    for (std::size_t e = 0; e < photo.data.size(); ++e) {
      const int c = int(e % 3);
      const double expected = gain[c] * original.data[e] * original.data[e] + offset[c];
      ASSERT_NEAR(photo.data[e], expected, 0.6 / 255) << query.name << " value " << e;
    }
  }
  for (const std::string bad : {"0.5,0.6,0.7", "0.5,0.6,x,0,0,0,1", "0.5,0.6,0.7,0,0,0,-1", "0,1,1,0,0,0,1"}) {
    const ProgramRun r = RunMakeQueries("--cameras " + transforms_ + " --errors-from synthetic --reexpose-to " +
                                            folder + " --exposure " + bad + " --out " + q,
                                        dir_);
    EXPECT_EQ(r.exit_code, 1) << bad;
    EXPECT_NE(r.err.find("--exposure"), std::string::npos) << bad << ": " << r.err;
  }
  const ProgramRun alone = RunMakeQueries("--cameras " + transforms_ + " --errors-from synthetic --exposure "
                                          "1,1,1,0,0,0,1 --out " + q, dir_);
  EXPECT_EQ(alone.exit_code, 1);
  EXPECT_NE(alone.err.find("go together"), std::string::npos) << alone.err;
}

TEST_F(MakeQueriesCli, ExactPriorsAreTheTruthForTheSelfConsistencyCheck) {
  const std::string q = dir_.File("q.json");
  const ProgramRun run = RunMakeQueries("--cameras " + transforms_ + " --split " + split_ +
                                            " --split-list train --errors-from exact --max-queries 3 --out " + q,
                                        dir_);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const QuerySet set = ReadQueries(q);
  // 3 of the 4 training photos, evenly spaced, the first and last kept.
  ASSERT_EQ(set.queries.size(), 3u);
  EXPECT_EQ(set.queries[0].name, "images/0.png");
  EXPECT_EQ(set.queries[1].name, "images/3.png");
  EXPECT_EQ(set.queries[2].name, "images/4.png");
  for (const Query& query : set.queries) {
    ASSERT_EQ(query.priors.size(), 1u);
    EXPECT_EQ(query.priors[0].cam_from_world.rotation.coeffs(), query.ground_truth->rotation.coeffs());
    EXPECT_EQ(query.priors[0].cam_from_world.translation, query.ground_truth->translation);
  }
}

TEST_F(MakeQueriesCli, NoPriorsAndSceneDistance) {
  const std::string q = dir_.File("q.json");
  ProgramRun run = RunMakeQueries("--cameras " + transforms_ + " --no-priors --out " + q, dir_);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  QuerySet set = ReadQueries(q);
  ASSERT_EQ(set.queries.size(), 6u);
  for (const Query& query : set.queries) EXPECT_TRUE(query.priors.empty());

  // The ring's cameras stand 3 units (and a little height) from the origin
  // they look at: --scene-distance 1.5 makes that 1.5 m, the scale the
  // localizer and the eval then take, and the priors' translations follow.
  run = RunMakeQueries("--cameras " + transforms_ + " --errors-from synthetic --scene-distance 1.5 --seed 2 --out " + q,
                       dir_);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const std::size_t at = run.out.find("translation x ");
  ASSERT_NE(at, std::string::npos) << run.out;
  const double scale = std::stod(run.out.substr(at + 14));
  EXPECT_GT(scale, 1.9);
  EXPECT_LT(scale, 2.2);
  const ProgramRun unscaled = RunMakeQueries("--cameras " + transforms_ + " --errors-from synthetic --seed 2 --out " +
                                                 dir_.File("q1.json"),
                                             dir_);
  ASSERT_EQ(unscaled.exit_code, 0) << unscaled.err;
  set = ReadQueries(q);
  const QuerySet one = ReadQueries(dir_.File("q1.json"));
  for (std::size_t i = 0; i < set.queries.size(); ++i) {
    const auto offset = [](const Query& query) {
      return (CameraCentreInWorld(query.priors[0].cam_from_world) - CameraCentreInWorld(*query.ground_truth)).norm();
    };
    // The printed scale has four significant digits.
    EXPECT_NEAR(offset(set.queries[i]), scale * offset(one.queries[i]), 1e-3 * offset(set.queries[i]));
  }
}

TEST_F(MakeQueriesCli, ReexposeCaptureChangesHalfTheTrainingPhotosOnly) {
  const fs::path program = Tool("ugs-reexpose-capture");
  ASSERT_TRUE(fs::exists(program)) << program << " is not built";
  const std::string out = (dir_.path() / "collection").string();
  ProgramRun run = RunProgram(program, "--cameras " + transforms_ + " --images " + dir_.path().string() + " --split " +
                                           split_ + " --seed 4 --out " + out,
                              dir_);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_TRUE(fs::exists(fs::path(out) / "transforms.json"));
  EXPECT_TRUE(fs::exists(fs::path(out) / "split.json"));
  std::ifstream log(fs::path(out) / "exposures.json");
  const nlohmann::json exposures = nlohmann::json::parse(log);
  // Half of the four training photos, spread: the 2nd and the 4th.
  ASSERT_EQ(exposures["reexposed"].size(), 2u);
  EXPECT_TRUE(exposures["reexposed"].contains("images/1.png"));
  EXPECT_TRUE(exposures["reexposed"].contains("images/4.png"));
  for (int i = 0; i < 6; ++i) {
    const std::string name = "images/" + std::to_string(i) + ".png";
    const Image before = ReadImage(dir_.File(name)), after = ReadImage((fs::path(out) / name).string());
    ASSERT_EQ(after.data.size(), before.data.size()) << name;
    double difference = 0;
    for (std::size_t k = 0; k < before.data.size(); ++k) difference += std::abs(after.data[k] - before.data[k]);
    EXPECT_EQ(difference > 1.0, exposures["reexposed"].contains(name)) << name << ": " << difference;
  }
  // The same seed, the same exposures.
  run = RunProgram(program, "--cameras " + transforms_ + " --images " + dir_.path().string() + " --split " + split_ +
                                " --seed 4 --out " + out + "2",
                   dir_);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  std::ifstream again(fs::path(out + "2") / "exposures.json");
  EXPECT_EQ(nlohmann::json::parse(again)["reexposed"], exposures["reexposed"]);
  // Bad input is a one-line error naming it.
  run = RunProgram(program, "--cameras " + transforms_ + " --images " + dir_.path().string() + " --out " + out, dir_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("not empty"), std::string::npos) << run.err;
  run = RunProgram(program, "--cameras " + transforms_ + " --images " + dir_.path().string() + " --fraction 2 --out " +
                                out + "3",
                   dir_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("--fraction"), std::string::npos) << run.err;
  run = RunProgram(program, "--cameras " + dir_.File("missing.json") + " --images " + dir_.path().string() + " --out " +
                                out + "4",
                   dir_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("missing.json"), std::string::npos) << run.err;
}

TEST_F(MakeQueriesCli, BadSplitsAndScalesAreOneLineErrors) {
  const std::string q = dir_.File("q.json");
  std::ofstream(dir_.File("bad_split.json")) << R"({"train": ["images/0.png"], "test": ["images/9.png"]})";
  ProgramRun run = RunMakeQueries("--cameras " + transforms_ + " --split " + dir_.File("bad_split.json") +
                               " --errors-from synthetic --out " + q,
                           dir_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("bad_split.json"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("images/9.png"), std::string::npos) << run.err;

  run = RunMakeQueries("--cameras " + transforms_ + " --errors-from synthetic --scale-to-scene --out " + q, dir_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("ground-truth cameras"), std::string::npos) << run.err;

  run = RunMakeQueries("--cameras " + transforms_ + " --errors-from synthetic --scene-distance -2 --out " + q, dir_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("--scene-distance"), std::string::npos) << run.err;
  run = RunMakeQueries("--cameras " + transforms_ + " --errors-from synthetic --scene-distance 1 --scale-to-scene --out " +
                           q,
                       dir_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("--scale-to-scene"), std::string::npos) << run.err;

  run = RunMakeQueries("--cameras " + transforms_ + " --split " + split_ + " --split-list validation "
                       "--errors-from synthetic --out " + q,
                       dir_);
  EXPECT_NE(run.exit_code, 0);
  EXPECT_NE(run.err.find("validation"), std::string::npos) << run.err;
}

}  // namespace
}  // namespace ugs
