#include "ugs/formats/results.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "test_util.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

using test::TempDir;
using test::WriteText;

ResultSet MakeSet() {
  ResultSet set;
  set.config = "gscpr";
  set.map = "/maps/chess.vdb";
  set.seed = 18446744073709551557ull;  // above 2^53: must survive as an integer
  set.threads = 2;
  set.total_seconds = 12.5;
  QueryResult ok;
  ok.name = "seq-03/frame-000000.color.png";
  ok.status = QueryStatus::kOk;
  ok.cam_from_world = Rigid3d(Eigen::Quaterniond(-0.3, 0.4, 0.5, 0.1), Eigen::Vector3d(0.25, -1.5, 7));
  ok.pose_source = PoseSource::kPnp;
  ok.num_inliers = 812;
  Eigen::Matrix<double, 6, 6> covariance;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) covariance(r, c) = 1e-6 * (r + 1) + 1e-7 * c;
  ok.covariance = covariance;
  // Not alphabetical: the order must survive.
  ok.stage_times = {{"render", 190.5}, {"match", 492}, {"pnp", 37.25}};
  ok.prior_index = 2;
  ok.score = 0.875;
  QueryResult failed;
  failed.name = "seq-03/frame-000001.color.png";
  failed.status = QueryStatus::kFailed;
  failed.reason = "12 matches, fewer than 20";
  failed.cam_from_world = Rigid3d(Eigen::Quaterniond(1, 0, 0, 0), Eigen::Vector3d(1, 2, 3));
  QueryResult low;
  low.name = "seq-03/frame-000002.color.png";
  low.status = QueryStatus::kLowConfidence;
  low.reason = "score below 0.3";
  low.stage_times = {{"render", 1}};
  low.pose_source = PoseSource::kPhotometric;
  set.results = {ok, failed, low};
  return set;
}

TEST(ResultsTest, PoseSourceIsOptionalAndInferredWhenAbsent) {
  for (const PoseSource source : {PoseSource::kPrior, PoseSource::kPnp, PoseSource::kPhotometric, PoseSource::kRetrieval})
    EXPECT_EQ(ParsePoseSource(PoseSourceName(source)), source);
  EXPECT_STREQ(PoseSourceName(PoseSource::kRetrieval), "retrieval");
  EXPECT_THROW(ParsePoseSource("guess"), std::invalid_argument);
  const TempDir dir;
  const std::string path = dir.File("R.json");
  WriteResults(path, MakeSet());
  nlohmann::json document = nlohmann::json::parse(test::ReadText(path));
  EXPECT_EQ(document["results"][2]["pose_source"], "photometric");
  for (auto& result : document["results"]) result.erase("pose_source");
  WriteText(path, document.dump());
  const ResultSet read = ReadResults(path);
  EXPECT_EQ(read.results[0].pose_source, PoseSource::kPnp);    // ok
  EXPECT_EQ(read.results[1].pose_source, PoseSource::kPrior);  // failed
  EXPECT_EQ(read.results[2].pose_source, PoseSource::kPnp);    // low_confidence
}

TEST(ResultsTest, StatusNames) {
  for (const QueryStatus status : {QueryStatus::kOk, QueryStatus::kLowConfidence, QueryStatus::kFailed}) {
    EXPECT_EQ(ParseQueryStatus(QueryStatusName(status)), status);
  }
  EXPECT_STREQ(QueryStatusName(QueryStatus::kLowConfidence), "low_confidence");
  EXPECT_THROW(ParseQueryStatus("OK"), std::invalid_argument);
}

TEST(ResultsTest, RoundTrips) {
  const TempDir dir;
  const ResultSet set = MakeSet();
  const std::string path = dir.File("R.json");
  WriteResults(path, set);
  const nlohmann::json written = nlohmann::json::parse(test::ReadText(path));
  EXPECT_EQ(written["format"], "ugs-results");
  EXPECT_EQ(written["results"][1]["covariance"], nullptr);
  EXPECT_EQ(written["results"][0]["covariance"].size(), 36u);
  EXPECT_EQ(written["results"][0]["covariance"][6], 2e-6);  // row-major: (1, 0)
  EXPECT_EQ(written["results"][0]["stage_ms"]["match"], 492);

  const ResultSet read = ReadResults(path);
  EXPECT_EQ(read.config, "gscpr");
  EXPECT_EQ(read.map, set.map);
  EXPECT_EQ(read.seed, set.seed);
  EXPECT_EQ(read.threads, 2);
  EXPECT_EQ(read.total_seconds, 12.5);
  ASSERT_EQ(read.results.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const QueryResult& a = read.results[i];
    const QueryResult& b = set.results[i];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.status, b.status);
    EXPECT_EQ(a.reason, b.reason);
    EXPECT_LT(a.cam_from_world.rotation.angularDistance(b.cam_from_world.rotation), 1e-15);
    EXPECT_EQ(a.cam_from_world.translation, b.cam_from_world.translation);
    EXPECT_EQ(a.pose_source, b.pose_source);
    EXPECT_EQ(a.num_inliers, b.num_inliers);
    EXPECT_EQ(a.covariance.has_value(), b.covariance.has_value());
    if (a.covariance) {
      EXPECT_EQ(*a.covariance, *b.covariance);
    }
    ASSERT_EQ(a.stage_times.size(), b.stage_times.size());
    for (std::size_t s = 0; s < a.stage_times.size(); ++s) {
      EXPECT_EQ(a.stage_times[s].stage, b.stage_times[s].stage);
      EXPECT_EQ(a.stage_times[s].ms, b.stage_times[s].ms);
    }
    EXPECT_EQ(a.prior_index, b.prior_index);
    EXPECT_EQ(a.score, b.score);
  }
}

