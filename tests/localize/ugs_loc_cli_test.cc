// The ugs-loc program end to end: localize a query file of a small built-in
// scene, evaluate it, and fail cleanly on bad input. ugs-loc is found next to
// this test executable's folder (<build>/localizer/ugs-loc); the tests skip
// when it has not been built.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "ugs/query_sets/prior_errors.h"
#include "ugs/formats/image.h"
#include "ugs/query_sets/query_builder.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/map_file.h"
#include "ugs/formats/queries.h"
#include "ugs/formats/results.h"
#include "ugs/formats/splat_io.h"
#include "ugs/mapper/scaffold_distill.h"
#include "ugs/mapper/synth_scene.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

fs::path UgsLoc() { return fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "localizer" / "ugs-loc"; }

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

struct ProgramRun {
  int exit_code = -1;
  std::string out, err;
};

ProgramRun RunLoc(const std::string& args, const fs::path& work) {
  const fs::path out = work / "stdout.txt", err = work / "stderr.txt";
  const std::string command = "'" + UgsLoc().string() + "' " + args + " >'" + out.string() + "' 2>'" + err.string() + "'";
  const int status = std::system(command.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ReadText(out), ReadText(err)};
}

class UgsLocCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    work_ = new fs::path(fs::temp_directory_path() / ("ugs_loc_cli_" + std::to_string(::getpid())));
    fs::create_directories(*work_);
    SynthSceneOptions options = SynthSceneOptions::Small();
    options.num_training_views = 6;
    options.num_query_views = 3;
    WriteSynthScene((*work_ / "scene").string(), options);
    MakeQueriesOptions make;
    make.draw.seed = 3;
    QuerySet set = MakeQueriesWithDrawnPriors(ReadSynthSceneQueries((*work_ / "scene").string()),
                                              SyntheticPriorErrors(0.02, 0.5, 100, 1), make);
    // A fourth query whose image is missing: it fails, the run goes on.
    Query missing = set.queries.front();
    missing.name = "missing";
    missing.image_path = (*work_ / "no_such_image.png").string();
    set.queries.push_back(missing);
    WriteQueries((*work_ / "queries.json").string(), set);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*work_);
    delete work_;
  }
  void SetUp() override {
    // The test executable depends on ugs-loc (tests/CMakeLists.txt): a missing
    // program is a broken build, never a skip.
    ASSERT_TRUE(fs::exists(UgsLoc())) << UgsLoc() << " is not built";
  }
  static std::string Path(const std::string& name) { return "'" + (*work_ / name).string() + "'"; }
  static fs::path* work_;
};
fs::path* UgsLocCli::work_ = nullptr;

