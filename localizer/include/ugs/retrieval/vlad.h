// Global image descriptors for retrieval without learned weights: VLAD
// (Jegou et al. 2010) of RootSIFT, intra-normalised (Arandjelovic and
// Zisserman 2013), over a visual vocabulary learned by k-means from the
// map's own views. The recipe is kVladRootSiftRecipe
// (ugs/formats/retrieval_index.h); docs/retrieval.md says why this one.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ugs/formats/image.h"
#include "ugs/match/features.h"

namespace ugs {

struct VladOptions {
  // Visual words K; a descriptor has K x 128 values.
  int num_words = 16;
  // Images are resized to this width (keeping the aspect) before their
  // features: retrieval needs the layout of a view, not its fine detail, and
  // a fixed width makes photos and renders of any size comparable.
  int working_width = 320;
  // Features per image; 0: DefaultMaxFeatures at the working size.
  int max_features = 0;
  // k-means (OpenCV's, k-means++ seeding): iterations, and the most
  // descriptors it sees (an even subsample of all the views' features).
  int kmeans_iterations = 30;
  int max_training_descriptors = 100000;
  std::uint64_t seed = 1;

  // Empty when valid; otherwise a sentence naming the field and value.
  std::string Validate() const;
};

// The features a VLAD descriptor aggregates: RootSIFT on the image (taken by
// camera, distortion allowed) resized to working_width and then undistorted
// at that size (undistorting a full-size photo first would cost more than the
// features). Throws std::invalid_argument when the image's size is not the
// camera's.
Features RetrievalFeatures(const Image& image, const PinholeCamera& camera, const VladOptions& options);

// K x D words (row-major) by k-means over the descriptors of every view's
// features. Same seed, same vocabulary, on any thread count. Throws
// std::invalid_argument on invalid options or fewer descriptors than words.
std::vector<float> TrainVladVocabulary(const std::vector<Features>& views, const VladOptions& options);

// The VLAD of features over vocabulary (num_words x dim, row-major): per
// word the sum of the residuals of the descriptors nearest it, each word's
// block L2-normalised (intra-normalisation: a burst of similar features,
// e.g. a repeated texture, cannot dominate), then the whole vector. All
// zeros for an image without features. Throws std::invalid_argument when the
// features' descriptor size is not dim.
std::vector<float> VladDescriptor(const Features& features, const std::vector<float>& vocabulary, int num_words,
                                  int dim);

}  // namespace ugs
