// The decoder's backward pass (scaffold_backward.h): per fixed chunk of
// visible anchors (the forward's kScaffoldChunkAnchors), the output
// gradients as matrices with one column per anchor, then Eigen GEMMs back
// through the second layers, the ReLU and the fused first layer; per-anchor
// results go straight to the anchor's rows (every anchor is in one chunk),
// shared-weight results to the chunk's partial sums, reduced in chunk order.
#include "ugs/gradients/scaffold_backward.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace ugs {
namespace {

using render_internal::kScaffoldChunkAnchors;
using render_internal::ScaffoldViewActivations;
using RowMajorMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using WeightMap = Eigen::Map<const RowMajorMatrix>;
using RowMajorOut = Eigen::Map<RowMajorMatrix>;
using ColumnsMap = Eigen::Map<Eigen::MatrixXf>;
using ConstColumns = Eigen::Map<const Eigen::MatrixXf>;
// Eigen's coefficient-based (small) products and its reductions peel by the
// destination's address, and its SIMD path rounds differently from the
// scalar one; buffers of one fixed alignment keep every chunk's rounding
// independent of the thread (and allocation) that runs it.
using AlignedVector = std::vector<float, Eigen::aligned_allocator<float>>;

void Require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument("ScaffoldBackward: " + message);
}

void ResizeLike(const LinearLayer& model, LinearLayer* grad) {
  grad->in = model.in;
  grad->out = model.out;
  grad->weight.assign(model.weight.size(), 0.0f);
  grad->bias.assign(model.bias.size(), 0.0f);
}

void ResizeLike(const TwoLayerMlp& model, TwoLayerMlp* grad) {
  ResizeLike(model.hidden, &grad->hidden);
  ResizeLike(model.output, &grad->output);
}

void Zero(TwoLayerMlp* mlp) {
  for (LinearLayer* layer : {&mlp->hidden, &mlp->output}) {
    std::fill(layer->weight.begin(), layer->weight.end(), 0.0f);
    std::fill(layer->bias.begin(), layer->bias.end(), 0.0f);
  }
}

bool SameShape(const TwoLayerMlp& a, const TwoLayerMlp& b) {
  const auto same = [](const LinearLayer& x, const LinearLayer& y) {
    return x.in == y.in && x.out == y.out && x.weight.size() == y.weight.size() && x.bias.size() == y.bias.size();
  };
  return same(a.hidden, b.hidden) && same(a.output, b.output);
}

float Sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

// d logit(tanh z) / dz = (1 + tanh z) / tanh z = 2 / (1 - exp(-2z)), with
// the decoder's cut-over (LogitOfTanh) to 2z - log 2 for 2z > 80.
float DLogitOfTanh(float z) {
  const double two_z = 2.0 * std::min(double(z), 1e30);
  return two_z > 80.0 ? 2.0f : static_cast<float>(-2.0 / std::expm1(-two_z));
}

// Where the shared weights' gradients sit in one flat partial-sum vector.
struct PartialLayout {
  int f = 0, k = 0, in = 0;  // in = F + 4, the fused layer's input rows
  std::size_t first_w = 0, first_b = 0, op_w = 0, op_b = 0, cov_w = 0, cov_b = 0, col_w = 0, col_b = 0;
  std::size_t bank_w0 = 0, bank_b0 = 0, bank_w1 = 0, bank_b1 = 0, size = 0;

  PartialLayout(int feat_dim, int n_offsets, bool bank) : f(feat_dim), k(n_offsets), in(feat_dim + 4) {
    std::size_t at = 0;
    const auto take = [&](std::size_t n) { const std::size_t start = at; at += n; return start; };
    const std::size_t fs = f, ks = k;
    first_w = take(3 * fs * in);
    first_b = take(3 * fs);
    op_w = take(ks * fs);
    op_b = take(ks);
    cov_w = take(7 * ks * fs);
    cov_b = take(7 * ks);
    col_w = take(3 * ks * fs);
    col_b = take(3 * ks);
    if (bank) {
      bank_w0 = take(fs * 4);
      bank_b0 = take(fs);
      bank_w1 = take(3 * fs);
      bank_b1 = take(3);
    }
    size = at;
  }
};

