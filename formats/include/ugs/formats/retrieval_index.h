// The retrieval index a map file carries (docs/retrieval.md): one global
// descriptor per training view, with the view's pose and intrinsics, and the
// visual vocabulary the descriptors were aggregated over. It lets the
// runtime find the map's views nearest a query photo when there is no pose
// prior. Plain data: building and querying it is ugs/retrieval/.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/pose.h"

namespace ugs {

// The descriptor recipe this build computes (ugs/retrieval/vlad.h): VLAD of
// RootSIFT over the vocabulary, intra-normalised and L2-normalised. A file
// naming another recipe is refused rather than compared with the wrong code.
inline constexpr char kVladRootSiftRecipe[] = "vlad-rootsift-1";

struct RetrievalView {
  std::string name;          // the training image's name (as in the camera set)
  PinholeCamera camera;      // undistorted, at the view's full size
  Rigid3d cam_from_world;
};

struct RetrievalIndex {
  std::string recipe;        // kVladRootSiftRecipe
  std::string source;        // "photos" (the training photos) or "renders" (of the map at their poses)
  int working_width = 0;     // images are resized to this width before their features
  int num_words = 0;         // K
  int feature_dim = 0;       // D (128 for RootSIFT)
  std::vector<float> vocabulary;   // K x D, row-major: the visual words
  std::vector<RetrievalView> views;
  std::vector<float> descriptors;  // views x (K * D), row-major, each of norm 1 (0: no features)

  bool empty() const { return views.empty(); }
  std::size_t descriptor_dim() const { return std::size_t(num_words) * feature_dim; }
  // Bytes of the arrays as the map file stores them, before compression:
  // descriptors as half floats, the vocabulary as float, per view its pose,
  // intrinsics, size and index (docs/map-format.md).
  std::size_t stored_bytes() const {
    return 2 * descriptors.size() + 4 * vocabulary.size() + views.size() * (7 * 8 + 4 * 8 + 2 * 4 + 4);
  }
  // Empty when consistent (sizes, finite values, valid cameras, unit
  // descriptors); otherwise a sentence naming the field and value.
  std::string Validate() const;
};

}  // namespace ugs
