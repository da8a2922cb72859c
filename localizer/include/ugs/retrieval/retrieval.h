// Image retrieval over a map's views: build the index (ugs-map, at bake and
// training) and find the views nearest a query photo (ugs-loc, when a query
// has no pose prior or its prior finds no evidence). docs/retrieval.md.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/image.h"
#include "ugs/formats/pose.h"
#include "ugs/formats/retrieval_index.h"
#include "ugs/retrieval/vlad.h"

namespace ugs {

// A view to index: its name, the camera its image was taken with
// (distortion allowed) and its pose.
struct IndexedView {
  std::string name;
  PinholeCamera camera;
  Rigid3d cam_from_world;
};

// The index of views; image(i) gives view i's image (a photo, or a render of
// the map at its pose) as its camera took it. Images are requested one view
// at a time per thread, so a large photo set is never all in memory.
// source: "photos" or "renders". Same options and images, same index, on any
// thread count. Throws std::invalid_argument (options, no views, fewer
// features than words) or what image() throws for the first view it fails on.
RetrievalIndex BuildRetrievalIndex(const std::vector<IndexedView>& views,
                                   const std::function<Image(std::size_t)>& image, const std::string& source,
                                   const VladOptions& options);

// The options an index was built with, for its query side (the working width
// and, from the defaults, the feature budget).
VladOptions QueryVladOptions(const RetrievalIndex& index);

// The query's descriptor, computed as the index's views' were (camera: the
// one that took image, distortion allowed).
std::vector<float> QueryDescriptor(const RetrievalIndex& index, const Image& image, const PinholeCamera& camera);

struct RetrievedView {
  int view = -1;          // into index.views
  double similarity = 0;  // cosine of the descriptors, in [-1, 1]
};

// The top_k views by similarity, highest first (ties: lower index first).
// Throws std::invalid_argument for a descriptor of the wrong size or top_k < 1.
std::vector<RetrievedView> Retrieve(const RetrievalIndex& index, const std::vector<float>& query_descriptor,
                                    int top_k);

}  // namespace ugs
