// The Scaffold-GS decoder (scaffold-gs.md section 3): prefilter, then the
// MLPs over fixed chunks of visible anchors with Eigen GEMMs (one column per
// anchor), then the kept neural Gaussians per chunk into staging, then one
// ordered copy into the cloud.
#include "ugs/render/scaffold_decoder.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "scaffold_prefilter.h"
#include "ugs/render/internal/scaffold_decode.h"
#include "ugs/render/projection.h"

namespace ugs {

std::string ScaffoldDecodeOptions::Validate() const {
  if (!(near_plane > 0.0) || !std::isfinite(near_plane))
    return "near_plane must be positive and finite, got " + std::to_string(near_plane);
  if (appearance_index < -1)
    return "appearance_index must be -1 (the mean embedding) or a row index, got " + std::to_string(appearance_index);
  if (num_threads < 0) return "num_threads must be >= 0, got " + std::to_string(num_threads);
  return "";
}

namespace render_internal {
namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

using RowMajorMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using WeightMap = Eigen::Map<const RowMajorMatrix>;
using ColumnsMap = Eigen::Map<Eigen::MatrixXf>;
using BiasMap = Eigen::Map<const Eigen::VectorXf>;

void Require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

void CheckLayerShape(const std::string& name, const LinearLayer& layer, int in, int out) {
  Require(layer.in == in && layer.out == out && layer.weight.size() == std::size_t(in) * out &&
              layer.bias.size() == std::size_t(out),
          "ScaffoldGsModel: " + name + " is " + std::to_string(layer.out) + "x" + std::to_string(layer.in) +
              " with " + std::to_string(layer.weight.size()) + " weights and " + std::to_string(layer.bias.size()) +
              " biases; the config needs " + std::to_string(out) + "x" + std::to_string(in) + ".");
}

void CheckMlpShape(const std::string& name, const TwoLayerMlp& mlp, int in, int hidden, int out) {
  CheckLayerShape(name + ".0 (hidden)", mlp.hidden, in, hidden);
  CheckLayerShape(name + ".2 (output)", mlp.output, hidden, out);
}

void CheckArraySize(const std::string& name, std::size_t size, std::size_t expected) {
  Require(size == expected, "ScaffoldGsModel: " + name + " holds " + std::to_string(size) + " values, expected " +
                                std::to_string(expected) + " for its anchor count and config.");
}

void CheckModelShapes(const ScaffoldGsModel& model) {
  const ScaffoldGsConfig& config = model.config;
  if (std::string error = config.Validate(); !error.empty())
    throw std::invalid_argument("ScaffoldGsModel: config: " + error);
  Require(model.anchors.size() % 3 == 0, "ScaffoldGsModel: anchors holds " + std::to_string(model.anchors.size()) +
                                             " values, not a multiple of 3.");
  const std::size_t n = model.num_anchors(), k = config.n_offsets, f = config.feat_dim;
  Require(n * k < std::numeric_limits<uint32_t>::max(),
          "ScaffoldGsModel: anchors x n_offsets must stay below 2^32 (element indices are 32-bit).");
  CheckArraySize("offsets", model.offsets.size(), 3 * n * k);
  CheckArraySize("features", model.features.size(), n * f);
  CheckArraySize("scalings", model.scalings.size(), 6 * n);
  CheckArraySize("rotations", model.rotations.size(), 4 * n);
  const int fd = config.feat_dim, kd = config.n_offsets;
  CheckMlpShape("opacity_mlp", model.opacity_mlp, config.opacity_input_dim(), fd, kd);
  CheckMlpShape("cov_mlp", model.cov_mlp, config.cov_input_dim(), fd, 7 * kd);
  CheckMlpShape("color_mlp", model.color_mlp, config.color_input_dim(), fd, 3 * kd);
  if (config.use_feat_bank) CheckMlpShape("feature_bank_mlp", model.feature_bank_mlp, 4, fd, 3);
  if (config.appearance_dim > 0) {
    Require(model.num_appearance_embeddings >= 1,
            "ScaffoldGsModel: appearance_embedding has no rows but appearance_dim is " +
                std::to_string(config.appearance_dim) + ".");
    CheckArraySize("appearance_embedding", model.appearance_embedding.size(),
                   std::size_t(model.num_appearance_embeddings) * config.appearance_dim);
  }
}

// The view-constant inputs of one decode.
struct DecodeContext {
  const ScaffoldGsModel* model;
  const uint32_t* visible;
  const ScaffoldFirstLayer* first;
  float centre[3];
  int feat_dim, n_offsets;
};

// Where one chunk's matrices live: the activations' slices, or thread-local
// scratch when they are not kept.
struct ChunkTargets {
  float* input;
  float* bank_pre;
  float* bank_hidden;
  float* bank_logits;
  float* bank_weights;
  float* hidden_pre;
  float* hidden;
  float* opacity;
  float* cov;
  float* color;
};

// One chunk's kept neural Gaussians, as the cloud stores them. The arrays
// hold room for every slot of a chunk (written by index: no reallocation or
// per-element bookkeeping); `count` are valid.
struct ChunkStaging {
  std::size_t count = 0;
  std::vector<float> means, log_scales, rotations, opacity_logits, sh;
  std::vector<float> base_log_scales;  // scaling[3:6] of each one's anchor
  std::vector<uint32_t> slots;         // v * k + j