TEST_F(UgsLocCli, LocalizesAQueryFileAndEvaluatesIt) {
  const ProgramRun run = RunLoc("--map " + Path("scene/map.ply") + " --queries " + Path("queries.json") + " --out " +
                             Path("results.json") + " --out-txt " + Path("results.txt") +
                             " --trace " + Path("trace.json") + " --config gscpr --seed 1",
                         *work_);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.err.find("[4/4] missing: failed"), std::string::npos) << run.err;
  const ResultSet results = ReadResults((*work_ / "results.json").string());
  ASSERT_EQ(results.results.size(), 4u);
  EXPECT_EQ(results.config, "gscpr");
  for (int i = 0; i < 3; ++i) EXPECT_EQ(results.results[i].status, QueryStatus::kOk) << results.results[i].reason;
  EXPECT_EQ(results.results[3].status, QueryStatus::kFailed);
  EXPECT_NE(results.results[3].reason.find("no_such_image.png"), std::string::npos) << results.results[3].reason;
  std::istringstream txt(ReadText(*work_ / "results.txt"));
  std::string line;
  int lines = 0;
  while (std::getline(txt, line)) ++lines;
  EXPECT_EQ(lines, 4);
  // The trace: every query, gscpr's one particle each (none for the query
  // whose image is missing).
  const nlohmann::json trace = nlohmann::json::parse(ReadText(*work_ / "trace.json"));
  EXPECT_EQ(trace["format"], "ugs-trace");
  ASSERT_EQ(trace["queries"].size(), 4u);
  const nlohmann::json& first = trace["queries"][0];
  EXPECT_EQ(first["name"], results.results[0].name);
  ASSERT_EQ(first["particles"].size(), 1u);
  EXPECT_TRUE(first["particles"][0]["solved"].get<bool>());
  EXPECT_EQ(first["particles"][0]["num_inliers"].get<int>(), results.results[0].num_inliers);
  EXPECT_TRUE(trace["queries"][3]["particles"].empty());

  const ProgramRun eval = RunLoc("eval --results " + Path("results.json") + " --queries " + Path("queries.json") +
                              " --json " + Path("eval.json"),
                          *work_);
  ASSERT_EQ(eval.exit_code, 0) << eval.err;
  EXPECT_NE(eval.out.find("recall 5cm/5deg"), std::string::npos) << eval.out;
  const nlohmann::json report = nlohmann::json::parse(ReadText(*work_ / "eval.json"));
  EXPECT_EQ(report["format"], "ugs-eval");

  // A map in other units: --units-per-metre divides the errors (the world
  // scaled), rotations stay; --recall sets the thresholds.
  const ProgramRun scaled = RunLoc("eval --results " + Path("results.json") + " --queries " + Path("queries.json") +
                                       " --units-per-metre 4 --recall 0.5cm/0.2deg,0.1m/5deg --json " +
                                       Path("eval4.json"),
                                   *work_);
  ASSERT_EQ(scaled.exit_code, 0) << scaled.err;
  EXPECT_NE(scaled.out.find("recall 0.5cm/0.2deg"), std::string::npos) << scaled.out;
  const nlohmann::json report4 = nlohmann::json::parse(ReadText(*work_ / "eval4.json"));
  for (const char* which : {"refined", "prior"}) {
    EXPECT_NEAR(report4[which]["median_translation_m"].get<double>(),
                report[which]["median_translation_m"].get<double>() / 4, 1e-12) << which;
    EXPECT_DOUBLE_EQ(report4[which]["median_rotation_deg"].get<double>(),
                     report[which]["median_rotation_deg"].get<double>()) << which;
  }
  ASSERT_EQ(report4["refined"]["recall"].size(), 2u);
  EXPECT_DOUBLE_EQ(report4["refined"]["recall"][0]["translation_m"].get<double>(), 0.005);
  EXPECT_DOUBLE_EQ(report4["refined"]["recall"][1]["rotation_deg"].get<double>(), 5.0);
  // The pictures of the run: a split per pose of the chosen query, the CDFs.
  const fs::path figures_tool = UgsLoc().parent_path().parent_path() / "tools" / "ugs-localization-figures";
  ASSERT_TRUE(fs::exists(figures_tool)) << figures_tool;
  const std::string query = results.results[0].name;
  const auto figures = [&](const std::string& extra) {
    const std::string command = "'" + figures_tool.string() + "' --map " + Path("scene/map.ply") + " --queries " +
                                Path("queries.json") + " --results " + Path("results.json") + " --width 64 --out " +
                                Path("figures") + " " + extra + " >/dev/null 2>" + Path("figures.err");
    const int status = std::system(command.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  ASSERT_EQ(figures("--query " + query), 0) << ReadText(*work_ / "figures.err");
  const std::string stem = fs::path(query).stem().string();
  for (const std::string& file : {stem + "_prior.png", stem + "_gscpr.png", stem + "_inliers_over_uncertainty.png",
                                   std::string("error_cdf.png")}) {
    const Image image = ReadImage((*work_ / "figures" / file).string());
    EXPECT_GT(image.width, 0) << file;
  }
  EXPECT_EQ(ReadImage((*work_ / "figures" / (stem + "_prior.png")).string()).width, 64);
  // The uncertainty picture: the render's size and a colour bar below.
  const Image split = ReadImage((*work_ / "figures" / (stem + "_prior.png")).string());
  const Image inliers = ReadImage((*work_ / "figures" / (stem + "_inliers_over_uncertainty.png")).string());
  EXPECT_EQ(inliers.width, split.width);
  EXPECT_EQ(inliers.height, split.height + 44);
  EXPECT_EQ(figures("--query no_such_query"), 1);
  EXPECT_NE(ReadText(*work_ / "figures.err").find("no_such_query"), std::string::npos);

  for (const std::string bad : {"--units-per-metre 0", "--units-per-metre -2", "--recall 5cm", "--recall 5cm/-1deg"}) {
    const ProgramRun run = RunLoc("eval --results " + Path("results.json") + " --queries " + Path("queries.json") +
                                      " " + bad,
                                  *work_);
    EXPECT_EQ(run.exit_code, 1) << bad;
    EXPECT_NE(run.err.find(bad.substr(bad.find(' ') + 1)), std::string::npos) << bad << ": " << run.err;
  }
}

TEST_F(UgsLocCli, ScaffoldGsMapsGiveTheSameResultContract) {
  // The scene's map distilled into Scaffold-GS at its training and query
  // views (the fit is to the explicit map's attributes), as a map file.
  const std::string scene = (*work_ / "scene").string();
  std::vector<PosedImage> views = ReadTransformsJson(scene + "/train/transforms.json").images;
  for (const PosedImage& v : ReadTransformsJson(scene + "/query/transforms.json").images) views.push_back(v);
  ScaffoldDistillOptions distill;
  distill.iterations = 1000;
  distill.evaluation_stride = 0;
  UncertaintyMap map;
  map.model = DistillScaffold(ReadInriaPly(scene + "/map.ply"), views, distill);
  WriteMapFile((*work_ / "scaffold.vdb").string(), map);

  ProgramRun run = RunLoc("--map " + Path("scaffold.vdb") + " --queries " + Path("queries.json") + " --out " +
                              Path("scaffold_results.json") + " --config gscpr --seed 1",
                          *work_);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.err.find("Scaffold-GS anchors"), std::string::npos) << run.err;
  run = RunLoc("--map " + Path("scene/map.ply") + " --queries " + Path("queries.json") + " --out " +
                   Path("explicit_results.json") + " --config gscpr --seed 1",
               *work_);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const ResultSet scaffold = ReadResults((*work_ / "scaffold_results.json").string());
  const ResultSet explicit_map = ReadResults((*work_ / "explicit_results.json").string());
  ASSERT_EQ(scaffold.results.size(), explicit_map.results.size());
  int compared_ok = 0;
  for (std::size_t i = 0; i < scaffold.results.size(); ++i) {
    const QueryResult& a = explicit_map.results[i];
    const QueryResult& b = scaffold.results[i];
    EXPECT_EQ(a.name, b.name);
    // Where the explicit map passes narrowly, the distilled one (~35 dB of
    // it) may not; elsewhere the statuses agree.
    if (a.status != QueryStatus::kOk || a.num_inliers >= 60) {
      compared_ok += a.status == QueryStatus::kOk;
      EXPECT_EQ(a.status, b.status) << a.name << ": " << b.reason;
      EXPECT_EQ(a.pose_source, b.pose_source) << a.name;
      EXPECT_EQ(a.covariance.has_value(), b.covariance.has_value()) << a.name;
    }
  }
  EXPECT_GE(compared_ok, 1);
  // The same JSON keys per result.
  const nlohmann::json a = nlohmann::json::parse(ReadText(*work_ / "explicit_results.json"));
  const nlohmann::json b = nlohmann::json::parse(ReadText(*work_ / "scaffold_results.json"));
  for (std::size_t i = 0; i < a["results"].size(); ++i) {
    std::vector<std::string> keys_a, keys_b;
    for (const auto& item : a["results"][i].items()) keys_a.push_back(item.key());
    for (const auto& item : b["results"][i].items()) keys_b.push_back(item.key());
    EXPECT_EQ(keys_a, keys_b) << i;
  }
}