// Thread-local matrices for one chunk (kScaffoldChunkAnchors columns).
struct ChunkScratch {
  AlignedVector g_op, g_cov, g_col, hidden, d_hidden, d_input, d_bank_hidden, d_logits, bank_hidden;

  void Reserve(int f, int k) {
    const std::size_t c = kScaffoldChunkAnchors, fs = f, ks = k;
    g_op.resize(ks * c);
    g_cov.resize(7 * ks * c);
    g_col.resize(3 * ks * c);
    hidden.resize(3 * fs * c);
    d_hidden.resize(3 * fs * c);
    d_input.resize(fs * c);
    d_bank_hidden.resize(fs * c);
    d_logits.resize(3 * c);
    bank_hidden.resize(fs * c);
  }
};

struct Inputs {
  const ScaffoldGsModel* model;
  const ScaffoldViewActivations* act;
  const GaussianGradients* cloud;
  std::span<const float> opacity_pre;
  std::size_t sh_stride;  // floats per Gaussian in cloud->sh
  PartialLayout layout;
};

// The chunk's dL / d (opacity_pre, cov_out, color_pre) columns, and the
// per-anchor offset and scaling gradients of its kept Gaussians.
void OutputGradients(const Inputs& in, std::size_t v0, std::size_t n, ChunkScratch* s, ScaffoldGradients* grads) {
  const ScaffoldGsModel& model = *in.model;
  const ScaffoldViewActivations& act = *in.act;
  const GaussianGradients& g = *in.cloud;
  const std::size_t k = act.n_offsets;
  std::fill(s->g_op.begin(), s->g_op.begin() + k * n, 0.0f);
  std::fill(s->g_cov.begin(), s->g_cov.begin() + 7 * k * n, 0.0f);
  std::fill(s->g_col.begin(), s->g_col.begin() + 3 * k * n, 0.0f);
  if (!in.opacity_pre.empty()) std::copy_n(in.opacity_pre.data() + v0 * k, k * n, s->g_op.data());
  const float sh_c0 = static_cast<float>(kShC0);
  const uint32_t first_slot = static_cast<uint32_t>(v0 * k), end_slot = static_cast<uint32_t>((v0 + n) * k);
  auto it = std::lower_bound(act.kept_slots.begin(), act.kept_slots.end(), first_slot);
  for (; it != act.kept_slots.end() && *it < end_slot; ++it) {
    const std::size_t i = static_cast<std::size_t>(it - act.kept_slots.begin());
    const std::size_t slot = *it, col = slot / k - v0, j = slot % k, a = act.visible[slot / k];
    const float* scaling = &model.scalings[6 * a];
    const float* offset = &model.offsets[(a * k + j) * 3];
    const float* cov = &act.cov_out[slot * 7];
    float* g_cov = &s->g_cov[(col * k + j) * 7];
    for (int c = 0; c < 3; ++c) {
      if (!g.means.empty()) {
        const float scale = std::exp(scaling[c]), d_mean = g.means[3 * i + c];
        grads->offsets[(a * k + j) * 3 + c] += d_mean * scale;
        grads->scalings[6 * a + c] += d_mean * offset[c] * scale;
      }
      if (!g.log_scales.empty()) {
        const float d_log_scale = g.log_scales[3 * i + c];
        grads->scalings[6 * a + 3 + c] += d_log_scale;
        g_cov[c] = d_log_scale * Sigmoid(-cov[c]);  // d log(sigmoid(x)) / dx = sigmoid(-x)
      }
      if (!g.sh.empty()) {
        const float rgb = Sigmoid(act.color_pre[slot * 3 + c]);
        s->g_col[(col * k + j) * 3 + c] = g.sh[i * in.sh_stride + c] * rgb * (1.0f - rgb) / sh_c0;
      }
    }
    if (!g.rotations.empty())
      for (int c = 0; c < 4; ++c) g_cov[3 + c] = g.rotations[4 * i + c];
    if (!g.opacity_logits.empty())
      s->g_op[col * k + j] += g.opacity_logits[i] * DLogitOfTanh(act.opacity_pre[slot]);
  }
}