  void Reserve(std::size_t slots_per_chunk) {
    if (slots.size() >= slots_per_chunk) return;
    means.resize(3 * slots_per_chunk);
    log_scales.resize(3 * slots_per_chunk);
    base_log_scales.resize(3 * slots_per_chunk);
    rotations.resize(4 * slots_per_chunk);
    opacity_logits.resize(slots_per_chunk);
    sh.resize(3 * slots_per_chunk);
    slots.resize(slots_per_chunk);
  }
};

// Thread-local matrices for kScaffoldChunkAnchors columns.
struct ChunkScratch {
  std::vector<float> input, bank_pre, bank_hidden, bank_logits, bank_weights, hidden_pre, hidden, opacity, cov, color;

  void Reserve(int feat_dim, int k) {
    const std::size_t c = kScaffoldChunkAnchors, f = feat_dim;
    input.resize((f + 4) * c);
    bank_pre.resize(f * c);
    bank_hidden.resize(f * c);
    bank_logits.resize(3 * c);
    bank_weights.resize(3 * c);
    hidden_pre.resize(3 * f * c);
    hidden.resize(3 * f * c);
    opacity.resize(std::size_t(k) * c);
    cov.resize(7 * std::size_t(k) * c);
    color.resize(3 * std::size_t(k) * c);
  }
};

// y = W x + b over the chunk's columns, W the PyTorch [out, in] weight.
template <typename In>
void Linear(const LinearLayer& layer, const In& x, ColumnsMap y) {
  const WeightMap w(layer.weight.data(), layer.out, layer.in);
  y.noalias() = w * x;
  y.colwise() += BiasMap(layer.bias.data(), layer.out);
}

void Relu(const float* in, float* out, std::size_t count) {
  for (std::size_t i = 0; i < count; ++i) out[i] = std::max(in[i], 0.0f);
}

// Rows [F, F + 4) of the input: unit view direction and distance, as
// generate_neural_gaussians computes them (anchor - camera centre).
void FillViewRows(const DecodeContext& ctx, std::size_t v0, std::size_t n, ColumnsMap x) {
  const int f = ctx.feat_dim;
  for (std::size_t col = 0; col < n; ++col) {
    const float* p = &ctx.model->anchors[3 * std::size_t(ctx.visible[v0 + col])];
    const float d[3] = {p[0] - ctx.centre[0], p[1] - ctx.centre[1], p[2] - ctx.centre[2]};
    const float dist = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int c = 0; c < 3; ++c) x(f + c, col) = d[c] / dist;
    x(f + 3, col) = dist;
  }
}

// The feature bank: w = softmax(MLP_fb([v_hat, d])), then rows [0, F) of
// the input get f' = w0 f[::4] tiled + w1 f[::2] tiled + w2 f, summed in
// the reference's order.
void FillBankFeatures(const DecodeContext& ctx, std::size_t v0, std::size_t n, const ChunkTargets& t, ColumnsMap x) {
  const ScaffoldGsModel& model = *ctx.model;
  const int f = ctx.feat_dim;
  const Eigen::Index cols = static_cast<Eigen::Index>(n);
  Linear(model.feature_bank_mlp.hidden, x.bottomRows(4), ColumnsMap(t.bank_pre, f, cols));
  Relu(t.bank_pre, t.bank_hidden, std::size_t(f) * n);
  Linear(model.feature_bank_mlp.output, ColumnsMap(t.bank_hidden, f, cols), ColumnsMap(t.bank_logits, 3, cols));
  const int quarter = f / 4, half = f / 2;
  for (std::size_t col = 0; col < n; ++col) {
    const float* logit = t.bank_logits + 3 * col;
    float* w = t.bank_weights + 3 * col;
    const float top = std::max({logit[0], logit[1], logit[2]});
    float sum = 0.0f;
    for (int i = 0; i < 3; ++i) sum += (w[i] = std::exp(logit[i] - top));
    for (int i = 0; i < 3; ++i) w[i] /= sum;
    const float* feat = &model.features[std::size_t(ctx.visible[v0 + col]) * f];
    for (int i = 0; i < f; ++i)
      x(i, col) = feat[4 * (i % quarter)] * w[0] + feat[2 * (i % half)] * w[1] + feat[i] * w[2];
  }
}

void FillInputs(const DecodeContext& ctx, std::size_t v0, std::size_t n, const ChunkTargets& t) {
  const int f = ctx.feat_dim;
  ColumnsMap x(t.input, f + 4, static_cast<Eigen::Index>(n));
  FillViewRows(ctx, v0, n, x);
  if (ctx.model->config.use_feat_bank) {
    FillBankFeatures(ctx, v0, n, t, x);
    return;
  }
  for (std::size_t col = 0; col < n; ++col) {
    const float* feat = &ctx.model->features[std::size_t(ctx.visible[v0 + col]) * f];
    for (int i = 0; i < f; ++i) x(i, col) = feat[i];  // a loop: F floats do not pay for a memmove call
  }
}

// The fused first layers, the ReLU and the three second layers.
void EvaluateMlps(const DecodeContext& ctx, std::size_t n, const ChunkTargets& t) {
  const ScaffoldGsModel& model = *ctx.model;
  const ScaffoldFirstLayer& first = *ctx.first;
  const int f = ctx.feat_dim, k = ctx.n_offsets;
  const Eigen::Index cols = static_cast<Eigen::Index>(n);
  const ColumnsMap x(t.input, first.input_rows, cols);
  ColumnsMap hidden_pre(t.hidden_pre, first.hidden_rows, cols);
  hidden_pre.noalias() = WeightMap(first.weight.data(), first.hidden_rows, first.input_rows) * x;
  hidden_pre.colwise() += BiasMap(first.bias.data(), first.hidden_rows);
  Relu(t.hidden_pre, t.hidden, std::size_t(first.hidden_rows) * n);
  const ColumnsMap hidden(t.hidden, first.hidden_rows, cols);
  Linear(model.opacity_mlp.output, hidden.topRows(f), ColumnsMap(t.opacity, k, cols));
  Linear(model.cov_mlp.output, hidden.middleRows(f, f), ColumnsMap(t.cov, 7 * k, cols));
  Linear(model.color_mlp.output, hidden.bottomRows(f), ColumnsMap(t.color, 3 * k, cols));
}

// Applies f to n values 8 at a time, through a fixed-size block (the tail
// padded): every value takes Eigen's packet path. A plain Map would peel
// unaligned head and tail values into scalar std:: functions, which round
// differently, and make a result depend on where its buffer happens to be.
// (8 lanes: Eigen's AVX packets; GCC 12 warns inside the AVX-512 ones.)
using Block = Eigen::Array<float, 8, 1>;
template <typename F>
void InBlocks(const float* in, float* out, std::size_t n, F f) {
  for (std::size_t i = 0; i < n; i += Block::SizeAtCompileTime) {
    const std::size_t count = std::min<std::size_t>(Block::SizeAtCompileTime, n - i);
    Block x = Block::Constant(1.0f);
    std::copy_n(in + i, count, x.data());
    const Block y = f(x);
    std::copy_n(y.data(), count, out + i);
  }
}

// The kept neural Gaussians of the chunk into staging, as raw cloud
// parameters (scaffold_decoder.h), and the kept mask when asked. The
// transcendental conversions run afterwards over the whole chunk's kept
// Gaussians at once, vectorised.
void StageKept(const DecodeContext& ctx, std::size_t v0, std::size_t n, const ChunkTargets& t, ChunkStaging* out,
               uint8_t* kept) {
  const ScaffoldGsModel& model = *ctx.model;
  const int k = ctx.n_offsets;
  out->Reserve(kScaffoldChunkAnchors * k);
  std::size_t m = 0;
  for (std::size_t col = 0; col < n; ++col) {
    const std::size_t v = v0 + col, a = ctx.visible[v];
    const float* anchor = &model.anchors[3 * a];
    const float* s = &model.scalings[6 * a];
    const float offset_scale[3] = {std::exp(s[0]), std::exp(s[1]), std::exp(s[2])};
    for (int j = 0; j < k; ++j) {
      // keep = tanh(z) > 0. tanh is odd, increasing and keeps the sign of
      // every float (tanh(x) = x below 2^-28, denormals included), so the
      // test is z > 0 exactly.
      const float z = t.opacity[col * k + j];
      if (!(z > 0.0f)) continue;
      if (kept) kept[v * k + j] = 1;
      const float* o = &model.offsets[(a * k + j) * 3];
      const float* r = t.cov + (col * k + j) * 7;
      const float* rgb = t.color + (col * k + j) * 3;
      for (int c = 0; c < 3; ++c) {
        out->means[3 * m + c] = anchor[c] + o[c] * offset_scale[c];
        out->log_scales[3 * m + c] = r[c];  // the scale logit until converted below
        out->base_log_scales[3 * m + c] = s[3 + c];
        out->sh[3 * m + c] = rgb[c];  // the colour logit until converted below
      }
      for (int c = 0; c < 4; ++c) out->rotations[4 * m + c] = r[3 + c];
      out->opacity_logits[m] = z;  // the tanh input until converted below
      out->slots[m] = static_cast<uint32_t>(v * k + j);
      ++m;
    }
  }
  out->count = m;
  const Eigen::Index m3 = static_cast<Eigen::Index>(3 * m);
  LogSigmoid(out->log_scales.data(), out->log_scales.data(), 3 * m);
  Eigen::Map<Eigen::ArrayXf>(out->log_scales.data(), m3) +=
      Eigen::Map<const Eigen::ArrayXf>(out->base_log_scales.data(), m3);
  LogitOfTanh(out->opacity_logits.data(), out->opacity_logits.data(), m);
  ShDcOfColourLogit(out->sh.data(), out->sh.data(), 3 * m);
}

}  // namespace

