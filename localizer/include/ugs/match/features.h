// Local features of one image: keypoints and descriptors, for the 2D-2D
// matching of a query photo against renders of the map (docs/matching.md).
// OpenCV detects them; it stays inside the .cc files so that the runtime API
// remains light.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "ugs/formats/image.h"

namespace ugs {

enum class FeatureType {
  kRootSift,  // SIFT, descriptor L1-normalised then square-rooted (Arandjelovic 2012)
  kSift,      // SIFT, descriptor L2-normalised
  kOrb,       // ORB, 256-bit binary
  kAkaze,     // AKAZE with the full MLDB descriptor, 486-bit binary
};

// "rootsift", "sift", "orb", "akaze" (case-sensitive). Throws
// std::invalid_argument naming the value and the accepted names.
FeatureType ParseFeatureType(const std::string& name);
const char* FeatureTypeName(FeatureType type);
// ORB and AKAZE: compared by Hamming distance; SIFT kinds: by L2 distance.
bool IsBinaryFeature(FeatureType type);

struct FeatureOptions {
  FeatureType type = FeatureType::kRootSift;
  // At most this many features, the strongest responses. 0: by image size,
  // DefaultMaxFeatures(type, width, height) (chosen by measurement,
  // docs/matching.md).
  int max_features = 0;

  // SIFT / RootSIFT. OpenCV's contrast threshold (its default is 0.04; renders
  // are smooth, and 0.02 keeps about twice the features at the same cost).
  double sift_contrast_threshold = 0.02;
  double sift_edge_threshold = 10;
  int sift_octave_layers = 3;
  // OpenCV's SIFT doubles the image before building its scale space, which
  // costs four times the work. Images wider than this are detected without
  // the doubled octave (OpenCV 4.6 has no switch: the keypoints are detected
  // on the half-size image, whose doubled octave is a native-size one, and
  // the descriptors computed on the full image). 640 keeps it at the
  // localizer's 512 px working size (any aspect ratio): on real photos
  // against imperfect maps its finer keypoints are what the pose's accuracy
  // rests on (snowmiku: -25 to -50 % rotation error; docs/matching.md); 0
  // never doubles.
  int sift_upsample_max_width = 640;

  // ORB.
  int orb_fast_threshold = 20;
  int orb_levels = 4;  // OpenCV: 8; fewer are more precise (docs/matching.md)
  double orb_scale_factor = 1.2;
  int orb_patch_size = 31;  // also the border left out (OpenCV's edgeThreshold)

  // AKAZE.
  double akaze_threshold = 0.001;
  int akaze_octaves = 4;

  // Empty when valid; otherwise a sentence naming the field and value.
  std::string Validate() const;
};

// The feature budget used when FeatureOptions::max_features is 0: from
// 256 x 192 up, 2000 for SIFT kinds and AKAZE and 4000 for ORB; in proportion
// to the area below (at least 500). Measured in docs/matching.md.
int DefaultMaxFeatures(FeatureType type, int width, int height);

struct Features {
  FeatureType type = FeatureType::kRootSift;
  int image_width = 0, image_height = 0;
  // Pixel coordinates in the project's convention (OpenCV's: pixel (i, j)
  // centred at (i, j)); OpenCV's half-pixel-scaled SIFT offset is removed.
  std::vector<Eigen::Vector2f> keypoints;
  // Floats per descriptor (SIFT kinds: 128), or bytes per descriptor for
  // binary types (ORB 32, AKAZE 61).
  int descriptor_dim = 0;
  std::vector<float> float_descriptors;     // size() x descriptor_dim, row-major
  std::vector<uint8_t> binary_descriptors;  // size() x descriptor_dim, row-major

  std::size_t size() const { return keypoints.size(); }
};

// Detects features in an image with 1 or 3 channels (float, [0, 1], RGB),
// converted once to 8-bit grey (BT.601 weights). Images smaller than 16
// pixels on a side give no features. Features are ordered by response
// (strongest first; ties by position), independent of OpenCV's threading.
// Throws std::invalid_argument on invalid options or a malformed image.
Features DetectFeatures(const Image& image, const FeatureOptions& options);

}  // namespace ugs
