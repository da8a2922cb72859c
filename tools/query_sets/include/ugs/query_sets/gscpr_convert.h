// GS-CPR coarse pose files -> Q.json for the datasets they were made on
// (7-Scenes, 12-Scenes, Cambridge Landmarks). What `ugs-convert-gscpr-priors`
// runs; the intrinsics and naming rules are in docs/queries.md.
#pragma once

#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/queries.h"

namespace ugs {

enum class BenchmarkDataset { k7Scenes, k12Scenes, kCambridge };

// "7scenes", "12scenes", "cambridge" (case-insensitive; "7Scenes_pgt" too).
BenchmarkDataset ParseBenchmarkDataset(const std::string& name);
const char* BenchmarkDatasetName(BenchmarkDataset dataset);  // "7scenes", ...

// GS-CPR's per-scene 7-Scenes focal (method notes, section 6); equal to the
// f column of visloc's pgt/sfm files. std::invalid_argument on an unknown scene.
double SevenScenesFocal(const std::string& scene);

// The dataset's camera with focal f: 7-Scenes 640x480, 12-Scenes 1296x968,
// Cambridge 1920x1080; principal point at the image centre in the project's
// convention ((W - 1) / 2, (H - 1) / 2; GS-CPR's code uses W / 2, H / 2).
PinholeCamera BenchmarkCamera(BenchmarkDataset dataset, double focal);

// The image's path in the dataset's own layout: 7-Scenes "seq-03/frame-000000.color.png",
// 12-Scenes "data/frame-000000.color.jpg", Cambridge "seq2/frame00001.png"; and
// flattened as in ACE's / GS-CPR's rgb folders: "seq-03-frame-000000.color.png",
// "frame-000000.color.jpg", "seq2_frame00001.png". Either name style in.
std::string DatasetImageName(BenchmarkDataset dataset, const std::string& name);
std::string FlatImageName(BenchmarkDataset dataset, const std::string& name);

struct GscprConvertOptions {
  std::string coarse_path;  // the GS-CPR coarse pose file
  BenchmarkDataset dataset = BenchmarkDataset::k7Scenes;
  std::string scene;        // 7-Scenes: selects the focal
  std::string images_root;  // images are written as images_root / name (need not exist)
  bool flat_names = false;  // images_root / FlatImageName instead of DatasetImageName
  std::string ground_truth_path;  // optional: "name qw qx qy qz tx ty tz [f]" (visloc pgt)
  // Cambridge: ACE's per-image calibration folder (<flat name>.txt holding the
  // focal at 480 px height, scaled by 1080 / 480 = 2.25, as GS-CPR does).
  std::string calibration_dir;
  double focal = 0;    // > 0: this focal for every image, overriding the rules
  std::string source;  // PosePrior::source; required
  std::string Validate() const;
};

struct GscprConvertSummary {
  std::size_t priors = 0;
  std::size_t with_ground_truth = 0;
  std::size_t ground_truth_lines = 0;
  double focal_min = 0, focal_max = 0;
  std::string focal_rule;  // where the focal came from
};

// One query per prior line, named by DatasetImageName (the pgt's and the
// visloc benchmark's names). std::invalid_argument when the options are
// invalid or the focal cannot be determined (12-Scenes without --ground-truth
// or --focal, Cambridge without --calibration or --focal), naming the image;
// FormatError on malformed files.
QuerySet ConvertGscprPriors(const GscprConvertOptions& options, GscprConvertSummary* summary = nullptr);

}  // namespace ugs