void LogSigmoid(const float* x, float* out, std::size_t n) {
  // log(sigmoid(x)) = min(x, 0) - log(1 + exp(-|x|)): no underflow for
  // x << 0. log rather than log1p: where 1 + t rounds to 1 the value lost is
  // t < 6e-8, an absolute error in a log-scale, i.e. a relative error of the
  // scale below float rounding; log1p costs twice as much.
  InBlocks(x, out, n, [](const Block& v) -> Block { return v.min(0.0f) - (1.0f + (-v.abs()).exp()).log(); });
}

void LogitOfTanh(const float* z, float* out, std::size_t n) {
  // logit(tanh z) = log(tanh z / (1 - tanh z)) = log(expm1(2z) / 2): finite
  // for every z > 0, where the naive logit of tanh(z) is +inf once tanh
  // rounds to 1 (z > ~9). expm1 would overflow at 2z > 88; above 80 the
  // log(expm1(.)) is the identity to float precision, so the excess is added
  // outside (branch-free: Eigen 3.4 does not vectorise select()).
  InBlocks(z, out, n, [](const Block& v) -> Block {
    constexpr float kLog2 = 0.693147180559945309f, kKnee = 80.0f;
    const Block two_z = 2.0f * v.min(1e30f);
    return two_z.min(kKnee).expm1().log() + (two_z - kKnee).max(0.0f) - kLog2;
  });
}

