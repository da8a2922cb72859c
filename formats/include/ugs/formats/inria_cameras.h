// The INRIA gaussian-splatting trainer's cameras.json, written beside its
// output (utils/camera_utils.py, camera_to_JSON): a JSON array with one object
// per training camera,
//   {"id": 0, "img_name": "DSC_0001", "width": 1920, "height": 1080,
//    "position": [x, y, z],                    the camera centre in the world
//    "rotation": [[..], [..], [..]],           world_from_cam rotation, rows
//    "fx": 1150.3, "fy": 1150.3}
// The rotation's columns are the camera's axes in the world, OpenCV/COLMAP
// axes (x right, y down, z forward). The file has no principal point: the
// trainer's projection is centred, so cx = width / 2 - 0.5, cy = height / 2 -
// 0.5 in the project's pixel-centre convention (camera.h). No distortion.
#pragma once

#include <string>

#include "ugs/formats/camera_set.h"

namespace ugs {

// How far the rotation may be from orthonormal (max |R^T R - I| entry) and its
// determinant from +1: the trainer writes float64 from a float32 rotation.
inline constexpr double kInriaRotationTolerance = 1e-4;

// Reads cameras.json. Each PosedImage's name is img_name (unique in the file;
// the trainer writes the image's file name without its extension), and its
// image_path is empty: the file names no image files, so nothing can be
// resolved (the images sit in the training scene's folder, not beside the
// output). cam_from_world comes from position and rotation (the nearest
// rotation to the one written). Every malformed entry is a FormatError naming
// the file, the field ("[3].rotation") and the value; an empty array is one
// too. NaN and Infinity, which Python's json writes for non-finite floats and
// which are not JSON, are read so that the error names their field.
CameraSet ReadInriaCamerasJson(const std::string& path);

}  // namespace ugs