// The set written by MakeSet with one change applied to its JSON.
std::string Mutated(const TempDir& dir, void (*change)(nlohmann::json&)) {
  const std::string path = dir.File("good.json");
  WriteResults(path, MakeSet());
  nlohmann::json document = nlohmann::json::parse(test::ReadText(path));
  change(document);
  return document.dump();
}

TEST(ResultsTest, MalformedFilesNameFileFieldAndResult) {
  const TempDir dir;
  struct Case {
    void (*change)(nlohmann::json&);
    std::string field;
    std::string message_part;
  };
  const Case cases[] = {
      {[](nlohmann::json& d) { d["format"] = "ugs-queries"; }, "format", "ugs-results"},
      {[](nlohmann::json& d) { d["version"] = 3; }, "version", "unsupported"},
      {[](nlohmann::json& d) { d.erase("config"); }, "(root)", "missing key \"config\""},
      {[](nlohmann::json& d) { d["seed"] = -1; }, "seed", "non-negative integer"},
      {[](nlohmann::json& d) { d["seed"] = 1.5; }, "seed", "non-negative integer"},
      {[](nlohmann::json& d) { d["threads"] = "2"; }, "threads", "expected a number"},
      {[](nlohmann::json& d) { d["results"][1]["status"] = "great"; }, "results[1].status", "unknown status"},
      {[](nlohmann::json& d) { d["results"][1].erase("reason"); }, "results[1]", "missing key \"reason\""},
      {[](nlohmann::json& d) { d["results"][0]["cam_from_world"]["qvec"] = {0, 0, 0, 0}; },
       "results[0].cam_from_world.qvec", "seq-03/frame-000000.color.png"},
      {[](nlohmann::json& d) { d["results"][0]["cam_from_world"]["qvec"] = {2, 0, 0, 0}; },
       "results[0].cam_from_world.qvec", "norm 2"},
      {[](nlohmann::json& d) { d["results"][0]["covariance"] = {1, 2, 3}; }, "results[0].covariance",
       "expected 36 numbers"},
      {[](nlohmann::json& d) { d["results"][0].erase("covariance"); }, "results[0]", "missing key \"covariance\""},
      {[](nlohmann::json& d) { d["results"][0]["stage_ms"] = {1, 2}; }, "results[0].stage_ms", "expected an object"},
      {[](nlohmann::json& d) { d["results"][0]["stage_ms"]["pnp"] = "fast"; }, "results[0].stage_ms.pnp",
       "expected a number"},
      {[](nlohmann::json& d) { d["results"][0]["stage_ms"]["pnp"] = -1; }, "results[0].stage_ms.pnp", "negative"},
      {[](nlohmann::json& d) { d["results"][2]["num_inliers"] = -4; }, "results[2].num_inliers", "negative"},
      {[](nlohmann::json& d) { d["results"][2]["pose_source"] = "guess"; }, "results[2].pose_source",
       "unknown pose source"},
      {[](nlohmann::json& d) { d["results"][2]["pose_source"] = 3; }, "results[2].pose_source", "expected a string"},
      {[](nlohmann::json& d) { d["results"][2]["prior_index"] = -2; }, "results[2].prior_index", "-1"},
      {[](nlohmann::json& d) { d["results"][2]["name"] = d["results"][0]["name"]; }, "results[2].name", "duplicate"},
  };
  const std::string path = dir.File("R.json");
  for (const Case& c : cases) {
    const std::string text = Mutated(dir, c.change);
    WriteText(path, text);
    try {
      ReadResults(path);
      ADD_FAILURE() << "no error for " << text;
    } catch (const FormatError& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_EQ(e.field(), c.field) << e.what();
      EXPECT_NE(std::string(e.what()).find(c.message_part), std::string::npos) << e.what();
    }
  }
  WriteText(path, "[1, 2");
  EXPECT_THROW(ReadResults(path), FormatError);
  EXPECT_THROW(ReadResults(dir.File("absent.json")), FormatError);
}

