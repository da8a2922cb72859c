#include "ugs/formats/queries.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "test_util.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

using test::TempDir;
using test::WriteText;

Query MakeQuery(const std::string& name, const std::string& image_path) {
  Query query;
  query.name = name;
  query.image_path = image_path;
  query.camera.width = 640;
  query.camera.height = 480;
  query.camera.fx = 526.22;
  query.camera.fy = 526.5;
  query.camera.cx = 319.5;
  query.camera.cy = 239.5;
  query.priors.push_back(
      {Rigid3d(Eigen::Quaterniond(0.9, 0.1, -0.2, 0.3), Eigen::Vector3d(0.1, -0.2, 1.5)), "dfnet"});
  query.priors.push_back({Rigid3d(Eigen::Quaterniond(0.2, 0.7, 0.1, -0.4), Eigen::Vector3d(-3, 2, 0.5)), "ace"});
  query.ground_truth = Rigid3d(Eigen::Quaterniond(0.8, 0.2, -0.1, 0.35), Eigen::Vector3d(0.12, -0.25, 1.45));
  return query;
}

void ExpectSamePose(const Rigid3d& a, const Rigid3d& b) {
  EXPECT_LT(a.rotation.angularDistance(b.rotation), 1e-15);
  EXPECT_LT((a.translation - b.translation).norm(), 1e-15);
}

// A minimal valid document with one query whose fields are given as text.
std::string Document(const std::string& query_fields) {
  return R"({"format": "ugs-queries", "version": 1, "queries": [{)" + query_fields + "}]}";
}

constexpr const char* kCamera = R"("camera": {"width": 640, "height": 480, "fx": 525, "fy": 525, "cx": 319.5, "cy": 239.5})";
constexpr const char* kPrior = R"({"cam_from_world": {"qvec": [1, 0, 0, 0], "tvec": [0, 0, 0]}, "source": "ace"})";

FormatError ReadError(const TempDir& dir, const std::string& text) {
  const std::string path = dir.File("Q.json");
  WriteText(path, text);
  try {
    ReadQueries(path);
  } catch (const FormatError& e) {
    return e;
  }
  ADD_FAILURE() << "no error for " << text;
  return FormatError("", "", "");
}

TEST(QueriesTest, RoundTripsWithRelativeAndAbsoluteImagePaths) {
  const TempDir dir;
  QuerySet set;
  set.queries.push_back(MakeQuery("seq-03/frame-000000.color.png", dir.File("images/seq-03/frame-000000.color.png")));
  Query outside = MakeQuery("elsewhere", "/data/7scenes/chess/seq-03/frame-000001.color.png");
  outside.camera.distortion = {0.1, -0.02, 0.001, 0.002, 0.0003};
  outside.ground_truth.reset();
  outside.priors.clear();
  set.queries.push_back(outside);
  const std::string path = dir.File("sub/../Q.json");
  WriteQueries(path, set);

  const nlohmann::json written = nlohmann::json::parse(test::ReadText(dir.File("Q.json")));
  EXPECT_EQ(written["format"], "ugs-queries");
  EXPECT_EQ(written["version"], 1);
  EXPECT_EQ(written["queries"][0]["image"], "images/seq-03/frame-000000.color.png");
  EXPECT_EQ(written["queries"][1]["image"], "/data/7scenes/chess/seq-03/frame-000001.color.png");
  EXPECT_FALSE(written["queries"][0]["camera"].contains("distortion"));  // zero: left out
  EXPECT_FALSE(written["queries"][1].contains("ground_truth"));

  const QuerySet read = ReadQueries(dir.File("Q.json"));
  ASSERT_EQ(read.queries.size(), 2u);
  const Query& a = read.queries[0];
  EXPECT_EQ(a.name, set.queries[0].name);
  EXPECT_EQ(std::filesystem::path(a.image_path), std::filesystem::path(set.queries[0].image_path).lexically_normal());
  EXPECT_EQ(a.camera.fx, 526.22);
  EXPECT_EQ(a.camera.fy, 526.5);
  EXPECT_EQ(a.camera.cx, 319.5);
  ASSERT_EQ(a.priors.size(), 2u);
  EXPECT_EQ(a.priors[0].source, "dfnet");
  EXPECT_EQ(a.priors[1].source, "ace");
  ExpectSamePose(a.priors[0].cam_from_world, set.queries[0].priors[0].cam_from_world);
  ExpectSamePose(a.priors[1].cam_from_world, set.queries[0].priors[1].cam_from_world);
  ASSERT_TRUE(a.ground_truth.has_value());
  ExpectSamePose(*a.ground_truth, *set.queries[0].ground_truth);
  const Query& b = read.queries[1];
  EXPECT_EQ(b.image_path, outside.image_path);
  EXPECT_EQ(b.camera.distortion.k3, 0.0003);
  EXPECT_EQ(b.camera.distortion.p1, 0.001);
  EXPECT_TRUE(b.priors.empty());
  EXPECT_FALSE(b.ground_truth.has_value());
}

