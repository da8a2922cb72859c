#include "ugs/retrieval/retrieval.h"

#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <algorithm>
#include <exception>
#include <numeric>
#include <stdexcept>

namespace ugs {

RetrievalIndex BuildRetrievalIndex(const std::vector<IndexedView>& views,
                                   const std::function<Image(std::size_t)>& image, const std::string& source,
                                   const VladOptions& options) {
  if (std::string e = options.Validate(); !e.empty()) throw std::invalid_argument("VladOptions: " + e);
  if (views.empty()) throw std::invalid_argument("BuildRetrievalIndex: no views to index");
  RetrievalIndex index;
  index.recipe = kVladRootSiftRecipe;
  index.source = source;
  index.working_width = options.working_width;
  index.num_words = options.num_words;
  index.views.reserve(views.size());
  for (const IndexedView& view : views) {
    if (std::string e = view.camera.Validate(); !e.empty()) {
      throw std::invalid_argument("BuildRetrievalIndex: view " + view.name + ": " + e);
    }
    index.views.push_back({view.name, view.camera.WithoutDistortion(), view.cam_from_world});
  }
  // Each view's features in its own slot, and each failure too: the order
  // of the work reaches neither the result nor which error is reported (the
  // first view's, as a sequential loop would).
  std::vector<Features> features(views.size());
  std::vector<std::exception_ptr> errors(views.size());
  tbb::parallel_for(std::size_t{0}, views.size(), [&](std::size_t i) {
    try {
      features[i] = RetrievalFeatures(image(i), views[i].camera, options);
    } catch (...) {
      errors[i] = std::current_exception();
    }
  });
  for (const std::exception_ptr& error : errors) {
    if (error) std::rethrow_exception(error);
  }
  index.vocabulary = TrainVladVocabulary(features, options);
  index.feature_dim = static_cast<int>(index.vocabulary.size() / index.num_words);
  index.descriptors.resize(views.size() * index.descriptor_dim());
  tbb::parallel_for(std::size_t{0}, views.size(), [&](std::size_t i) {
    const std::vector<float> d = VladDescriptor(features[i], index.vocabulary, index.num_words, index.feature_dim);
    std::copy(d.begin(), d.end(), index.descriptors.begin() + i * index.descriptor_dim());
  });
  if (std::string e = index.Validate(); !e.empty()) throw std::logic_error("BuildRetrievalIndex built an invalid index: " + e);
  return index;
}

VladOptions QueryVladOptions(const RetrievalIndex& index) {
  VladOptions options;
  options.working_width = index.working_width;
  options.num_words = index.num_words;
  return options;
}

std::vector<float> QueryDescriptor(const RetrievalIndex& index, const Image& image, const PinholeCamera& camera) {
  const Features features = RetrievalFeatures(image, camera, QueryVladOptions(index));
  return VladDescriptor(features, index.vocabulary, index.num_words, index.feature_dim);
}

std::vector<RetrievedView> Retrieve(const RetrievalIndex& index, const std::vector<float>& query_descriptor,
                                    int top_k) {
  if (top_k < 1) throw std::invalid_argument("Retrieve: top_k " + std::to_string(top_k) + " is below 1");
  if (query_descriptor.size() != index.descriptor_dim()) {
    throw std::invalid_argument("Retrieve: a query descriptor of " + std::to_string(query_descriptor.size()) +
                                " values against an index of " + std::to_string(index.descriptor_dim()));
  }
  // Brute force: a few thousand views of 4096 floats is a few milliseconds,
  // below what an approximate index (FAISS) would save (docs/retrieval.md).
  using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Eigen::Map<const RowMatrix> descriptors(index.descriptors.data(), index.views.size(), index.descriptor_dim());
  const Eigen::Map<const Eigen::VectorXf> query(query_descriptor.data(), query_descriptor.size());
  const Eigen::VectorXf similarity = descriptors * query;
  std::vector<RetrievedView> ranked(index.views.size());
  for (std::size_t v = 0; v < ranked.size(); ++v) ranked[v] = {static_cast<int>(v), similarity[v]};
  const std::size_t k = std::min<std::size_t>(top_k, ranked.size());
  std::partial_sort(ranked.begin(), ranked.begin() + k, ranked.end(), [](const RetrievedView& a, const RetrievedView& b) {
    return a.similarity != b.similarity ? a.similarity > b.similarity : a.view < b.view;
  });
  ranked.resize(k);
  return ranked;
}

}  // namespace ugs