// b += the row sums of g, column after column (a fixed order: see AlignedVector).
void AddRowSums(const ColumnsMap& g, float* b) {
  for (Eigen::Index col = 0; col < g.cols(); ++col)
    for (Eigen::Index row = 0; row < g.rows(); ++row) b[row] += g(row, col);
}

// dW += G H^T, db += rowsum(G): one second layer's partials (row-major [out, in]).
template <typename Hidden>
void SecondLayerPartials(const ColumnsMap& g, const Hidden& h, float* w, float* b) {
  RowMajorOut(w, g.rows(), h.rows()).noalias() += g * h.transpose();
  AddRowSums(g, b);
}

// The feature bank: f'[i] = w0 f[4 (i mod F/4)] + w1 f[2 (i mod F/2)] + w2 f[i],
// w = softmax(MLP_fb([v_hat, d])). d f' goes to the features and, through
// the mixing weights and the softmax, to the bank MLP.
void BankBackward(const Inputs& in, std::size_t v0, std::size_t n, ChunkScratch* s, float* partial,
                  ScaffoldGradients* grads) {
  const ScaffoldGsModel& model = *in.model;
  const ScaffoldViewActivations& act = *in.act;
  const int f = act.feat_dim, quarter = f / 4, half = f / 2;
  const Eigen::Index cols = static_cast<Eigen::Index>(n);
  for (std::size_t col = 0; col < n; ++col) {
    const std::size_t a = act.visible[v0 + col];
    const float* feat = &model.features[a * f];
    const float* w = &act.bank_weights[(v0 + col) * 3];
    const float* df = &s->d_input[col * f];
    float* gf = &grads->features[a * f];
    double dw[3] = {0, 0, 0};
    for (int i = 0; i < f; ++i) {
      dw[0] += double(df[i]) * feat[4 * (i % quarter)];
      dw[1] += double(df[i]) * feat[2 * (i % half)];
      dw[2] += double(df[i]) * feat[i];
      gf[4 * (i % quarter)] += w[0] * df[i];
      gf[2 * (i % half)] += w[1] * df[i];
      gf[i] += w[2] * df[i];
    }
    const double mean = w[0] * dw[0] + w[1] * dw[1] + w[2] * dw[2];
    for (int m = 0; m < 3; ++m) s->d_logits[col * 3 + m] = static_cast<float>(w[m] * (dw[m] - mean));
  }
  const PartialLayout& L = in.layout;
  const float* pre = &act.bank_hidden_pre[v0 * f];
  for (std::size_t e = 0; e < std::size_t(f) * n; ++e) s->bank_hidden[e] = std::max(pre[e], 0.0f);
  const ColumnsMap d_logits(s->d_logits.data(), 3, cols);
  SecondLayerPartials(d_logits, ConstColumns(s->bank_hidden.data(), f, cols), partial + L.bank_w1,
                      partial + L.bank_b1);
  ColumnsMap d_bank(s->d_bank_hidden.data(), f, cols);
  d_bank.noalias() = WeightMap(model.feature_bank_mlp.output.weight.data(), 3, f).transpose() * d_logits;
  for (std::size_t e = 0; e < std::size_t(f) * n; ++e)
    if (!(pre[e] > 0.0f)) s->d_bank_hidden[e] = 0.0f;
  const ConstColumns view_rows(act.input.data() + v0 * (f + 4), f + 4, cols);
  RowMajorOut(partial + L.bank_w0, f, 4).noalias() += d_bank * view_rows.bottomRows(4).transpose();
  AddRowSums(d_bank, partial + L.bank_b0);
}

