// ugs-reexpose-capture: a photo collection made from a posed capture: a
// fraction of its training photos re-exposed, each with its own strong
// random exposure, white balance and tone curve (ugs/query_sets/exposure.h),
// as photos taken on different days or by different cameras would be; the
// held-out photos, the cameras and the split unchanged. What the per-photo
// appearance embedding of `ugs-map train --appearance-dim` is for
// (docs/training.md, "Photo collections").
//
//   ugs-reexpose-capture --cameras transforms.json --images DIR [--split split.json]
//                        [--fraction 0.5] [--strength 1] [--seed S] --out DIR
#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>
#include <algorithm>
#include <cmath>
#include <exception>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/image.h"
#include "ugs/formats/split.h"
#include "ugs/query_sets/exposure.h"

namespace {

namespace fs = std::filesystem;

// The image as 8-bit BGR (or grey) in its own format, by its extension.
void WritePhoto(const std::string& path, const ugs::Image& image) {
  cv::Mat out(image.height, image.width, image.channels == 3 ? CV_8UC3 : CV_8UC1);
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      for (int c = 0; c < image.channels; ++c) {
        const float v = image.data[(std::size_t(y) * image.width + x) * image.channels + c];
        const uint8_t byte = uint8_t(std::lround(255.0 * std::clamp(v, 0.f, 1.f)));
        if (image.channels == 3) {
          out.at<cv::Vec3b>(y, x)[2 - c] = byte;
        } else {
          out.at<uint8_t>(y, x) = byte;
        }
      }
  fs::create_directories(fs::path(path).parent_path());
  if (!cv::imwrite(path, out, {cv::IMWRITE_JPEG_QUALITY, 95}))
    throw std::invalid_argument(path + ": cannot be written");
}

// Every training photo's index whose turn comes (fraction of them, spread
// evenly: every other one at 0.5).
std::set<std::size_t> Chosen(std::size_t count, double fraction) {
  std::set<std::size_t> chosen;
  const std::size_t n = std::size_t(std::lround(fraction * count));
  for (std::size_t i = 0; i < n; ++i) chosen.insert((2 * i + 1) * count / (2 * n));
  return chosen;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ugs-reexpose-capture: a capture whose training photos look taken on different days (docs/training.md)"};
  std::string cameras_path, images_dir, split_path, out_dir;
  double fraction = 0.5, strength = 1.0;
  uint64_t seed = 1;
  app.add_option("--cameras", cameras_path, "transforms.json or a COLMAP model folder")->required();
  app.add_option("--images", images_dir, "the folder the camera file's image paths resolve against")->required();
  app.add_option("--split", split_path, "split.json: only its training photos are re-exposed (else every photo)");
  app.add_option("--fraction", fraction, "the share of the training photos re-exposed")->capture_default_str();
  app.add_option("--strength", strength, "0: no change, 1: a stop and more, +-30 % white balance, gamma 0.7-1.4")
      ->capture_default_str();
  app.add_option("--seed", seed, "seed of the exposures")->capture_default_str();
  app.add_option("--out", out_dir, "the new capture's folder (camera file, split and photos)")->required();
  CLI11_PARSE(app, argc, argv);

  try {
    if (!(fraction >= 0 && fraction <= 1)) throw std::invalid_argument("--fraction must be in [0, 1]");
    if (!(strength >= 0 && strength <= 1)) throw std::invalid_argument("--strength must be in [0, 1]");
    if (fs::exists(out_dir) && !fs::is_empty(out_dir))
      throw std::invalid_argument("--out " + out_dir + " exists and is not empty");
    const ugs::CameraSet cameras = ugs::ReadCameraSet(cameras_path);
    std::vector<std::size_t> training;
    if (split_path.empty()) {
      for (std::size_t i = 0; i < cameras.images.size(); ++i) training.push_back(i);
    } else {
      const std::vector<std::string> names = ugs::ReadSplitJson(split_path, cameras).train;
      for (std::size_t i = 0; i < cameras.images.size(); ++i)
        if (std::find(names.begin(), names.end(), cameras.images[i].name) != names.end()) training.push_back(i);
    }
    const std::set<std::size_t> chosen = Chosen(training.size(), fraction);
    std::set<std::size_t> reexposed;
    for (std::size_t k : chosen) reexposed.insert(training[k]);

    fs::create_directories(out_dir);
    const fs::path camera_source(cameras_path);
    const fs::path camera_target = fs::path(out_dir) / camera_source.filename();
    fs::copy(camera_source, camera_target, fs::copy_options::recursive);
    if (!split_path.empty()) fs::copy_file(split_path, fs::path(out_dir) / fs::path(split_path).filename());
    nlohmann::ordered_json log = {{"format", "ugs-reexposed-capture"}, {"version", 1}, {"source", cameras_path},
                                  {"fraction", fraction}, {"strength", strength}, {"seed", seed}};
    nlohmann::ordered_json applied = nlohmann::ordered_json::object();
    for (std::size_t i = 0; i < cameras.images.size(); ++i) {
      const std::string& name = cameras.images[i].name;
      const fs::path source = fs::path(images_dir) / name, target = fs::path(out_dir) / name;
      fs::create_directories(target.parent_path());
      if (!reexposed.count(i)) {
        fs::copy_file(source, target);
        continue;
      }
      ugs::Image photo = ugs::ReadImage(source.string());
      const ugs::Exposure exposure = ugs::RandomExposure(seed, i, strength);
      ugs::ApplyExposure(exposure, &photo);
      WritePhoto(target.string(), photo);
      applied[name] = ugs::FormatExposure(exposure);
    }
    log["reexposed"] = std::move(applied);
    std::ofstream(fs::path(out_dir) / "exposures.json") << log.dump(1) << "\n";
    std::cout << "wrote " << out_dir << ": " << cameras.images.size() << " photos, " << reexposed.size()
              << " re-exposed (" << fs::path(out_dir) / "exposures.json" << ")\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "ugs-reexpose-capture: " << e.what() << "\n";
    return 1;
  }
}
