// ugs-bench-train: trains fox (../shared/data/fox, its split) as `ugs-map
// train` does and prints held-out PSNR / SSIM against wall time, with it/s
// and peak memory; writes the curve as CSV and a PNG plot, and side-by-side
// held-out views (render | photo) for docs/training.md.
#include <sys/resource.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bench_util.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/map_file.h"
#include "ugs/render/view_gaussians.h"
#include "ugs/training/train_command.h"

namespace fs = std::filesystem;

namespace {

struct CurvePoint {
  double seconds;  // of the whole command
  int iteration;
  std::size_t anchors;
  double psnr, ssim;
};

double PeakMemoryGiB() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / (1024.0 * 1024.0);  // kB -> GiB
}

void WritePlot(const std::vector<CurvePoint>& curve, double target, const std::string& path) {
  const int w = 640, h = 400, left = 60, right = 20, top = 20, bottom = 50;
  cv::Mat image(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  double t_max = 1, p_min = 1e9, p_max = -1e9;
  for (const CurvePoint& c : curve) t_max = std::max(t_max, c.seconds), p_min = std::min(p_min, c.psnr),
                                    p_max = std::max(p_max, c.psnr);
  p_min = std::floor(std::min(p_min, target - 2.0)), p_max = std::ceil(std::max(p_max, target + 1.0));
  const auto x_of = [&](double t) { return int(left + (w - left - right) * t / t_max); };
  const auto y_of = [&](double p) { return int(h - bottom - (h - top - bottom) * (p - p_min) / (p_max - p_min)); };
  cv::rectangle(image, {left, top}, {w - right, h - bottom}, cv::Scalar(0, 0, 0), 1);
  for (double p = p_min; p <= p_max; p += 2)
    cv::putText(image, std::to_string(int(p)), {8, y_of(p) + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0});
  for (int m = 0; m <= int(t_max / 60); ++m)
    cv::putText(image, std::to_string(m), {x_of(60.0 * m) - 4, h - bottom + 16}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                {0, 0, 0});
  cv::putText(image, "wall time (min)", {w / 2 - 50, h - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0});
  cv::putText(image, "held-out PSNR (dB)", {left + 6, top + 16}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0});
  cv::line(image, {left, y_of(target)}, {w - right, y_of(target)}, cv::Scalar(0, 0, 200), 1, cv::LINE_AA);
  for (std::size_t i = 1; i < curve.size(); ++i)
    cv::line(image, {x_of(curve[i - 1].seconds), y_of(curve[i - 1].psnr)}, {x_of(curve[i].seconds), y_of(curve[i].psnr)},
             cv::Scalar(160, 60, 0), 2, cv::LINE_AA);
  for (const CurvePoint& c : curve) cv::circle(image, {x_of(c.seconds), y_of(c.psnr)}, 3, cv::Scalar(160, 60, 0), -1);
  cv::imwrite(path, image);
}