void ShDcOfColourLogit(const float* x, float* out, std::size_t n) {
  const float inv_c0 = static_cast<float>(1.0 / kShC0);
  InBlocks(x, out, n, [inv_c0](const Block& v) -> Block { return ((1.0f + (-v).exp()).inverse() - 0.5f) * inv_c0; });
}

ScaffoldFirstLayer MakeScaffoldFirstLayer(const ScaffoldGsModel& model, int appearance_index) {
  const ScaffoldGsConfig& config = model.config;
  const int f = config.feat_dim, a_dim = config.appearance_dim;
  ScaffoldFirstLayer first;
  first.input_rows = f + 4;
  first.hidden_rows = 3 * f;
  first.weight.assign(std::size_t(first.hidden_rows) * first.input_rows, 0.0f);
  first.bias.assign(first.hidden_rows, 0.0f);

  if (a_dim > 0) {
    const int rows = model.num_appearance_embeddings;
    Require(appearance_index >= -1 && appearance_index < rows,
            "ScaffoldDecodeOptions: appearance_index " + std::to_string(appearance_index) +
                " is out of range: the model has " + std::to_string(rows) + " appearance embeddings.");
    first.appearance.assign(a_dim, 0.0f);
    for (int c = 0; c < a_dim; ++c) {
      if (appearance_index >= 0) {
        first.appearance[c] = model.appearance_embedding[std::size_t(appearance_index) * a_dim + c];
        continue;
      }
      double sum = 0.0;  // the mean of all rows, for a view that has none
      for (int r = 0; r < rows; ++r) sum += model.appearance_embedding[std::size_t(r) * a_dim + c];
      first.appearance[c] = static_cast<float>(sum / rows);
    }
  }

  struct Part {
    const LinearLayer* layer;
    bool dist;
  };
  const Part parts[3] = {{&model.opacity_mlp.hidden, config.add_opacity_dist},
                         {&model.cov_mlp.hidden, config.add_cov_dist},
                         {&model.color_mlp.hidden, config.add_color_dist}};
  for (int p = 0; p < 3; ++p) {
    const LinearLayer& layer = *parts[p].layer;
    // Columns of the layer: [f' (F), v_hat (3), d if dist, appearance if colour].
    const int direct = f + 3 + (parts[p].dist ? 1 : 0);
    for (int o = 0; o < f; ++o) {
      const float* w = &layer.weight[std::size_t(o) * layer.in];
      float* row = &first.weight[std::size_t(p * f + o) * first.input_rows];
      std::copy(w, w + direct, row);
      double bias = layer.bias[o];
      for (int c = 0; c < layer.in - direct; ++c) bias += double(w[direct + c]) * first.appearance[c];
      first.bias[p * f + o] = static_cast<float>(bias);
    }
  }
  return first;
}