void ChunkBackward(const Inputs& in, std::size_t v0, std::size_t n, ChunkScratch* s, float* partial,
                   ScaffoldGradients* grads) {
  const ScaffoldGsModel& model = *in.model;
  const ScaffoldViewActivations& act = *in.act;
  const PartialLayout& L = in.layout;
  const int f = act.feat_dim, k = act.n_offsets;
  const Eigen::Index cols = static_cast<Eigen::Index>(n);
  OutputGradients(in, v0, n, s, grads);

  const float* pre = &act.hidden_pre[v0 * 3 * f];
  for (std::size_t e = 0; e < 3 * std::size_t(f) * n; ++e) s->hidden[e] = std::max(pre[e], 0.0f);
  const ConstColumns hidden(s->hidden.data(), 3 * f, cols);
  const ColumnsMap g_op(s->g_op.data(), k, cols), g_cov(s->g_cov.data(), 7 * k, cols),
      g_col(s->g_col.data(), 3 * k, cols);
  SecondLayerPartials(g_op, hidden.topRows(f), partial + L.op_w, partial + L.op_b);
  SecondLayerPartials(g_cov, hidden.middleRows(f, f), partial + L.cov_w, partial + L.cov_b);
  SecondLayerPartials(g_col, hidden.bottomRows(f), partial + L.col_w, partial + L.col_b);

  // Back through the second layers and the ReLU (relu'(x) = 0 for x <= 0, as PyTorch).
  ColumnsMap d_hidden(s->d_hidden.data(), 3 * f, cols);
  d_hidden.topRows(f).noalias() = WeightMap(model.opacity_mlp.output.weight.data(), k, f).transpose() * g_op;
  d_hidden.middleRows(f, f).noalias() = WeightMap(model.cov_mlp.output.weight.data(), 7 * k, f).transpose() * g_cov;
  d_hidden.bottomRows(f).noalias() = WeightMap(model.color_mlp.output.weight.data(), 3 * k, f).transpose() * g_col;
  for (std::size_t e = 0; e < 3 * std::size_t(f) * n; ++e)
    if (!(pre[e] > 0.0f)) s->d_hidden[e] = 0.0f;

  // The fused first layer: its weight and bias partials, and d f'.
  const ConstColumns input(act.input.data() + v0 * L.in, L.in, cols);
  RowMajorOut(partial + L.first_w, 3 * f, L.in).noalias() += d_hidden * input.transpose();
  AddRowSums(d_hidden, partial + L.first_b);
  ColumnsMap d_input(s->d_input.data(), f, cols);
  d_input.noalias() = WeightMap(act.first_layer.weight.data(), 3 * f, L.in).leftCols(f).transpose() * d_hidden;

  if (model.config.use_feat_bank) {
    BankBackward(in, v0, n, s, partial, grads);
    return;
  }
  for (std::size_t col = 0; col < n; ++col) {
    float* gf = &grads->features[std::size_t(act.visible[v0 + col]) * f];
    const float* df = &s->d_input[col * f];
    for (int i = 0; i < f; ++i) gf[i] += df[i];
  }
}

}  // namespace