TEST(ResultsTest, WriterRejectsWhatCannotBeReadBack) {
  const TempDir dir;
  const std::string path = dir.File("R.json");
  ResultSet set = MakeSet();
  set.results[1].name = set.results[0].name;
  EXPECT_THROW(WriteResults(path, set), std::invalid_argument);
  set = MakeSet();
  set.results[0].stage_times.push_back({"render", 3});
  EXPECT_THROW(WriteResults(path, set), std::invalid_argument);
  set = MakeSet();
  (*set.results[0].covariance)(2, 3) = std::nan("");
  EXPECT_THROW(WriteResults(path, set), std::invalid_argument);
  set = MakeSet();
  set.results[2].score = INFINITY;
  EXPECT_THROW(WriteResults(path, set), std::invalid_argument);
  set = MakeSet();
  set.total_seconds = std::nan("");
  EXPECT_THROW(WriteResults(path, set), std::invalid_argument);
}

TEST(ResultsTest, BenchmarkTxtHasOneLinePerResultWithPositiveW) {
  const TempDir dir;
  const std::string path = dir.File("poses.txt");
  const ResultSet set = MakeSet();
  WriteBenchmarkTxt(path, set);
  std::istringstream in(test::ReadText(path));
  std::string line;
  std::size_t count = 0;
  for (; std::getline(in, line); ++count) {
    std::istringstream fields(line);
    std::string name;
    double q[4], t[3];
    fields >> name >> q[0] >> q[1] >> q[2] >> q[3] >> t[0] >> t[1] >> t[2];
    ASSERT_FALSE(fields.fail()) << line;
    std::string rest;
    EXPECT_FALSE(fields >> rest) << "more than 8 fields: " << line;
    const QueryResult& result = set.results[count];
    EXPECT_EQ(name, result.name);
    EXPECT_GE(q[0], 0);  // (-0.3, 0.4, 0.5, 0.1) is written negated
    const Eigen::Quaterniond read(q[0], q[1], q[2], q[3]);
    EXPECT_LT(read.angularDistance(result.cam_from_world.rotation), 1e-15);
    EXPECT_EQ(Eigen::Vector3d(t[0], t[1], t[2]), result.cam_from_world.translation);  // max_digits10
  }
  EXPECT_EQ(count, 3u);
  ResultSet spaced = set;
  spaced.results[0].name = "seq 03.png";
  EXPECT_THROW(WriteBenchmarkTxt(path, spaced), std::invalid_argument);
}

TEST(ResultsTest, TheRetrievedViewIsWrittenWhereThereIsOneAndReadBack) {
  const TempDir dir;
  const std::string path = dir.File("R.json");
  ResultSet set = MakeSet();
  set.results[0].retrieved_view = "images/0042.jpg";
  set.results[0].prior_index = -1;
  WriteResults(path, set);
  nlohmann::json document = nlohmann::json::parse(test::ReadText(path));
  EXPECT_EQ(document["results"][0]["retrieved_view"], "images/0042.jpg");
  EXPECT_FALSE(document["results"][1].contains("retrieved_view"));
  const ResultSet read = ReadResults(path);
  EXPECT_EQ(read.results[0].retrieved_view, "images/0042.jpg");
  EXPECT_EQ(read.results[1].retrieved_view, "");
  document["results"][1]["retrieved_view"] = "";
  WriteText(path, document.dump());
  EXPECT_THROW(ReadResults(path), FormatError);
}

TEST(ResultsTest, TheRenderZnccIsOptionalAndACorrelation) {
  const TempDir dir;
  const std::string path = dir.File("R.json");
  ResultSet set = MakeSet();
  set.results[0].render_zncc = 0.875;
  WriteResults(path, set);
  nlohmann::json document = nlohmann::json::parse(test::ReadText(path));
  EXPECT_EQ(document["results"][0]["render_zncc"], 0.875);
  EXPECT_FALSE(document["results"][1].contains("render_zncc"));
  const ResultSet read = ReadResults(path);
  EXPECT_EQ(read.results[0].render_zncc, 0.875);
  EXPECT_FALSE(read.results[1].render_zncc.has_value());
  for (const nlohmann::json bad : {nlohmann::json(1.5), nlohmann::json("high"), nlohmann::json(nullptr)}) {
    document["results"][1]["render_zncc"] = bad;
    WriteText(path, document.dump());
    try {
      ReadResults(path);
      ADD_FAILURE() << "no throw for render_zncc " << bad;
    } catch (const FormatError& e) {
      EXPECT_NE(std::string(e.what()).find("render_zncc"), std::string::npos) << e.what();
    }
  }
  set.results[1].render_zncc = -3;
  EXPECT_THROW(WriteResults(path, set), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