void CheckScaffoldDecodeInputs(const ScaffoldGsModel& model, const PinholeCamera& camera,
                               const Rigid3d& cam_from_world, const ScaffoldDecodeOptions& options) {
  if (std::string error = options.Validate(); !error.empty())
    throw std::invalid_argument("ScaffoldDecodeOptions: " + error);
  if (std::string error = camera.Validate(); !error.empty()) throw std::invalid_argument("camera: " + error);
  Require(cam_from_world.rotation.coeffs().allFinite() && cam_from_world.translation.allFinite(),
          "cam_from_world: the pose is not finite.");
  CheckModelShapes(model);
  if (model.config.appearance_dim > 0)
    Require(options.appearance_index < model.num_appearance_embeddings,
            "ScaffoldDecodeOptions: appearance_index " + std::to_string(options.appearance_index) +
                " is out of range: the model has " + std::to_string(model.num_appearance_embeddings) +
                " appearance embeddings.");
}

struct ScaffoldDecodeWorkspace::Impl {
  std::vector<uint8_t> prefilter_flags;
  std::vector<std::size_t> prefilter_counts;
  std::vector<uint32_t> visible;  // when no activations are kept
  tbb::enumerable_thread_specific<ChunkScratch> scratch;
  std::vector<ChunkStaging> staging;  // per chunk
  std::vector<std::size_t> kept_offsets;
};

ScaffoldDecodeWorkspace::ScaffoldDecodeWorkspace() : impl_(std::make_unique<Impl>()) {}
ScaffoldDecodeWorkspace::~ScaffoldDecodeWorkspace() = default;
ScaffoldDecodeWorkspace::ScaffoldDecodeWorkspace(ScaffoldDecodeWorkspace&&) noexcept = default;
ScaffoldDecodeWorkspace& ScaffoldDecodeWorkspace::operator=(ScaffoldDecodeWorkspace&&) noexcept = default;

