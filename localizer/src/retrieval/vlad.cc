#include "ugs/retrieval/vlad.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <stdexcept>

namespace ugs {
namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// cv::kmeans draws from the calling thread's cv::theRNG(): seeded here and
// put back after, so the vocabulary depends on the seed alone and no other
// OpenCV user on this thread sees its state changed.
class SeededOpenCvRng {
 public:
  explicit SeededOpenCvRng(std::uint64_t seed) : saved_(cv::theRNG()) { cv::theRNG() = cv::RNG(seed); }
  ~SeededOpenCvRng() { cv::theRNG() = saved_; }
  SeededOpenCvRng(const SeededOpenCvRng&) = delete;
  SeededOpenCvRng& operator=(const SeededOpenCvRng&) = delete;

 private:
  cv::RNG saved_;
};

}  // namespace

std::string VladOptions::Validate() const {
  if (num_words < 1 || num_words > 1024) return "num_words " + std::to_string(num_words) + " is outside 1..1024";
  if (working_width < 16 || working_width > 8192) {
    return "working_width " + std::to_string(working_width) + " is outside 16..8192";
  }
  if (max_features < 0) return "max_features " + std::to_string(max_features) + " is negative (0: by image size)";
  if (kmeans_iterations < 1) return "kmeans_iterations " + std::to_string(kmeans_iterations) + " is below 1";
  if (max_training_descriptors < num_words) {
    return "max_training_descriptors " + std::to_string(max_training_descriptors) + " is below num_words " +
           std::to_string(num_words);
  }
  return "";
}

Features RetrievalFeatures(const Image& image, const PinholeCamera& camera, const VladOptions& options) {
  if (image.width != camera.width || image.height != camera.height) {
    throw std::invalid_argument("RetrievalFeatures: a " + std::to_string(image.width) + "x" +
                                std::to_string(image.height) + " image from a " + std::to_string(camera.width) + "x" +
                                std::to_string(camera.height) + " camera");
  }
  FeatureOptions features;
  features.type = FeatureType::kRootSift;
  features.max_features = options.max_features;
  features.sift_upsample_max_width = 0;
  const PinholeCamera working = camera.Scaled(options.working_width);
  Image resized = image.width == working.width ? image : ResizeImage(image, working.width, working.height);
  if (!working.distortion.IsZero()) resized = UndistortImage(resized, working);
  return DetectFeatures(resized, features);
}

std::vector<float> TrainVladVocabulary(const std::vector<Features>& views, const VladOptions& options) {
  if (std::string e = options.Validate(); !e.empty()) throw std::invalid_argument("VladOptions: " + e);
  std::size_t total = 0;
  int dim = 0;
  for (const Features& f : views) {
    if (f.size() == 0) continue;
    if (IsBinaryFeature(f.type)) throw std::invalid_argument("TrainVladVocabulary: binary features cannot be averaged");
    if (dim != 0 && f.descriptor_dim != dim) throw std::invalid_argument("TrainVladVocabulary: mixed descriptor sizes");
    dim = f.descriptor_dim;
    total += f.size();
  }
  if (total < static_cast<std::size_t>(options.num_words)) {
    throw std::invalid_argument("TrainVladVocabulary: the views gave " + std::to_string(total) +
                                " features, fewer than num_words " + std::to_string(options.num_words));
  }
  // An even subsample (every step-th descriptor, in view order) keeps every
  // view represented; deterministic, unlike a random draw over threads.
  const std::size_t keep = std::min<std::size_t>(total, options.max_training_descriptors);
  cv::Mat data(static_cast<int>(keep), dim, CV_32F);
  std::size_t global = 0, row = 0;
  for (const Features& f : views) {
    for (std::size_t i = 0; i < f.size(); ++i, ++global) {
      if (row < keep && global * keep / total == row) {
        std::copy_n(f.float_descriptors.data() + i * dim, dim, data.ptr<float>(static_cast<int>(row)));
        ++row;
      }
    }
  }
  cv::Mat labels, centres;
  {
    SeededOpenCvRng rng(options.seed);
    cv::kmeans(data, options.num_words, labels,
               cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, options.kmeans_iterations, 1e-5),
               /*attempts=*/1, cv::KMEANS_PP_CENTERS, centres);
  }
  std::vector<float> vocabulary(std::size_t(options.num_words) * dim);
  for (int k = 0; k < options.num_words; ++k) std::copy_n(centres.ptr<float>(k), dim, vocabulary.data() + std::size_t(k) * dim);
  return vocabulary;
}

std::vector<float> VladDescriptor(const Features& features, const std::vector<float>& vocabulary, int num_words,
                                  int dim) {
  if (num_words < 1 || dim < 1 || vocabulary.size() != std::size_t(num_words) * dim) {
    throw std::invalid_argument("VladDescriptor: a vocabulary of " + std::to_string(vocabulary.size()) +
                                " values is not " + std::to_string(num_words) + " words of " + std::to_string(dim));
  }
  std::vector<float> vlad(std::size_t(num_words) * dim, 0.f);
  if (features.size() == 0) return vlad;
  if (IsBinaryFeature(features.type) || features.descriptor_dim != dim) {
    throw std::invalid_argument("VladDescriptor: features of " + std::to_string(features.descriptor_dim) +
                                "-value descriptors against a vocabulary of " + std::to_string(dim));
  }
  const Eigen::Map<const RowMatrix> x(features.float_descriptors.data(), features.size(), dim);
  const Eigen::Map<const RowMatrix> words(vocabulary.data(), num_words, dim);
  // Nearest word of each descriptor: argmin |c|^2 - 2 x.c (|x|^2 is common).
  const Eigen::VectorXf word_norms = words.rowwise().squaredNorm();
  const RowMatrix scores = (x * words.transpose()).rowwise() - 0.5f * word_norms.transpose();
  Eigen::Map<RowMatrix> v(vlad.data(), num_words, dim);
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    Eigen::Index k = 0;
    scores.row(i).maxCoeff(&k);
    v.row(k) += x.row(i) - words.row(k);
  }
  for (int k = 0; k < num_words; ++k) {
    const float norm = v.row(k).norm();
    if (norm > 0) v.row(k) /= norm;
  }
  const float norm = v.norm();
  if (norm > 0) v /= norm;
  return vlad;
}

}  // namespace ugs
