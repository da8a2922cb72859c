// Posed photos as a trainer needs them: read (JPEG/PNG, 8 or 16 bit),
// undistorted with their camera's distortion (the camera becomes the same
// pinhole without it, principal point kept), downscaled with area filtering,
// with optional masks; and the train/test split.
#pragma once

#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/split.h"
#include "ugs/formats/image.h"
#include "ugs/formats/pose.h"

namespace ugs {

struct TrainingPhoto {
  std::string name;  // the image path as written in the camera file
  Image rgb;         // 3 channels, [0, 1], undistorted and downscaled
  // Empty (every pixel counts), or width * height weights, 1 = use, 0 =
  // ignore: the user's mask (black = ignore) and, for a distorted camera, the
  // pixels the undistorted camera sees beyond the photo. A pixel partly
  // ignored after downscaling is ignored.
  std::vector<float> mask;
  PinholeCamera camera;  // of rgb: no distortion
  Rigid3d cam_from_world;
};

struct TrainingPhotoOptions {
  // Image paths of the camera file resolve against this folder (empty: the
  // camera file's own resolution, PosedImage::image_path).
  std::string images_dir;
  // Width and height divided by this (rounded), area-filtered.
  double downscale = 1;
  // Optional: a mask per photo, DIR/<image path>.png or DIR/<image path with
  // its extension replaced by .png>, or DIR/<file name>.png, or DIR/<image
  // path> itself; black = ignore.
  // A photo without a mask file is an error (a silent full mask would hide a
  // typo in the folder).
  std::string masks_dir;
  int num_threads = 0;  // 0: TBB's default

  std::string Validate() const;
};

// The photos named (in the given order) from the camera set. Throws
// FormatError naming the file for an unreadable image or mask, and
// std::invalid_argument naming the image for a name not in the set or an
// image whose size is not its camera's.
std::vector<TrainingPhoto> LoadTrainingPhotos(const CameraSet& cameras, const std::vector<std::string>& names,
                                              const TrainingPhotoOptions& options);

}  // namespace ugs