TEST_F(UgsLocCli, BadInputIsAOneLineErrorNamingTheProblem) {
  ProgramRun run = RunLoc("--queries " + Path("queries.json") + " --out " + Path("r.json"), *work_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("--map"), std::string::npos) << run.err;

  std::ofstream(*work_ / "broken.json") << "{\"format\": \"ugs-queries\", \"version\": 1, \"queries\": [{\"name\": 3}]}";
  run = RunLoc("--map " + Path("scene/map.ply") + " --queries " + Path("broken.json") + " --out " + Path("r.json"),
               *work_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("broken.json"), std::string::npos) << run.err;
  EXPECT_FALSE(fs::exists(*work_ / "r.json"));

  run = RunLoc("--map " + Path("no_such_map.ply") + " --queries " + Path("queries.json") + " --out " + Path("r.json"),
               *work_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("no_such_map.ply"), std::string::npos) << run.err;

  run = RunLoc("--map " + Path("scene/map.ply") + " --queries " + Path("queries.json") + " --out " + Path("r.json") +
                   " --trace " + Path("no_such_dir/trace.json"),
               *work_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("no_such_dir/trace.json"), std::string::npos) << run.err;
  EXPECT_FALSE(fs::exists(*work_ / "r.json"));

  run = RunLoc("--map " + Path("scene/map.ply") + " --queries " + Path("queries.json") + " --out " + Path("r.json") +
                   " --photometric maybe",
               *work_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("--photometric"), std::string::npos) << run.err;

  for (const std::string bad : {" --retrieval sometimes", " --retrieval-top-k -2"}) {
    run = RunLoc("--map " + Path("scene/map.ply") + " --queries " + Path("queries.json") + " --out " + Path("r.json") +
                     bad,
                 *work_);
    EXPECT_EQ(run.exit_code, 1) << bad;
    EXPECT_NE(run.err.find(bad.substr(1, bad.find(' ', 1) - 1)), std::string::npos) << run.err;
  }

  run = RunLoc("--map " + Path("scene/map.ply") + " --queries " + Path("queries.json") + " --out " + Path("r.json") +
                   " --config fastest",
               *work_);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("fastest"), std::string::npos) << run.err;
}

}  // namespace
}  // namespace ugs