TEST(QueriesTest, RoundTripsRationalAndFisheyeDistortion) {
  const TempDir dir;
  QuerySet set;
  Query rational = MakeQuery("rational", dir.File("images/a.png"));
  rational.camera.distortion = {0.1, -0.02, 0.001, 0.002, 0.0003, 0.4, 0.05, 0.006};
  Query fisheye = MakeQuery("fisheye", dir.File("images/b.png"));
  fisheye.camera.distortion = {0.01, -0.002, 0, 0, 0.0003, -0.00004};
  fisheye.camera.distortion.model = DistortionModel::kFisheye;
  set.queries = {rational, fisheye};
  WriteQueries(dir.File("Q.json"), set);
  const nlohmann::json written = nlohmann::json::parse(test::ReadText(dir.File("Q.json")));
  EXPECT_EQ(written["queries"][0]["camera"]["distortion"].size(), 8u);
  EXPECT_EQ(written["queries"][1]["camera"]["distortion"]["model"], "fisheye");
  const QuerySet read = ReadQueries(dir.File("Q.json"));
  ASSERT_EQ(read.queries.size(), 2u);
  EXPECT_EQ(read.queries[0].camera.distortion, rational.camera.distortion);
  EXPECT_EQ(read.queries[1].camera.distortion, fisheye.camera.distortion);
}

