// ugs-bench-retrieval: how well the map's retrieval index (VLAD of RootSIFT,
// docs/retrieval.md) finds the training views nearest a query, what it costs
// and how large it is, per vocabulary size and working width.
//
// Data: the real fox photos (../shared/data/fox: 50 training photos indexed,
// the 17 test photos queried; skipped when absent) and the built-in scene
// (its imperfect map rendered at the training poses, queried with the clean
// scene's photos at the query poses: index source "renders").
//
// The truly nearest view of a query: among the 5 training views whose camera
// centres are nearest the query's, the one whose optical axis is closest in
// angle. recall@K: the fraction of queries whose top K retrieved views hold
// it. Chance (K / views) is printed as the baseline. Also the top-1 view's
// pose error (centre distance in scene units and metres where known, axis
// angle), and per query the CPU time of the descriptor (features + VLAD) and
// of the search.
#include <CLI/CLI.hpp>
#include <tbb/global_control.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <map>
#include <opencv2/core.hpp>
#include <sstream>
#include <string>
#include <time.h>
#include <vector>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/image.h"
#include "ugs/formats/pose.h"
#include "ugs/formats/split.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/render/rasterizer.h"
#include "ugs/render/render_output.h"
#include "ugs/retrieval/retrieval.h"

namespace {

using ugs::Image;
using ugs::Rigid3d;

double ThreadCpuMs() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}


double AxisAngleDeg(const Rigid3d& a, const Rigid3d& b) {
  const Eigen::Vector3d za = a.rotation.inverse() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d zb = b.rotation.inverse() * Eigen::Vector3d::UnitZ();
  return std::acos(std::clamp(za.dot(zb), -1.0, 1.0)) * 180 / M_PI;
}

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

struct Dataset {
  std::string name;
  std::string source;  // "photos" | "renders"
  double metres_per_unit = 0;  // 0: unknown
  std::vector<ugs::IndexedView> views;
  std::function<Image(std::size_t)> view_image;
  std::vector<ugs::PosedImage> queries;
  std::function<Image(std::size_t)> query_image;
};

int TrulyNearest(const Dataset& data, const Rigid3d& query) {
  std::vector<std::pair<double, int>> by_distance;
  for (std::size_t v = 0; v < data.views.size(); ++v) {
    by_distance.push_back({(CameraCentreInWorld(data.views[v].cam_from_world) - CameraCentreInWorld(query)).norm(), int(v)});
  }
  std::sort(by_distance.begin(), by_distance.end());
  by_distance.resize(std::min<std::size_t>(5, by_distance.size()));
  int best = -1;
  double best_angle = 1e9;
  for (const auto& [d, v] : by_distance) {
    const double a = AxisAngleDeg(data.views[v].cam_from_world, query);
    if (a < best_angle) best_angle = a, best = v;
  }
  return best;
}

void Bench(const Dataset& data, const ugs::VladOptions& options, int top_k) {
  const auto t0 = std::chrono::steady_clock::now();
  const ugs::RetrievalIndex index = ugs::BuildRetrievalIndex(data.views, data.view_image, data.source, options);
  const double build_s = Seconds(t0);
  const std::vector<int> ks = {1, 3, 5, 10};
  std::vector<int> hits(ks.size(), 0);
  std::vector<double> describe_ms, search_ms, centre_error, angle_error;
  for (std::size_t q = 0; q < data.queries.size(); ++q) {
    const Image image = data.query_image(q);
    double c0 = ThreadCpuMs();
    const std::vector<float> d = ugs::QueryDescriptor(index, image, data.queries[q].camera);
    describe_ms.push_back(ThreadCpuMs() - c0);
    c0 = ThreadCpuMs();
    const std::vector<ugs::RetrievedView> top = ugs::Retrieve(index, d, std::max(top_k, ks.back()));
    search_ms.push_back(ThreadCpuMs() - c0);
    const int truth = TrulyNearest(data, data.queries[q].cam_from_world);
    for (std::size_t i = 0; i < ks.size(); ++i) {
      hits[i] += std::any_of(top.begin(), top.begin() + std::min<std::size_t>(ks[i], top.size()),
                             [&](const ugs::RetrievedView& r) { return r.view == truth; });
    }
    const Rigid3d& found = index.views[top[0].view].cam_from_world;
    centre_error.push_back((CameraCentreInWorld(found) - CameraCentreInWorld(data.queries[q].cam_from_world)).norm());
    angle_error.push_back(AxisAngleDeg(found, data.queries[q].cam_from_world));
  }
  const double n = data.queries.size();
  const std::size_t bytes = index.stored_bytes();
  std::printf("%-8s K %3d  width %4d | recall@1 %5.1f%% @3 %5.1f%% @5 %5.1f%% @10 %5.1f%% (chance @1 %4.1f%%, @10 %4.1f%%)"
              " | top-1 off by median %.3f units",
              data.name.c_str(), options.num_words, options.working_width, 100 * hits[0] / n, 100 * hits[1] / n,
              100 * hits[2] / n, 100 * hits[3] / n, 100.0 / data.views.size(),
              100.0 * std::min<double>(10, data.views.size()) / data.views.size(), Median(centre_error));
  if (data.metres_per_unit > 0) std::printf(" (%.2f m)", Median(centre_error) * data.metres_per_unit);
  std::printf(", %.1f deg | query: describe %.1f ms, search %.3f ms (CPU, median) | index %.0f KB, built in %.1f s\n",
              Median(angle_error), Median(describe_ms), Median(search_ms), bytes / 1024.0, build_s);
}

