// Which photos of a camera set train a map and which are held out: the
// split.json layout of ../shared/data/fox ({"train": [...], "test": [...]}
// of image paths as written in the camera file), or every k-th image.
// Shared by the trainer, the bake and the query tools.
#pragma once

#include <string>
#include <vector>

#include "ugs/formats/camera_set.h"

namespace ugs {

struct TrainTestSplit {
  std::vector<std::string> train, test;  // image paths as written in the camera file
};

// split.json: {"train": [...], "test": [...]} of image paths as written in
// the camera file. Throws FormatError naming the file and the field or the
// path that is not in the camera set, or listed twice, or in both lists.
TrainTestSplit ReadSplitJson(const std::string& path, const CameraSet& cameras);

// Every k-th image by name order held out (k >= 2; the first held-out image is
// the k-th); k = 0: all images train, none held out.
TrainTestSplit SplitEveryKth(const CameraSet& cameras, int k);

// The images named, in the given order. Throws std::invalid_argument naming
// a name that is not in the set.
CameraSet SubsetOf(const CameraSet& cameras, const std::vector<std::string>& names);

}  // namespace ugs
