// ugs-bench-triangulation: the initial-point triangulator (docs/triangulation.md)
// on the real fox photos: the 50 training photos of split.json, undistorted
// and downscaled by --downscale with area filtering, triangulated with the
// given options; prints the summary (points, time per phase, reprojection
// error, points per photo). --baseline also runs a plain OpenCV pipeline on
// the same photos: SIFT, brute-force ratio-test matching with the 3 nearest
// views (camera centres), two-view triangulation of every match.
#include <CLI/CLI.hpp>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <set>
#include <sys/resource.h>
#include <string>
#include <vector>

#include "bench_util.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/image.h"
#include "ugs/triangulation/triangulation.h"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// CPU time of the process (all threads, user + system): on a shared machine
// wall-clock time also counts the time spent waiting for a core.
double ProcessCpuSeconds() {
  rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

struct Photo {
  std::string name;
  ugs::Image image;
  ugs::PinholeCamera camera;
  ugs::Rigid3d cam_from_world;
};

std::vector<Photo> LoadTraining(const std::string& folder, int downscale) {
  const ugs::CameraSet set = ugs::ReadTransformsJson((fs::path(folder) / "transforms.json").string());
  std::ifstream split_file(fs::path(folder) / "split.json");
  if (!split_file) throw std::runtime_error("cannot read " + (fs::path(folder) / "split.json").string());
  const nlohmann::json split = nlohmann::json::parse(split_file);
  std::map<std::string, const ugs::PosedImage*> by_name;
  for (const ugs::PosedImage& p : set.images) by_name[p.name] = &p;
  std::vector<Photo> photos;
  for (const auto& name : split.at("train")) {
    const auto it = by_name.find(name.get<std::string>());
    if (it == by_name.end()) throw std::runtime_error("split.json names " + name.get<std::string>() + ", not in transforms.json");
    photos.push_back({it->first, {}, it->second->camera, it->second->cam_from_world});
  }
  tbb::parallel_for(std::size_t{0}, photos.size(), [&](std::size_t i) {
    const ugs::PosedImage& posed = *by_name.at(photos[i].name);
    const ugs::Image raw = ugs::ReadImage(posed.image_path);
    const ugs::Image undistorted = ugs::UndistortImage(raw, posed.camera);
    const ugs::PinholeCamera camera = posed.camera.WithoutDistortion().Scaled(posed.camera.width / downscale);
    photos[i].image = ugs::ResizeImage(undistorted, camera.width, camera.height);
    photos[i].camera = camera;
  });
  return photos;
}

void WritePly(const std::string& path, const ugs::TriangulatedPoints& points) {
  std::ofstream out(path);
  out << "ply\nformat ascii 1.0\nelement vertex " << points.points_in_world.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
         "property uchar blue\nend_header\n";
  for (std::size_t i = 0; i < points.points_in_world.size(); ++i) {
    const Eigen::Vector3d& p = points.points_in_world[i];
    const Eigen::Vector3f c = points.rgb[i] * 255.f;
    out << p.x() << ' ' << p.y() << ' ' << p.z() << ' ' << int(c.x() + 0.5f) << ' ' << int(c.y() + 0.5f) << ' '
        << int(c.z() + 0.5f) << '\n';
  }
}

// The plain pipeline: OpenCV SIFT (default settings), BFMatcher k = 2 with
// Lowe's ratio 0.8, each photo with its 3 nearest (camera centre), two-view
// cv::triangulatePoints of every match; "kept" counts those in front of both
// cameras within 2 px in both.
void RunBaseline(const std::vector<Photo>& photos) {
  const auto t0 = Clock::now();
  const double cpu0 = ProcessCpuSeconds();
  const int n = static_cast<int>(photos.size());
  std::vector<std::vector<cv::KeyPoint>> keypoints(n);
  std::vector<cv::Mat> descriptors(n);
  tbb::parallel_for(0, n, [&](int i) {
    cv::Mat grey(photos[i].image.height, photos[i].image.width, CV_8UC1);
    for (int y = 0; y < grey.rows; ++y) {
      for (int x = 0; x < grey.cols; ++x) {
        const ugs::Image& im = photos[i].image;
        const float g = 0.299f * im.at(x, y, 0) + 0.587f * im.at(x, y, 1) + 0.114f * im.at(x, y, 2);
        grey.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(g * 255.f);
      }
    }
    cv::SIFT::create()->detectAndCompute(grey, cv::noArray(), keypoints[i], descriptors[i]);
  });
  const double detect = Seconds(t0);
  std::set<std::pair<int, int>> pair_set;
  for (int i = 0; i < n; ++i) {
    std::vector<std::pair<double, int>> d;
    const Eigen::Vector3d ci = ugs::CameraCentreInWorld(photos[i].cam_from_world);
    for (int j = 0; j < n; ++j) {
      if (j != i) d.emplace_back((ugs::CameraCentreInWorld(photos[j].cam_from_world) - ci).norm(), j);
    }
    std::sort(d.begin(), d.end());
    for (int k = 0; k < 3 && k < int(d.size()); ++k) pair_set.emplace(std::min(i, d[k].second), std::max(i, d[k].second));
  }
  const std::vector<std::pair<int, int>> pairs(pair_set.begin(), pair_set.end());
  std::vector<std::size_t> raw(pairs.size()), kept(pairs.size());
  tbb::parallel_for(std::size_t{0}, pairs.size(), [&](std::size_t k) {
    const auto [a, b] = pairs[k];
    std::vector<std::vector<cv::DMatch>> knn;
    cv::BFMatcher(cv::NORM_L2).knnMatch(descriptors[a], descriptors[b], knn, 2);
    std::vector<cv::Point2f> pa, pb;
    for (const auto& m : knn) {
      if (m.size() == 2 && m[0].distance < 0.8f * m[1].distance) {
        pa.push_back(keypoints[a][m[0].queryIdx].pt);
        pb.push_back(keypoints[b][m[0].trainIdx].pt);
      }
    }
    raw[k] = pa.size();
    if (pa.empty()) return;
    auto projection = [](const Photo& p) {
      cv::Mat P(3, 4, CV_64F);
      const Eigen::Matrix<double, 3, 4> m = p.camera.K() * p.cam_from_world.ToMatrix4().topRows<3>();
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 4; ++c) P.at<double>(r, c) = m(r, c);
      }
      return P;
    };
    cv::Mat X;
    cv::triangulatePoints(projection(photos[a]), projection(photos[b]), pa, pb, X);
    X.convertTo(X, CV_64F);
    for (int c = 0; c < X.cols; ++c) {
      const Eigen::Vector3d x(X.at<double>(0, c) / X.at<double>(3, c), X.at<double>(1, c) / X.at<double>(3, c),
                              X.at<double>(2, c) / X.at<double>(3, c));
      bool ok = x.allFinite();
      for (int v = 0; v < 2 && ok; ++v) {
        const Photo& p = photos[v == 0 ? a : b];
        const cv::Point2f& obs = v == 0 ? pa[c] : pb[c];
        const Eigen::Vector3d xc = p.cam_from_world * x;
        ok = xc.z() > 0 && (p.camera.Project(xc) - Eigen::Vector2d(obs.x, obs.y)).norm() <= 2.0;
      }
      kept[k] += ok;
    }
  });
  std::size_t total_raw = 0, total_kept = 0;
  for (std::size_t k = 0; k < pairs.size(); ++k) total_raw += raw[k], total_kept += kept[k];
  std::printf("baseline (OpenCV SIFT, BF ratio 0.8, 3 nearest, two-view): %zu pairs, %zu points (%zu in front and "
              "within 2 px), detect %.2f s, total %.2f s (CPU %.2f s)\n",
              pairs.size(), total_raw, total_kept, detect, Seconds(t0), ProcessCpuSeconds() - cpu0);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The initial-point triangulator on the real fox photos (docs/triangulation.md)"};
  std::string data = (fs::path(ugs::tools::SharedDataDir()) / "fox").string();
  int downscale = 4, threads = 0;
  bool baseline = false;
  std::string ply;
  ugs::TriangulationOptions options;
  app.add_option("--data", data, "The fox folder (transforms.json, split.json, images/)");
  app.add_option("--downscale", downscale, "Divide the photos' size by this (area filter)")->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "Threads (0: TBB's default)")->check(CLI::NonNegativeNumber);
  app.add_option("--neighbours", options.neighbours, "Partners per photo");
  app.add_option("--max-features", options.max_features, "SIFT features per photo");
  app.add_option("--contrast", options.sift_contrast_threshold, "SIFT contrast threshold");
  app.add_option("--upsample-max-width", options.sift_upsample_max_width, "Double SIFT's first octave up to this width");
  app.add_option("--ratio", options.ratio_test, "Lowe's ratio");
  app.add_option("--max-epipolar-error", options.max_epipolar_error_px, "Guided matching band (px)");
  app.add_option("--max-reprojection-error", options.max_reprojection_error_px, "px");
  app.add_option("--min-angle", options.min_triangulation_angle_deg, "Minimum triangulation angle (degrees)");
  app.add_option("--min-track-length", options.min_track_length, "Observations per point");
  app.add_flag("--no-refine", [&](std::int64_t) { options.refine = false; }, "Skip the Ceres refinement");
  app.add_flag("--baseline", baseline, "Also run the plain OpenCV pipeline");
  app.add_option("--ply", ply, "Write the points to this ASCII PLY");
  CLI11_PARSE(app, argc, argv);

  if (!fs::exists(fs::path(data) / "transforms.json")) {
    std::fprintf(stderr, "ugs-bench-triangulation: %s/transforms.json not found (pass --data or set UGS_SHARED_DATA)\n",
                 data.c_str());
    return 2;
  }
  std::unique_ptr<tbb::global_control> limit;
  if (threads > 0) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
  options.num_threads = threads;

  const auto t_load = Clock::now();
  const std::vector<Photo> photos = LoadTraining(data, downscale);
  const double load_seconds = Seconds(t_load);
  std::vector<ugs::TriangulationView> views;
  for (const Photo& p : photos) views.push_back({&p.image, nullptr, p.camera, p.cam_from_world});

  ugs::TriangulationSummary s;
  const double cpu0 = ProcessCpuSeconds();
  const ugs::TriangulatedPoints points = ugs::TriangulatePoints(views, options, &s);
  const double cpu = ProcessCpuSeconds() - cpu0;
  std::printf("fox: %zu training photos %dx%d (downscale %d), loaded and undistorted in %.2f s\n", photos.size(),
              photos[0].camera.width, photos[0].camera.height, downscale, load_seconds);
  std::printf("pairs %zu, features %zu, matches %zu (%zu conflicting), tracks %zu\n", s.num_pairs, s.num_features,
              s.num_matches, s.conflicting_matches, s.num_tracks);
  std::printf("points %zu (observations %zu, mean track length %.2f)\n", s.num_points, s.num_observations,
              s.num_points ? double(s.num_observations) / s.num_points : 0.0);
  std::printf("rejected tracks: track length %zu, depth %zu, angle %zu, reprojection %zu\n",
              s.rejected_track_length, s.rejected_depth, s.rejected_angle,
              s.rejected_reprojection);
  std::printf("median reprojection error %.3f px\n", s.median_reprojection_error_px);
  std::vector<std::size_t> per_view = s.points_per_view;
  std::sort(per_view.begin(), per_view.end());
  if (!per_view.empty()) {
    std::printf("points per photo: min %zu, median %zu, max %zu\n", per_view.front(), per_view[per_view.size() / 2],
                per_view.back());
  }
  std::printf("time: detect %.2f s, match %.2f s, triangulate %.2f s, refine %.2f s, total %.2f s (CPU %.2f s)\n",
              s.detect_seconds, s.match_seconds, s.triangulate_seconds, s.refine_seconds, s.total_seconds, cpu);
  if (!ply.empty()) WritePly(ply, points);
  if (baseline) RunBaseline(photos);
  return 0;
}