namespace {

// The summed partials into the model-shaped gradients: the fused first
// layer split back into the three MLPs' hidden layers (their distance
// column only where the config feeds it; the colour MLP's appearance
// columns and the embedding row from the colour bias gradient, since the
// decoder folds W_app * appearance into that bias).
void ScatterShared(const ScaffoldGsModel& model, const ScaffoldViewActivations& act, const PartialLayout& L,
                   const std::vector<double>& sum, const ScaffoldBackwardOptions& options, ScaffoldGradients* grads) {
  const ScaffoldGsConfig& config = model.config;
  const int f = L.f;
  const std::vector<float>& appearance = act.first_layer.appearance;
  const auto add = [&](std::size_t from, std::size_t count, std::vector<float>* to) {
    for (std::size_t e = 0; e < count; ++e) (*to)[e] += static_cast<float>(sum[from + e]);
  };
  add(L.op_w, L.op_b - L.op_w, &grads->opacity_mlp.output.weight);
  add(L.op_b, L.cov_w - L.op_b, &grads->opacity_mlp.output.bias);
  add(L.cov_w, L.cov_b - L.cov_w, &grads->cov_mlp.output.weight);
  add(L.cov_b, L.col_w - L.cov_b, &grads->cov_mlp.output.bias);
  add(L.col_w, L.col_b - L.col_w, &grads->color_mlp.output.weight);
  add(L.col_b, std::size_t(3 * L.k), &grads->color_mlp.output.bias);
  if (config.use_feat_bank) {
    add(L.bank_w0, L.bank_b0 - L.bank_w0, &grads->feature_bank_mlp.hidden.weight);
    add(L.bank_b0, L.bank_w1 - L.bank_b0, &grads->feature_bank_mlp.hidden.bias);
    add(L.bank_w1, L.bank_b1 - L.bank_w1, &grads->feature_bank_mlp.output.weight);
    add(L.bank_b1, 3, &grads->feature_bank_mlp.output.bias);
  }

  const bool dist[3] = {config.add_opacity_dist, config.add_cov_dist, config.add_color_dist};
  LinearLayer* layers[3] = {&grads->opacity_mlp.hidden, &grads->cov_mlp.hidden, &grads->color_mlp.hidden};
  std::vector<double> d_appearance(appearance.size(), 0.0);
  const LinearLayer& color_hidden = model.color_mlp.hidden;
  for (int p = 0; p < 3; ++p) {
    LinearLayer& layer = *layers[p];
    const int direct = f + 3 + (dist[p] ? 1 : 0);
    for (int o = 0; o < f; ++o) {
      const double* row = &sum[L.first_w + std::size_t(p * f + o) * L.in];
      float* w = &layer.weight[std::size_t(o) * layer.in];
      for (int c = 0; c < direct; ++c) w[c] += static_cast<float>(row[c]);
      const double d_bias = sum[L.first_b + p * f + o];
      layer.bias[o] += static_cast<float>(d_bias);
      if (p != 2) continue;
      for (std::size_t c = 0; c < appearance.size(); ++c) {
        w[direct + c] += static_cast<float>(d_bias * appearance[c]);
        d_appearance[c] += d_bias * color_hidden.weight[std::size_t(o) * color_hidden.in + direct + c];
      }
    }
  }
  if (appearance.empty()) return;
  const std::size_t a_dim = appearance.size(), rows = model.num_appearance_embeddings;
  const auto add_row = [&](std::size_t r, double weight) {
    for (std::size_t c = 0; c < a_dim; ++c)
      grads->appearance_embedding[r * a_dim + c] += static_cast<float>(weight * d_appearance[c]);
  };
  if (options.appearance_index >= 0) {
    add_row(options.appearance_index, 1.0);
  } else {
    for (std::size_t r = 0; r < rows; ++r) add_row(r, 1.0 / double(rows));
  }
}

void CheckInputs(const ScaffoldGsModel& model, const ScaffoldViewActivations& act, const GaussianGradients& g,
                 std::span<const float> opacity_pre, const ScaffoldBackwardOptions& options,
                 const ScaffoldGradients& grads) {
  const ScaffoldGsConfig& config = model.config;
  Require(options.num_threads >= 0, "num_threads must be >= 0, got " + std::to_string(options.num_threads));
  Require(act.feat_dim == config.feat_dim && act.n_offsets == config.n_offsets,
          "the activations are of a model with F = " + std::to_string(act.feat_dim) + ", k = " +
              std::to_string(act.n_offsets) + ", not this model's F = " + std::to_string(config.feat_dim) +
              ", k = " + std::to_string(config.n_offsets) + ".");
  const std::size_t nv = act.num_visible(), k = config.n_offsets, f = config.feat_dim, m = act.kept_slots.size();
  Require(act.input.size() == (f + 4) * nv && act.hidden_pre.size() == 3 * f * nv &&
              act.opacity_pre.size() == k * nv && act.cov_out.size() == 7 * k * nv &&
              act.color_pre.size() == 3 * k * nv && act.first_layer.weight.size() == 3 * f * (f + 4) &&
              (!config.use_feat_bank || (act.bank_hidden_pre.size() == f * nv && act.bank_weights.size() == 3 * nv)),
          "the activations' arrays do not match their " + std::to_string(nv) + " visible anchors.");
  for (uint32_t a : act.visible)
    Require(a < model.num_anchors(), "visible anchor " + std::to_string(a) + " is not in the model.");
  if (!act.kept_slots.empty()) Require(act.kept_slots.back() < nv * k, "a kept slot is out of range.");
  const auto check = [&](const std::vector<float>& array, std::size_t per, const char* name) {
    Require(array.empty() || array.size() == per * m,
            std::string("cloud_gradients.") + name + " holds " + std::to_string(array.size()) + " values, expected " +
                std::to_string(per * m) + " for the " + std::to_string(m) + " decoded Gaussians (or none).");
  };
  check(g.means, 3, "means");
  check(g.log_scales, 3, "log_scales");
  check(g.rotations, 4, "rotations");
  check(g.opacity_logits, 1, "opacity_logits");
  Require(g.sh.empty() || (m > 0 && g.sh.size() % (3 * m) == 0),
          "cloud_gradients.sh holds " + std::to_string(g.sh.size()) + " values, not a multiple of 3 x " +
              std::to_string(m) + " decoded Gaussians.");
  Require(opacity_pre.empty() || opacity_pre.size() == nv * k,
          "opacity_pre_gradients holds " + std::to_string(opacity_pre.size()) + " values, expected " +
              std::to_string(nv * k) + " (visible anchors x n_offsets) or none.");
  if (config.appearance_dim > 0)
    Require(options.appearance_index >= -1 && options.appearance_index < model.num_appearance_embeddings,
            "appearance_index " + std::to_string(options.appearance_index) + " names no row of the " +
                std::to_string(model.num_appearance_embeddings) + " appearance embeddings.");
  if (std::string error = grads.CheckShape(model); !error.empty()) Require(false, "grads: " + error);
}

}  // namespace