namespace {

void SizeActivations(const ScaffoldGsModel& model, std::size_t nv, ScaffoldViewActivations* act) {
  const std::size_t f = model.config.feat_dim, k = model.config.n_offsets;
  const bool bank = model.config.use_feat_bank;
  act->feat_dim = model.config.feat_dim;
  act->n_offsets = model.config.n_offsets;
  act->input.resize((f + 4) * nv);
  act->bank_hidden_pre.resize(bank ? f * nv : 0);
  act->bank_logits.resize(bank ? 3 * nv : 0);
  act->bank_weights.resize(bank ? 3 * nv : 0);
  act->hidden_pre.resize(3 * f * nv);
  act->opacity_pre.resize(k * nv);
  act->cov_out.resize(7 * k * nv);
  act->color_pre.resize(3 * k * nv);
  act->kept.assign(k * nv, 0);
}

// Chunk c's matrices: in the activations when kept, else in scratch (the
// bank's and the first layers' post-ReLU values are always scratch).
ChunkTargets TargetsFor(std::size_t v0, int f, int k, ChunkScratch& s, ScaffoldViewActivations* act) {
  ChunkTargets t{s.input.data(),  s.bank_pre.data(),   s.bank_hidden.data(), s.bank_logits.data(),
                 s.bank_weights.data(), s.hidden_pre.data(), s.hidden.data(),      s.opacity.data(),
                 s.cov.data(),    s.color.data()};
  if (!act) return t;
  const std::size_t fs = f, ks = k;
  t.input = act->input.data() + (fs + 4) * v0;
  if (!act->bank_hidden_pre.empty()) {
    t.bank_pre = act->bank_hidden_pre.data() + fs * v0;
    t.bank_logits = act->bank_logits.data() + 3 * v0;
    t.bank_weights = act->bank_weights.data() + 3 * v0;
  }
  t.hidden_pre = act->hidden_pre.data() + 3 * fs * v0;
  t.opacity = act->opacity_pre.data() + ks * v0;
  t.cov = act->cov_out.data() + 7 * ks * v0;
  t.color = act->color_pre.data() + 3 * ks * v0;
  return t;
}

// Concatenates the chunks' staging in chunk order into the cloud.
void AssembleCloud(const DecodeContext& ctx, const std::vector<ChunkStaging>& staging, std::size_t num_chunks,
                   const std::vector<std::size_t>& offsets, GaussianCloud* cloud,
                   std::vector<uint32_t>* element_index) {
  const std::size_t m = offsets[num_chunks];
  const uint32_t k = static_cast<uint32_t>(ctx.n_offsets);
  if (cloud) {
    cloud->sh_degree = 0;
    cloud->means.resize(3 * m);
    cloud->log_scales.resize(3 * m);
    cloud->rotations.resize(4 * m);
    cloud->opacity_logits.resize(m);
    cloud->sh.resize(3 * m);
  }
  if (element_index) element_index->resize(m);
  tbb::parallel_for(std::size_t{0}, num_chunks, [&](std::size_t c) {
    const ChunkStaging& s = staging[c];
    const std::size_t at = offsets[c], m = s.count;
    if (cloud) {
      std::copy_n(s.means.begin(), 3 * m, cloud->means.begin() + 3 * at);
      std::copy_n(s.log_scales.begin(), 3 * m, cloud->log_scales.begin() + 3 * at);
      std::copy_n(s.rotations.begin(), 4 * m, cloud->rotations.begin() + 4 * at);
      std::copy_n(s.opacity_logits.begin(), m, cloud->opacity_logits.begin() + at);
      std::copy_n(s.sh.begin(), 3 * m, cloud->sh.begin() + 3 * at);
    }
    if (element_index) {
      for (std::size_t g = 0; g < m; ++g)
        (*element_index)[at + g] = ctx.visible[s.slots[g] / k] * k + s.slots[g] % k;
    }
  });
}

void DecodeInArena(const ScaffoldGsModel& model, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                   const ScaffoldDecodeOptions& options, ScaffoldDecodeWorkspace::Impl& w,
                   ScaffoldViewActivations* act, GaussianCloud* cloud, std::vector<uint32_t>* element_index,
                   ScaffoldDecodeSummary* summary) {
  const auto start = Clock::now();
  const ProjectionCamera projection = MakeProjectionCamera(camera, cam_from_world, options.near_plane);
  std::vector<uint32_t>& visible = act ? act->visible : w.visible;
  PrefilterScaffold(model, projection, &w.prefilter_flags, &w.prefilter_counts, &visible);
  summary->prefilter_ms = MsSince(start);

  const auto mlp_start = Clock::now();
  const ScaffoldFirstLayer first = MakeScaffoldFirstLayer(model, options.appearance_index);
  const int f = model.config.feat_dim, k = model.config.n_offsets;
  const DecodeContext ctx{&model, visible.data(), &first,
                          {projection.centre[0], projection.centre[1], projection.centre[2]}, f, k};
  if (act) act->first_layer = first;
  const std::size_t nv = visible.size();
  if (act) SizeActivations(model, nv, act);
  const std::size_t num_chunks = (nv + kScaffoldChunkAnchors - 1) / kScaffoldChunkAnchors;
  if (w.staging.size() < num_chunks) w.staging.resize(num_chunks);
  tbb::parallel_for(std::size_t{0}, num_chunks, [&](std::size_t c) {
    ChunkScratch& scratch = w.scratch.local();
    scratch.Reserve(f, k);
    const std::size_t v0 = c * kScaffoldChunkAnchors, n = std::min(nv - v0, kScaffoldChunkAnchors);
    const ChunkTargets t = TargetsFor(v0, f, k, scratch, act);
    FillInputs(ctx, v0, n, t);
    EvaluateMlps(ctx, n, t);
    StageKept(ctx, v0, n, t, &w.staging[c], act ? act->kept.data() : nullptr);
  });
  w.kept_offsets.assign(num_chunks + 1, 0);
  for (std::size_t c = 0; c < num_chunks; ++c) w.kept_offsets[c + 1] = w.kept_offsets[c] + w.staging[c].count;
  summary->mlp_ms = MsSince(mlp_start);

  AssembleCloud(ctx, w.staging, num_chunks, w.kept_offsets, cloud, element_index);
  if (act) {
    act->kept_slots.clear();
    for (std::size_t c = 0; c < num_chunks; ++c)
      act->kept_slots.insert(act->kept_slots.end(), w.staging[c].slots.begin(),
                             w.staging[c].slots.begin() + w.staging[c].count);
  }
  summary->num_anchors = model.num_anchors();
  summary->num_visible_anchors = nv;
  summary->num_kept = w.kept_offsets[num_chunks];
  summary->total_ms = MsSince(start);
}

}  // namespace