bool FoxDataset(const std::filesystem::path& folder, Dataset* data) {
  if (!std::filesystem::exists(folder / "transforms.json") || !std::filesystem::exists(folder / "split.json")) {
    std::printf("fox: skipped, no transforms.json and split.json under %s (set UGS_SHARED_DATA)\n", folder.c_str());
    return false;
  }
  const ugs::CameraSet set = ugs::ReadTransformsJson((folder / "transforms.json").string());
  const ugs::TrainTestSplit split = ugs::ReadSplitJson((folder / "split.json").string(), set);
  std::map<std::string, const ugs::PosedImage*> by_name;
  for (const ugs::PosedImage& p : set.images) by_name[p.name] = &p;
  data->name = "fox";
  data->source = "photos";
  auto paths = std::make_shared<std::vector<std::string>>();
  for (const std::string& name : split.train) {
    const ugs::PosedImage& p = *by_name.at(name);
    data->views.push_back({p.name, p.camera, p.cam_from_world});
    paths->push_back(p.image_path);
  }
  for (const std::string& name : split.test) data->queries.push_back(*by_name.at(name));
  // Photos are decoded once and kept (a few hundred MB): each
  // configuration then measures retrieval, not JPEG decoding.
  auto cache = std::make_shared<std::vector<Image>>(paths->size());
  data->view_image = [paths, cache](std::size_t i) {
    if ((*cache)[i].data.empty()) (*cache)[i] = ugs::ReadImage((*paths)[i]);
    return (*cache)[i];
  };
  auto queries = std::make_shared<std::vector<Image>>();
  for (const ugs::PosedImage& q : data->queries) queries->push_back(ugs::ReadImage(q.image_path));
  data->query_image = [queries](std::size_t i) { return (*queries)[i]; };
  return true;
}

Dataset BuiltInDataset(bool small) {
  ugs::SynthSceneOptions options = small ? ugs::SynthSceneOptions::Small() : ugs::SynthSceneOptions();
  auto scene = std::make_shared<ugs::SynthScene>(ugs::MakeSynthScene(options));
  const ugs::RenderOptions render = ugs::SynthRenderOptions(options);
  Dataset data;
  data.name = small ? "built-in(small)" : "built-in";
  data.source = "renders";
  data.metres_per_unit = 1;
  for (const ugs::PosedImage& p : scene->training_views.images) data.views.push_back({p.name, p.camera, p.cam_from_world});
  data.queries = scene->query_views.images;
  data.view_image = [scene, render](std::size_t i) {
    const ugs::PosedImage& p = scene->training_views.images[i];
    return ugs::RenderResultToImage(ugs::Render(scene->imperfect, p.camera, p.cam_from_world, render));
  };
  data.query_image = [scene, render](std::size_t i) {
    const ugs::PosedImage& p = scene->query_views.images[i];
    return ugs::RenderResultToImage(ugs::Render(scene->clean, p.camera, p.cam_from_world, render));
  };
  return data;
}

std::vector<int> IntList(const std::string& text) {
  std::vector<int> out;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');) out.push_back(std::stoi(item));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Retrieval recall, cost and index size (docs/retrieval.md)"};
  std::string words = "16,32,64", widths = "320,480", scenes = "fox,built-in";
  bool small = false;
  int threads = 2;
  app.add_option("--num-words", words, "Vocabulary sizes, comma-separated");
  app.add_option("--working-width", widths, "Working widths, comma-separated");
  app.add_option("--scenes", scenes, "fox, built-in (comma-separated)");
  app.add_flag("--small", small, "The small built-in scene (320 x 240, 24k Gaussians)");
  app.add_option("--threads", threads, "Threads for building the index")->check(CLI::Range(1, 256));
  CLI11_PARSE(app, argc, argv);
  tbb::global_control parallelism(tbb::global_control::max_allowed_parallelism, threads);
  // The query's features on one core, as one localization gets per query.
  cv::setNumThreads(1);

  std::vector<Dataset> datasets;
  const char* env = std::getenv("UGS_SHARED_DATA");
  const std::filesystem::path shared = env != nullptr && *env != '\0' ? env : UGS_SHARED_DATA_DIR;
  if (scenes.find("fox") != std::string::npos) {
    Dataset fox;
    if (FoxDataset(shared / "fox", &fox)) datasets.push_back(std::move(fox));
  }
  if (scenes.find("built-in") != std::string::npos) datasets.push_back(BuiltInDataset(small));
  for (const Dataset& data : datasets) {
    std::printf("%s: %zu views indexed (%s), %zu queries\n", data.name.c_str(), data.views.size(), data.source.c_str(),
                data.queries.size());
    for (int width : IntList(widths)) {
      for (int k : IntList(words)) {
        ugs::VladOptions options;
        options.num_words = k;
        options.working_width = width;
        Bench(data, options, 10);
      }
    }
  }
  return 0;
}
