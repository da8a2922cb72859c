// Building a QuerySet for a posed image set: the poses become the ground
// truth and priors are drawn from a real error distribution (prior_errors.h).
// What `ugs-make-queries` runs (docs/queries.md).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ugs/query_sets/prior_errors.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/queries.h"

namespace ugs {

// The query views of a scene written by `ugs-map synth --out DIR`: scene.json's
// files.query.cameras (CAMERA.json files with the true cam_from_world) paired
// with files.query.images. Names are the image stems ("0007"). FormatError on
// a missing or malformed scene.json or camera file.
std::vector<PosedImage> ReadSynthSceneQueries(const std::string& scene_dir);

struct MakeQueriesOptions {
  int priors_per_query = 1;
  DrawOptions draw;  // translation scale, seed
  // PosePrior::source; empty: "drawn:<distribution label>".
  std::string source;
  std::string Validate() const;
};

struct MakeQueriesSummary {
  std::size_t queries = 0, priors = 0;
  // The errors the drawn priors actually have (after scaling).
  std::vector<PriorError> drawn_errors;
};

// One query per image: its camera, its pose as ground truth and
// priors_per_query priors drawn independently (query i, draw k: key (seed, i, k)).
QuerySet MakeQueriesWithDrawnPriors(const std::vector<PosedImage>& images, const PriorErrorDistribution& errors,
                                    const MakeQueriesOptions& options, MakeQueriesSummary* summary = nullptr);

}  // namespace ugs