TEST(QueriesTest, ReadsTheDocumentedLayout) {
  const TempDir dir;
  const std::string path = dir.File("set/Q.json");
  WriteText(path, Document(R"("name": "q0", "image": "img/0.png", )" + std::string(kCamera) + R"(,
      "priors": [{"cam_from_world": {"qvec": [0, 0, 1, 0], "tvec": [1, 2, 3]}, "source": "dfnet"},
                 {"cam_from_world": {"qvec": [1, 0, 0, 0], "tvec": [0, 0, 0]}}],
      "ground_truth": {"cam_from_world": {"qvec": [1, 0, 0, 0], "tvec": [0, 0, 1]}},
      "extra_key": "ignored")"));
  const QuerySet set = ReadQueries(path);
  ASSERT_EQ(set.queries.size(), 1u);
  const Query& q = set.queries[0];
  EXPECT_EQ(std::filesystem::path(q.image_path), (dir.path() / "set/img/0.png").lexically_normal());
  EXPECT_EQ(q.priors[1].source, "");  // optional
  // 180 degrees about y, then t.
  EXPECT_LT((q.priors[0].cam_from_world * Eigen::Vector3d(1, 1, 1) - Eigen::Vector3d(0, 3, 2)).norm(), 1e-15);
  EXPECT_EQ(q.ground_truth->translation.z(), 1);
}

TEST(QueriesTest, NormalisesQuaternionsWithinToleranceOnly) {
  const TempDir dir;
  const std::string path = dir.File("Q.json");
  // |q| = 1.0005: rounding of printed values, normalised.
  WriteText(path, Document(R"("name": "q", "image": "a.png", )" + std::string(kCamera) +
                           R"(, "priors": [{"cam_from_world": {"qvec": [1.0005, 0, 0, 0], "tvec": [0, 0, 0]}}])"));
  EXPECT_NEAR(ReadQueries(path).queries[0].priors[0].cam_from_world.rotation.norm(), 1.0, 1e-15);
  // |q| = 1.01: not a rotation as written.
  const FormatError error = ReadError(dir, Document(R"("name": "q7", "image": "a.png", )" + std::string(kCamera) +
                                                    R"(, "priors": [{"cam_from_world": {"qvec": [1.01, 0, 0, 0], "tvec": [0, 0, 0]}}])"));
  EXPECT_EQ(error.field(), "queries[0].priors[0].cam_from_world.qvec");
  EXPECT_NE(std::string(error.what()).find("q7"), std::string::npos) << error.what();
  EXPECT_NE(std::string(error.what()).find("norm 1.01"), std::string::npos) << error.what();
}

TEST(QueriesTest, MalformedFilesNameFileFieldAndQuery) {
  const TempDir dir;
  const std::string name_image = R"("name": "frame-7", "image": "a.png", )";
  const std::string good_rest = std::string(kCamera) + R"(, "priors": [)" + kPrior + "]";
  struct Case {
    std::string text;
    std::string field;
    std::string message_part;
  };
  const Case cases[] = {
      {"{", "json", "not valid JSON"},
      {R"({"format": "ugs-results", "version": 1, "queries": []})", "format", "ugs-queries"},
      {R"({"format": "ugs-queries", "version": 2, "queries": []})", "version", "unsupported"},
      {R"({"format": "ugs-queries", "version": 1})", "(root)", "missing key \"queries\""},
      {Document(R"("image": "a.png", )" + good_rest), "queries[0]", "missing key \"name\""},
      {Document(R"("name": "", "image": "a.png", )" + good_rest), "queries[0].name", "empty"},
      {Document(R"("name": 3, "image": "a.png", )" + good_rest), "queries[0].name", "expected a string"},
      {Document(R"("name": "frame-7", "image": "", )" + good_rest), "queries[0].image", "frame-7"},
      {Document(name_image + R"("priors": [])"), "queries[0]", "missing key \"camera\""},
      {Document(name_image + kCamera), "queries[0]", "missing key \"priors\""},
      {Document(name_image + R"("camera": {"width": 640, "height": 480, "fx": -5, "fy": 525, "cx": 1, "cy": 1}, "priors": [])"),
       "queries[0].camera", "frame-7"},
      {Document(name_image + R"("camera": {"width": 640.5, "height": 480, "fx": 5, "fy": 525, "cx": 1, "cy": 1}, "priors": [])"),
       "queries[0].camera.width", "integer"},
      {Document(name_image + kCamera + R"(, "priors": [{"cam_from_world": {"qvec": [0, 0, 0, 0], "tvec": [0, 0, 0]}}])"),
       "queries[0].priors[0].cam_from_world.qvec", "zero quaternion"},
      {Document(name_image + kCamera + R"(, "priors": [{"cam_from_world": {"qvec": [1, 0, 0], "tvec": [0, 0, 0]}}])"),
       "queries[0].priors[0].cam_from_world.qvec", "expected 4 numbers"},
      {Document(name_image + kCamera + R"(, "priors": [{"cam_from_world": {"qvec": [1, 0, 0, "x"], "tvec": [0, 0, 0]}}])"),
       "queries[0].priors[0].cam_from_world.qvec[3]", "expected a number"},
      {Document(name_image + kCamera + R"(, "priors": [{"cam_from_world": {"qvec": [1, 0, 0, 0]}}])"),
       "queries[0].priors[0].cam_from_world", "missing key \"tvec\""},
      {Document(name_image + kCamera + R"(, "priors": [{"source": "x"}])"), "queries[0].priors[0]",
       "missing key \"cam_from_world\""},
      {Document(name_image + good_rest + R"(, "ground_truth": {"cam_from_world": {"qvec": [0, 0, 0, 0], "tvec": [0, 0, 0]}})"),
       "queries[0].ground_truth.cam_from_world.qvec", "frame-7"},
      {Document(name_image + good_rest + R"(, "ground_truth": null)"), "queries[0].ground_truth", "cam_from_world"},
      {R"({"format": "ugs-queries", "version": 1, "queries": [{)" + name_image + good_rest + "}, {" + name_image +
           good_rest + "}]}",
       "queries[1].name", "duplicate"},
  };
  for (const Case& c : cases) {
    const FormatError error = ReadError(dir, c.text);
    EXPECT_EQ(error.file(), dir.File("Q.json")) << c.text;
    EXPECT_EQ(error.field(), c.field) << c.text << "\n" << error.what();
    EXPECT_NE(std::string(error.what()).find(c.message_part), std::string::npos) << c.text << "\n" << error.what();
  }
}

TEST(QueriesTest, MissingFileIsAFormatError) {
  const TempDir dir;
  EXPECT_THROW(ReadQueries(dir.File("absent.json")), FormatError);
}

TEST(QueriesTest, WriterRejectsWhatCannotBeReadBack) {
  const TempDir dir;
  const std::string path = dir.File("Q.json");
  QuerySet set;
  set.queries.push_back(MakeQuery("a", "a.png"));
  set.queries.push_back(MakeQuery("a", "b.png"));
  EXPECT_THROW(WriteQueries(path, set), std::invalid_argument);  // duplicate
  set.queries.pop_back();
  set.queries[0].priors[0].cam_from_world.translation.x() = std::nan("");
  EXPECT_THROW(WriteQueries(path, set), std::invalid_argument);
  set.queries[0] = MakeQuery("a", "");
  EXPECT_THROW(WriteQueries(path, set), std::invalid_argument);
  set.queries[0] = MakeQuery("a", "a.png");
  set.queries[0].camera.fx = 0;
  EXPECT_THROW(WriteQueries(path, set), std::invalid_argument);
}

TEST(QueriesTest, UnitQuaternionPolicy) {
  EXPECT_NO_THROW(CamFromWorldFromUnitQuaternion(Eigen::Vector4d(0.9995, 0, 0, 0), Eigen::Vector3d::Zero()));
  EXPECT_THROW(CamFromWorldFromUnitQuaternion(Eigen::Vector4d(0.998, 0, 0, 0), Eigen::Vector3d::Zero()),
               std::invalid_argument);
  EXPECT_THROW(CamFromWorldFromUnitQuaternion(Eigen::Vector4d(std::nan(""), 0, 0, 0), Eigen::Vector3d::Zero()),
               std::invalid_argument);
  EXPECT_THROW(CamFromWorldFromUnitQuaternion(Eigen::Vector4d(1, 0, 0, 0), Eigen::Vector3d(0, INFINITY, 0)),
               std::invalid_argument);
}

}  // namespace
}  // namespace ugs