// render | photo, 8-bit BGR.
void WriteSideBySide(const ugs::SplatModel& model, const ugs::TrainingPhoto& photo, double near_plane,
                     const std::string& path) {
  ugs::MapRenderer renderer;
  ugs::RenderResult result;
  ugs::RenderOptions options;
  options.near_plane = near_plane;
  renderer.Render(model, photo.camera, photo.cam_from_world, options, &result);
  const int w = photo.camera.width, h = photo.camera.height;
  cv::Mat out(h, 2 * w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        const std::size_t e = 3 * (std::size_t(y) * w + x) + c;
        out.at<cv::Vec3b>(y, x)[2 - c] = cv::saturate_cast<uint8_t>(255.0f * std::clamp(result.rgb[e], 0.f, 1.f) + 0.5f);
        out.at<cv::Vec3b>(y, w + x)[2 - c] = cv::saturate_cast<uint8_t>(255.0f * photo.rgb.data[e] + 0.5f);
      }
  cv::imwrite(path, out);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ugs-bench-train: held-out PSNR/SSIM of `ugs-map train` on fox against wall time"};
  std::string data = ugs::tools::SharedDataDir() + "/fox", out_dir = "train-bench";
  ugs::TrainCommandOptions options;
  options.downscale = 4;
  options.train.time_budget_seconds = 600;
  options.train.iterations = 1000000;
  double every = 60, target = 28;
  app.add_option("--data", data, "fox folder (transforms.json, split.json, images/)");
  app.add_option("--out-dir", out_dir, "Where the map, report, curve and pictures go");
  app.add_option("--downscale", options.downscale, "Photo downscale (4: 270x480)");
  app.add_option("--time-budget", options.train.time_budget_seconds, "Seconds for the whole run (0: --iterations)");
  app.add_option("--iterations", options.train.iterations, "Iterations (with --time-budget 0)");
  app.add_option("--every", every, "Seconds of training between held-out scores");
  app.add_option("--threads", options.threads, "Threads (0: all cores)");
  app.add_option("--seed", options.seed, "Seed");
  app.add_option("--model", options.model, "scaffold or 3dgs");
  app.add_option("--voxel-size", options.scaffold_init.config.voxel_size, "Anchor voxel (0: automatic)");
  app.add_option("--target", target, "The target line of the plot, dB");
  std::string existing;
  app.add_option("--map", existing, "Score and picture this trained map instead of training");
  CLI11_PARSE(app, argc, argv);
  if (!fs::exists(fs::path(data) / "transforms.json")) {
    std::cerr << "ugs-bench-train: " << data << "/transforms.json not found (the shared fox data is absent)\n";
    return 1;
  }
  fs::create_directories(out_dir);
  options.images_dir = data;
  options.cameras_path = data + "/transforms.json";
  options.split_path = data + "/split.json";
  options.output_path = out_dir + "/fox-" + options.model + ".vdb";
  options.report_path = out_dir + "/train.json";
  options.progress_bar = false;

  // The held-out photos as the command loads them, for the curve.
  const ugs::CameraSet cameras = ugs::ReadCameraSet(options.cameras_path);
  const ugs::TrainTestSplit split = ugs::ReadSplitJson(options.split_path, cameras);
  ugs::TrainingPhotoOptions photo_options;
  photo_options.images_dir = data;
  photo_options.downscale = options.downscale;
  const std::vector<ugs::TrainingPhoto> test = ugs::LoadTrainingPhotos(cameras, split.test, photo_options);

  if (!existing.empty()) {
    const ugs::SplatModel trained = ugs::ReadMapFile(existing).model;
    const ugs::ViewMetrics m = ugs::EvaluateViews(trained, test, options.train.near_plane);
    for (const ugs::ViewMetric& v : m.views) std::printf("%s psnr %.2f ssim %.4f\n", v.name.c_str(), v.psnr, v.ssim);
    std::printf("held-out PSNR %.2f dB, SSIM %.4f\n", m.mean_psnr, m.mean_ssim);
    for (std::size_t v = 0; v < test.size(); ++v)
      WriteSideBySide(trained, test[v], options.train.near_plane,
                      out_dir + "/heldout_" + fs::path(test[v].name).stem().string() + ".png");
    return 0;
  }
  const auto start = std::chrono::steady_clock::now();
  std::vector<CurvePoint> curve;
  double scoring_seconds = 0;
  std::printf("%8s %10s %8s %10s %8s\n", "wall_s", "iteration", "anchors", "psnr_dB", "ssim");
  const auto snapshot = [&](const ugs::SplatModel& model, const ugs::TrainProgress& p) {
    const ugs::ViewMetrics m = ugs::EvaluateViews(model, test, options.train.near_plane);
    // Wall time of the command without the scoring (which pauses the schedule's clock too).
    scoring_seconds += m.seconds;
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() - scoring_seconds;
    curve.push_back({wall, p.iteration, p.num_elements, m.mean_psnr, m.mean_ssim});
    std::printf("%8.1f %10d %8zu %10.2f %8.4f\n", wall, p.iteration, p.num_elements, m.mean_psnr, m.mean_ssim);
    std::fflush(stdout);
  };
  const ugs::TrainCommandReport report = ugs::RunTrainCommand(options, std::cerr, snapshot, every);

  std::ofstream csv(out_dir + "/curve.csv");
  csv << "wall_s,iteration,anchors,psnr_db,ssim\n";
  for (const CurvePoint& c : curve)
    csv << c.seconds << "," << c.iteration << "," << c.anchors << "," << c.psnr << "," << c.ssim << "\n";
  WritePlot(curve, target, out_dir + "/curve.png");
  const ugs::SplatModel trained = ugs::ReadMapFile(options.output_path).model;
  for (std::size_t v : {std::size_t{0}, test.size() / 2, test.size() - 1}) {
    const std::string name = fs::path(test[v].name).stem().string();
    WriteSideBySide(trained, test[v], options.train.near_plane, out_dir + "/heldout_" + name + ".png");
  }
  std::cout << ugs::DescribeTrainReport(report);
  std::printf("summary: held-out PSNR %.2f dB, SSIM %.4f (training views %.2f dB); %d iterations, %.2f it/s; "
              "total %.1f s (init %.1f s, %zu points); peak memory %.2f GiB\n",
              report.test_metrics.mean_psnr, report.test_metrics.mean_ssim, report.train_metrics.mean_psnr,
              report.train.iterations, report.train.iterations / std::max(report.train.seconds, 1e-9),
              report.total_seconds, report.init_seconds, report.num_initial_points, PeakMemoryGiB());
  return 0;
}