void ScaffoldGradients::Reset(const ScaffoldGsModel& model) {
  offsets.assign(model.offsets.size(), 0.0f);
  features.assign(model.features.size(), 0.0f);
  scalings.assign(model.scalings.size(), 0.0f);
  ResizeLike(model.opacity_mlp, &opacity_mlp);
  ResizeLike(model.cov_mlp, &cov_mlp);
  ResizeLike(model.color_mlp, &color_mlp);
  ResizeLike(model.feature_bank_mlp, &feature_bank_mlp);
  appearance_embedding.assign(model.appearance_embedding.size(), 0.0f);
}

void ScaffoldGradients::SetZero() {
  for (std::vector<float>* array : {&offsets, &features, &scalings, &appearance_embedding})
    std::fill(array->begin(), array->end(), 0.0f);
  for (TwoLayerMlp* mlp : {&opacity_mlp, &cov_mlp, &color_mlp, &feature_bank_mlp}) Zero(mlp);
}

std::string ScaffoldGradients::CheckShape(const ScaffoldGsModel& model) const {
  const auto array = [](const char* name, std::size_t have, std::size_t want) {
    return have == want ? std::string()
                        : std::string(name) + " holds " + std::to_string(have) + " values, the model " +
                              std::to_string(want);
  };
  for (std::string error : {array("offsets", offsets.size(), model.offsets.size()),
                            array("features", features.size(), model.features.size()),
                            array("scalings", scalings.size(), model.scalings.size()),
                            array("appearance_embedding", appearance_embedding.size(),
                                  model.appearance_embedding.size())})
    if (!error.empty()) return error;
  if (!SameShape(opacity_mlp, model.opacity_mlp)) return "opacity_mlp is not shaped as the model's";
  if (!SameShape(cov_mlp, model.cov_mlp)) return "cov_mlp is not shaped as the model's";
  if (!SameShape(color_mlp, model.color_mlp)) return "color_mlp is not shaped as the model's";
  if (!SameShape(feature_bank_mlp, model.feature_bank_mlp)) return "feature_bank_mlp is not shaped as the model's";
  return "";
}

