// The retrieval index a map file carries (ugs/formats/retrieval_index.h),
// built from the map's training views at `ugs-map bake` (docs/retrieval.md):
// from the training photos where they are on disk, otherwise from renders of
// the map at the training poses.
#pragma once

#include <string>
#include <vector>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/retrieval_index.h"
#include "ugs/formats/splat_model.h"
#include "ugs/retrieval/vlad.h"

namespace ugs {

struct RetrievalBakeOptions {
  // auto: the photos when every view's image file exists, else renders;
  // photos (an unreadable photo is an error); renders; none (no index).
  std::string source = "auto";
  VladOptions vlad;

  // Empty when valid; otherwise a sentence naming the option and value.
  std::string Validate() const;
};

// "photos" or "renders": what options.source picks for these views.
std::string RetrievalSourceFor(const std::vector<PosedImage>& views, const RetrievalBakeOptions& options);

// The index of the views (source "none" gives an empty index). Renders are
// of model at each view's pose, at the working width, without distortion.
// Throws std::invalid_argument (options, no views, too few features),
// FormatError (an unreadable photo).
RetrievalIndex BuildMapRetrievalIndex(const SplatModel& model, const std::vector<PosedImage>& views,
                                      const RetrievalBakeOptions& options);

}  // namespace ugs
