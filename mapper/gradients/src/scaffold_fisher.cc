#include "ugs/gradients/scaffold_fisher.h"

#include <tbb/task_arena.h>

#include <cstdio>
#include <memory>
#include <stdexcept>

#include "scaffold_fisher_view.h"
#include "scaffold_view_jacobian.h"
#include "ugs/render/internal/scaffold_decode.h"

namespace ugs {
namespace {

using gradients_internal::OutputChannels;

OutputChannels ChannelsOf(FisherOutput output) {
  OutputChannels channels;
  channels.rgb = output != FisherOutput::kDepth;
  channels.depth = output != FisherOutput::kRgb;
  return channels;
}

// The per-view state kept across views.
struct ViewState {
  render_internal::ScaffoldDecodeWorkspace decode;
  render_internal::ScaffoldViewActivations activations;
  GaussianCloud cloud;
  std::vector<uint32_t> elements;
  gradients_internal::ScaffoldViewInformation information;
};

double KeptFraction(const render_internal::ScaffoldViewActivations& act, int k) {
  const std::size_t neural = act.num_visible() * static_cast<std::size_t>(k);
  return neural == 0 ? 0.0 : static_cast<double>(act.kept_slots.size()) / static_cast<double>(neural);
}

ScaffoldFisherDiagonal Accumulate(const ScaffoldGsModel& model, const std::vector<PosedImage>& views,
                                  const ScaffoldFisherOptions& options,
                                  const std::function<void(int, int)>& progress) {
  ScaffoldFisherDiagonal fisher;
  fisher.num_anchors = model.num_anchors();
  fisher.n_offsets = model.config.n_offsets;
  fisher.feat_dim = model.config.feat_dim;
  fisher.offsets.assign(model.num_neural_gaussians() * 3, 0.0);
  fisher.features.assign(fisher.num_anchors * fisher.feat_dim, 0.0);
  // The views run inside the caller's arena: the passes inherit it.
  gradients_internal::ScaffoldInformationOptions information{ChannelsOf(options.output), options.render,
                                                             options.drop_feature_cross_terms};
  information.render.num_threads = 0;
  ScaffoldDecodeOptions decode = options.decode;
  decode.num_threads = 0;
  const gradients_internal::ScaffoldJacobianWeights weights = gradients_internal::MakeScaffoldJacobianWeights(model);
  const auto state = std::make_unique<ViewState>();
  double kept_fractions = 0;
  for (std::size_t v = 0; v < views.size(); ++v) {
    const PosedImage& view = views[v];
    render_internal::DecodeScaffoldView(model, view.camera, view.cam_from_world, decode, &state->decode,
                                        &state->activations, &state->cloud, &state->elements);
    kept_fractions += KeptFraction(state->activations, fisher.n_offsets);
    const gradients_internal::DecodedScaffoldView decoded{&model,        &state->activations, &state->cloud,
                                                          &state->elements, &view.camera,     &view.cam_from_world};
    state->information.Add(decoded, weights, information, fisher.offsets.data(), fisher.features.data());
    fisher.num_views = static_cast<int>(v + 1);
    fisher.mean_kept_fraction = kept_fractions / fisher.num_views;
    if (progress) progress(fisher.num_views, static_cast<int>(views.size()));
  }
  return fisher;
}

struct CloseFile {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, CloseFile>;

File OpenForWriting(const std::string& path) {
  File file(std::fopen(path.c_str(), "w"));
  if (!file) throw std::runtime_error("cannot open " + path + " for writing");
  return file;
}

void FinishWriting(const File& file, const std::string& path) {
  if (std::fflush(file.get()) != 0 || std::ferror(file.get())) throw std::runtime_error("cannot write " + path);
}

void CheckDiagonalShape(const ScaffoldFisherDiagonal& fisher) {
  const std::size_t k = static_cast<std::size_t>(fisher.n_offsets), f = static_cast<std::size_t>(fisher.feat_dim);
  if (fisher.offsets.size() != fisher.num_anchors * k * 3 || fisher.features.size() != fisher.num_anchors * f)
    throw std::invalid_argument("ScaffoldFisherDiagonal: offsets or features do not match num_anchors, n_offsets "
                                "and feat_dim");
}

}  // namespace

std::string ScaffoldFisherOptions::Validate() const {
  if (std::string error = ValidateFisherRenders(render, output); !error.empty()) return error;
  if (std::string error = decode.Validate(); !error.empty()) return "decode: " + error;
  return "";
}

ScaffoldFisherDiagonal AccumulateScaffoldFisher(const ScaffoldGsModel& model, const std::vector<PosedImage>& views,
                                                const ScaffoldFisherOptions& options,
                                                const std::function<void(int, int)>& progress) {
  if (std::string error = options.Validate(); !error.empty())
    throw std::invalid_argument("ScaffoldFisherOptions: " + error);
  if (std::string error = model.Validate(); !error.empty()) throw std::invalid_argument("ScaffoldGsModel: " + error);
  for (std::size_t v = 0; v < views.size(); ++v)
    if (std::string error = views[v].camera.Validate(); !error.empty())
      throw std::invalid_argument("view " + std::to_string(v) + " (" + views[v].name + "): camera: " + error);
  if (options.render.num_threads == 0) return Accumulate(model, views, options, progress);
  tbb::task_arena arena(options.render.num_threads);
  return arena.execute([&] { return Accumulate(model, views, options, progress); });
}

void WriteScaffoldFisherCsv(const std::string& offsets_path, const std::string& features_path,
                            const ScaffoldFisherDiagonal& fisher) {
  CheckDiagonalShape(fisher);
  const File offsets = OpenForWriting(offsets_path);
  std::fputs("anchor,offset,x,y,z\n", offsets.get());
  for (std::size_t a = 0; a < fisher.num_anchors; ++a)
    for (int j = 0; j < fisher.n_offsets; ++j) {
      const double* v = &fisher.offsets[(a * fisher.n_offsets + j) * 3];
      std::fprintf(offsets.get(), "%zu,%d,%.9g,%.9g,%.9g\n", a, j, v[0], v[1], v[2]);
    }
  FinishWriting(offsets, offsets_path);

  const File features = OpenForWriting(features_path);
  std::fputs("anchor", features.get());
  for (int i = 0; i < fisher.feat_dim; ++i) std::fprintf(features.get(), ",f_%d", i);
  std::fputc('\n', features.get());
  for (std::size_t a = 0; a < fisher.num_anchors; ++a) {
    std::fprintf(features.get(), "%zu", a);
    for (int i = 0; i < fisher.feat_dim; ++i) std::fprintf(features.get(), ",%.9g", fisher.features[a * fisher.feat_dim + i]);
    std::fputc('\n', features.get());
  }
  FinishWriting(features, features_path);
}

}  // namespace ugs