struct ScaffoldBackward::Workspace {
  tbb::enumerable_thread_specific<ChunkScratch> scratch;
  std::vector<AlignedVector> partials;  // per chunk
  std::vector<double> sum;
};

ScaffoldBackward::ScaffoldBackward() : workspace_(std::make_unique<Workspace>()) {}
ScaffoldBackward::~ScaffoldBackward() = default;
ScaffoldBackward::ScaffoldBackward(ScaffoldBackward&&) noexcept = default;
ScaffoldBackward& ScaffoldBackward::operator=(ScaffoldBackward&&) noexcept = default;

void ScaffoldBackward::Accumulate(const ScaffoldGsModel& model, const ScaffoldViewActivations& act,
                                  const GaussianGradients& cloud_gradients,
                                  std::span<const float> opacity_pre_gradients, const ScaffoldBackwardOptions& options,
                                  ScaffoldGradients* grads) {
  Require(grads != nullptr, "grads is null.");
  CheckInputs(model, act, cloud_gradients, opacity_pre_gradients, options, *grads);
  const std::size_t m = act.kept_slots.size();
  const Inputs in{&model, &act, &cloud_gradients, opacity_pre_gradients,
                  m == 0 || cloud_gradients.sh.empty() ? 3 : cloud_gradients.sh.size() / m,
                  PartialLayout(model.config.feat_dim, model.config.n_offsets, model.config.use_feat_bank)};
  Workspace& w = *workspace_;
  const std::size_t nv = act.num_visible();
  const std::size_t num_chunks = (nv + kScaffoldChunkAnchors - 1) / kScaffoldChunkAnchors;
  if (w.partials.size() < num_chunks) w.partials.resize(num_chunks);
  const auto run = [&] {
    tbb::parallel_for(std::size_t{0}, num_chunks, [&](std::size_t c) {
      ChunkScratch& scratch = w.scratch.local();
      scratch.Reserve(act.feat_dim, act.n_offsets);
      w.partials[c].assign(in.layout.size, 0.0f);
      const std::size_t v0 = c * kScaffoldChunkAnchors, n = std::min(nv - v0, kScaffoldChunkAnchors);
      ChunkBackward(in, v0, n, &scratch, w.partials[c].data(), grads);
    });
  };
  if (options.num_threads == 0) {
    run();
  } else {
    tbb::task_arena arena(options.num_threads);
    arena.execute(run);
  }
  // Chunk order, whatever thread ran each: the same sums for any thread count.
  w.sum.assign(in.layout.size, 0.0);
  for (std::size_t c = 0; c < num_chunks; ++c)
    for (std::size_t e = 0; e < in.layout.size; ++e) w.sum[e] += w.partials[c][e];
  ScatterShared(model, act, in.layout, w.sum, options, grads);
}

void AccumulateScaffoldBackward(const ScaffoldGsModel& model, const ScaffoldViewActivations& act,
                                const GaussianGradients& cloud_gradients,
                                std::span<const float> opacity_pre_gradients, const ScaffoldBackwardOptions& options,
                                ScaffoldGradients* grads) {
  ScaffoldBackward().Accumulate(model, act, cloud_gradients, opacity_pre_gradients, options, grads);
}

}  // namespace ugs
