// The prior files of the shared data folder (priors/ in ../shared/data) and
// how each estimator x dataset x scene is turned into an error distribution
// (docs/queries.md):
//   gscpr_coarse_poses/<estimator>/<dataset>/poses_<...>_<scene>_.txt
//   visloc_pgt/pgt/sfm/{7scenes,12scenes}/<scene>_test.txt
// 7-Scenes and 12-Scenes: errors against pgt/sfm (the frame the priors are in).
// Cambridge has no ground truth here: an estimator with its own error columns
// (ACE, GLACE) gives magnitudes only; one without (DFNet) is measured, image by
// image, against whichever of GLACE's and ACE's poses reports the smaller own
// error (a median of about 10 cm: reference_note says how much).
#pragma once

#include <string>
#include <vector>

#include "ugs/query_sets/prior_errors.h"

namespace ugs {


// Every coarse pose file under priors_dir, sorted by estimator, dataset,
// scene. Empty when the folder is absent.
std::vector<PriorSource> ListPriorSources(const std::string& priors_dir);

// "7scenes", "7Scenes_pgt", "12scenes", "cambridge", ... (case-insensitive)
// -> the folder name; std::invalid_argument naming the valid ones.
std::string CanonicalPriorDataset(const std::string& name);

// spec = "ESTIMATOR/DATASET[/SCENE]"; without a scene, the errors of every
// scene of the dataset together. std::invalid_argument when nothing matches
// (naming what is available), FormatError on a malformed file.
PriorErrorDistribution LoadPriorErrorDistribution(const std::string& priors_dir, const std::string& spec);

// The errors of one file, against its reference (see the file comment).
PriorErrorDistribution LoadPriorErrors(const std::string& priors_dir, const PriorSource& source);

}  // namespace ugs