void DecodeScaffoldView(const ScaffoldGsModel& model, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                        const ScaffoldDecodeOptions& options, ScaffoldDecodeWorkspace* workspace,
                        ScaffoldViewActivations* activations, GaussianCloud* cloud,
                        std::vector<uint32_t>* element_index, ScaffoldDecodeSummary* summary) {
  CheckScaffoldDecodeInputs(model, camera, cam_from_world, options);
  ScaffoldDecodeSummary local_summary;
  ScaffoldDecodeSummary* out = summary ? summary : &local_summary;
  ScaffoldDecodeWorkspace::Impl& w = workspace->impl();
  const auto run = [&] {
    DecodeInArena(model, camera, cam_from_world, options, w, activations, cloud, element_index, out);
  };
  if (options.num_threads == 0) {
    run();
  } else {
    tbb::task_arena arena(options.num_threads);
    arena.execute(run);
  }
}

}  // namespace render_internal

std::vector<uint32_t> PrefilterAnchors(const ScaffoldGsModel& model, const PinholeCamera& camera,
                                       const Rigid3d& cam_from_world, double near_plane) {
  ScaffoldDecodeOptions options;
  options.near_plane = near_plane;
  render_internal::CheckScaffoldDecodeInputs(model, camera, cam_from_world, options);
  const ProjectionCamera projection = MakeProjectionCamera(camera, cam_from_world, near_plane);
  std::vector<uint8_t> flags;
  std::vector<std::size_t> counts;
  std::vector<uint32_t> visible;
  render_internal::PrefilterScaffold(model, projection, &flags, &counts, &visible);
  return visible;
}

struct ScaffoldDecoder::Workspace {
  render_internal::ScaffoldDecodeWorkspace decode;
};

ScaffoldDecoder::ScaffoldDecoder() : workspace_(std::make_unique<Workspace>()) {}
ScaffoldDecoder::~ScaffoldDecoder() = default;
ScaffoldDecoder::ScaffoldDecoder(ScaffoldDecoder&&) noexcept = default;
ScaffoldDecoder& ScaffoldDecoder::operator=(ScaffoldDecoder&&) noexcept = default;

void ScaffoldDecoder::Decode(const ScaffoldGsModel& model, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                             const ScaffoldDecodeOptions& options, GaussianCloud* cloud,
                             std::vector<uint32_t>* element_index, ScaffoldDecodeSummary* summary) {
  if (!cloud) throw std::invalid_argument("ScaffoldDecoder::Decode: cloud is null");
  render_internal::DecodeScaffoldView(model, camera, cam_from_world, options, &workspace_->decode, nullptr, cloud,
                                      element_index, summary);
}

}  // namespace ugs
