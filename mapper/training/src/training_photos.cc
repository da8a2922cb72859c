// Photos for training (training_photos.h).
#include "ugs/training/training_photos.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

#include "ugs/formats/error.h"

namespace ugs {
namespace fs = std::filesystem;
namespace {

const PosedImage& FindImage(const CameraSet& cameras, const std::string& name) {
  for (const PosedImage& image : cameras.images)
    if (image.name == name) return image;
  throw std::invalid_argument("training photos: " + name + " is not in the camera set");
}

std::string MaskPath(const std::string& masks_dir, const std::string& name) {
  const fs::path dir(masks_dir), rel(name);
  for (const fs::path& candidate : {dir / (rel.string() + ".png"), dir / fs::path(rel).replace_extension(".png"),
                                    dir / rel.filename().replace_extension(".png"), dir / rel})
    if (fs::is_regular_file(candidate)) return candidate.string();
  throw FormatError((dir / fs::path(rel).replace_extension(".png")).string(), "mask",
                    "no mask file for image " + name + " in " + masks_dir);
}

// The size after downscaling by d (at least 1 pixel).
int Scaled(int size, double d) { return std::max(1, static_cast<int>(std::lround(size / d))); }

// Where the undistorted camera sees beyond the photo there is no data: 1
// inside, fractional at the edge, 0 beyond (the photo's full size). A
// function of the camera alone, so computed once per distinct camera.
std::vector<float> UndistortedCoverage(const PinholeCamera& camera) {
  Image ones(camera.width, camera.height, 1);
  std::fill(ones.data.begin(), ones.data.end(), 1.0f);
  return UndistortImage(ones, camera).data;
}

using CameraKey = std::array<double, 15>;
CameraKey KeyOf(const PinholeCamera& c) {
  const Distortion& d = c.distortion;
  return {double(c.width), double(c.height), c.fx, c.fy, c.cx, c.cy, d.k1, d.k2, d.p1, d.p2, d.k3, d.k4, d.k5, d.k6,
          double(d.IsFisheye())};
}

// coverage: UndistortedCoverage of the photo's camera, empty without distortion.
TrainingPhoto LoadPhoto(const PosedImage& posed, const TrainingPhotoOptions& options,
                        const std::vector<float>& coverage) {
  const std::string path =
      options.images_dir.empty() ? posed.image_path : (fs::path(options.images_dir) / posed.name).string();
  Image image = ReadImage(path);
  if (image.width != posed.camera.width || image.height != posed.camera.height)
    throw std::invalid_argument("training photos: " + path + " is " + std::to_string(image.width) + "x" +
                                std::to_string(image.height) + " but its camera is " +
                                std::to_string(posed.camera.width) + "x" + std::to_string(posed.camera.height));
  if (image.channels == 1) {
    Image rgb(image.width, image.height, 3);
    for (std::size_t p = 0; p < image.data.size(); ++p)
      for (int c = 0; c < 3; ++c) rgb.data[3 * p + c] = image.data[p];
    image = std::move(rgb);
  }
  TrainingPhoto photo;
  photo.name = posed.name;
  photo.cam_from_world = posed.cam_from_world;
  if (!posed.camera.distortion.IsZero()) image = UndistortImage(image, posed.camera);
  PinholeCamera camera = posed.camera.WithoutDistortion();
  const int width = Scaled(camera.width, options.downscale), height = Scaled(camera.height, options.downscale);
  if (width != camera.width || height != camera.height) {
    image = ResizeImage(image, width, height);
    // c' = (c + 0.5) s - 0.5 per axis (the pixel-centre convention, camera.h).
    const double sx = double(width) / camera.width, sy = double(height) / camera.height;
    camera.fx *= sx;
    camera.fy *= sy;
    camera.cx = (camera.cx + 0.5) * sx - 0.5;
    camera.cy = (camera.cy + 0.5) * sy - 0.5;
    camera.width = width;
    camera.height = height;
  }
  photo.camera = camera;
  photo.rgb = std::move(image);
  // Full-size weights, before downscaling; pixels beyond the photo are
  // masked, not scored as black.
  std::vector<float> mask = coverage;
  if (!options.masks_dir.empty()) {
    const std::string mask_path = MaskPath(options.masks_dir, posed.name);
    Image user = ReadImage(mask_path);
    if (user.width != posed.camera.width || user.height != posed.camera.height)
      throw FormatError(mask_path, "size",
                        std::to_string(user.width) + "x" + std::to_string(user.height) + ", but the image is " +
                            std::to_string(posed.camera.width) + "x" + std::to_string(posed.camera.height));
    if (!posed.camera.distortion.IsZero()) user = UndistortImage(user, posed.camera);
    if (mask.empty()) mask.assign(std::size_t(user.width) * user.height, 1.0f);
    for (std::size_t p = 0; p < mask.size(); ++p) {
      float m = 0;  // a colour mask counts by its mean
      for (int c = 0; c < user.channels; ++c) m += user.data[p * user.channels + c];
      mask[p] *= std::clamp(m / user.channels, 0.0f, 1.0f);
    }
  }
  if (!mask.empty()) {
    Image full(posed.camera.width, posed.camera.height, 1);
    full.data = std::move(mask);
    if (full.width != width || full.height != height) full = ResizeImage(full, width, height);
    // A pixel partly outside the photo (or the mask) is left out whole.
    photo.mask.resize(full.data.size());
    for (std::size_t p = 0; p < photo.mask.size(); ++p) photo.mask[p] = full.data[p] >= 0.999f ? 1.0f : 0.0f;
    if (std::all_of(photo.mask.begin(), photo.mask.end(), [](float m) { return m == 1.0f; })) photo.mask.clear();
  }
  return photo;
}

}  // namespace

std::string TrainingPhotoOptions::Validate() const {
  if (!std::isfinite(downscale) || downscale < 1)
    return "downscale must be >= 1 and finite, got " + std::to_string(downscale);
  if (num_threads < 0) return "num_threads must be >= 0, got " + std::to_string(num_threads);
  if (!images_dir.empty() && !fs::is_directory(images_dir)) return "images folder " + images_dir + " does not exist";
  if (!masks_dir.empty() && !fs::is_directory(masks_dir)) return "masks folder " + masks_dir + " does not exist";
  return "";
}

std::vector<TrainingPhoto> LoadTrainingPhotos(const CameraSet& cameras, const std::vector<std::string>& names,
                                              const TrainingPhotoOptions& options) {
  if (std::string error = options.Validate(); !error.empty())
    throw std::invalid_argument("TrainingPhotoOptions: " + error);
  std::vector<const PosedImage*> posed;
  for (const std::string& name : names) posed.push_back(&FindImage(cameras, name));
  std::map<CameraKey, std::vector<float>> coverage;  // per distinct distorted camera
  std::vector<std::pair<const PinholeCamera*, std::vector<float>*>> to_fill;
  for (const PosedImage* image : posed) {
    if (image->camera.distortion.IsZero()) continue;
    auto [it, inserted] = coverage.emplace(KeyOf(image->camera), std::vector<float>{});
    if (inserted) to_fill.emplace_back(&image->camera, &it->second);
  }
  const std::vector<float> none;
  std::vector<TrainingPhoto> photos(names.size());
  std::vector<std::exception_ptr> errors(names.size());
  const auto load = [&] {
    tbb::parallel_for(std::size_t{0}, to_fill.size(),
                      [&](std::size_t i) { *to_fill[i].second = UndistortedCoverage(*to_fill[i].first); });
    tbb::parallel_for(std::size_t{0}, names.size(), [&](std::size_t i) {
      try {
        const PinholeCamera& camera = posed[i]->camera;
        photos[i] = LoadPhoto(*posed[i], options, camera.distortion.IsZero() ? none : coverage.at(KeyOf(camera)));
      } catch (...) {
        errors[i] = std::current_exception();
      }
    });
  };
  if (options.num_threads > 0) {
    tbb::task_arena arena(options.num_threads);
    arena.execute(load);
  } else {
    load();
  }
  for (const std::exception_ptr& error : errors)  // the first in name order, whichever thread failed first
    if (error) std::rethrow_exception(error);
  return photos;
}

}  // namespace ugs
