// Sets of posed cameras: NeRF / instant-ngp transforms.json and COLMAP models,
// and the project's single-camera CAMERA.json. Poses are cam_from_world with
// OpenCV axes and the project's pixel-centre convention (camera.h).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/pose.h"

namespace ugs {

struct PosedImage {
  std::string name;        // image file path as written in the source
  std::string image_path;  // resolved against the source's folder
  PinholeCamera camera;
  Rigid3d cam_from_world;
};

struct CameraSet {
  std::vector<PosedImage> images;
  // COLMAP points3D (empty for transforms.json).
  std::vector<Eigen::Vector3d> points3D_in_world;
  std::vector<Eigen::Vector3f> points3D_rgb;  // 0..1
};

// transforms.json: global or per-frame fl_x/fl_y (or camera_angle_x/_y), cx,
// cy, w, h, k1 k2 p1 p2 (k3); frames[].file_path, frames[].transform_matrix
// (camera-to-world, OpenGL axes). cx, cy are converted from the i + 0.5
// convention.
CameraSet ReadTransformsJson(const std::string& path);
void WriteTransformsJson(const std::string& path, const CameraSet& set);

// COLMAP sparse model folder with cameras/images/points3D as .txt or .bin
// (binary preferred when both exist). Camera models: SIMPLE_PINHOLE, PINHOLE,
// SIMPLE_RADIAL, RADIAL, OPENCV. cx, cy converted from the i + 0.5 convention.
CameraSet ReadColmapModel(const std::string& folder);
void WriteColmapModelText(const std::string& folder, const CameraSet& set);

// Reads a transforms.json file, an INRIA trainer's cameras.json
// (inria_cameras.h) or a COLMAP model folder, by what the path is; a folder
// may also hold a transforms.json or a cameras.json.
CameraSet ReadCameraSet(const std::string& path);

// CAMERA.json: {"width", "height", "fx", "fy", "cx", "cy",
//   optional "distortion": [k1, k2, p1, p2, k3] (or an object with those keys),
//   "cam_from_world": {"qvec": [w, x, y, z], "tvec": [x, y, z]}}
// cx, cy in the project's convention (pixel centre at integer coordinates).
struct CameraJson {
  PinholeCamera camera;
  Rigid3d cam_from_world;
};
CameraJson ReadCameraJson(const std::string& path);
void WriteCameraJson(const std::string& path, const CameraJson& camera);

}  // namespace ugs
