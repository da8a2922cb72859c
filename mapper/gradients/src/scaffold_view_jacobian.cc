#include "scaffold_view_jacobian.h"

#include <algorithm>
#include <cmath>

namespace ugs::gradients_internal {
namespace {

// The first `rows` rows of a PyTorch [out, in] weight, columns [0, F): the feature's.
std::vector<float> FeatureBlock(const LinearLayer& layer, int rows, int feat_dim) {
  std::vector<float> block(std::size_t(rows) * feat_dim);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < feat_dim; ++c) block[std::size_t(r) * feat_dim + c] = layer.weight[std::size_t(r) * layer.in + c];
  return block;
}

double Sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

// out (F) += scale * row (F), vectorised along F (the loop the callers
// keep innermost: left to itself the compiler may vectorise across rows,
// with gathers). kF: the feature width when known at compile time (0: f).
template <int kF>
inline void AddScaled(float scale, const float* __restrict row, int runtime_f, float* __restrict out) {
  const int f = kF > 0 ? kF : runtime_f;
  for (int i = 0; i < f; ++i) out[i] += scale * row[i];
}

// out (N x F) = coef (N x M) * w (M x F, row-major): N rows of one MLP's
// space at once, each row of w read while in cache.
template <int N, int kF>
void RowsTimes(const float* __restrict coef, int m, const float* __restrict w, int runtime_f, float* __restrict out) {
  const int f = kF > 0 ? kF : runtime_f;
  std::fill(out, out + N * f, 0.0f);
  for (int o = 0; o < m; ++o) {
    const float* __restrict row = w + std::size_t(o) * f;
    for (int r = 0; r < N; ++r) AddScaled<kF>(coef[r * m + o], row, f, out + r * f);
  }
}

// out (N x F) = rows (N x F hidden) diag(relu') w0 (hidden x F): the sum
// over the hidden units the ReLU passed (`units`, ascending) only. (A list,
// not a test per unit: the pattern is random, its branches mispredict.)
template <int N, int kF>
void ThroughUnits(const float* __restrict rows, const int* units, int count, const float* __restrict w0,
                  int runtime_f, float* __restrict out) {
  const int f = kF > 0 ? kF : runtime_f;
  std::fill(out, out + N * f, 0.0f);
  for (int u = 0; u < count; ++u) {
    const int h = units[u];
    const float* __restrict row = w0 + std::size_t(h) * f;
    for (int r = 0; r < N; ++r) AddScaled<kF>(rows[r * f + h], row, f, out + r * f);
  }
}

// The hidden units of one MLP the ReLU passed (relu'(x) = 1 for x > 0, 0
// otherwise, as PyTorch's backward); returns their count.
int PassedUnits(const float* hidden_pre, int f, int* units) {
  int count = 0;
  for (int h = 0; h < f; ++h) {
    units[count] = h;
    count += hidden_pre[h] > 0.0f;
  }
  return count;
}

// The slopes of the decoded Gaussian's quantities (FeatureQuantity) with
// respect to its second-layer outputs, with the output activations and the
// raw parametrisation of scaffold_decoder.h chained in: conic (3 x 7: the
// scale logits, then the quaternion), opacity (1), colour (3, diagonal).
struct OutputSlopes {
  float conic[3 * 7];
  float opacity[1];
  float colour[3 * 3];
};

OutputSlopes OutputSlopesOf(const render_internal::ScaffoldViewActivations& act, std::size_t v, int j, int k,
                            const ViewJacobian& jac) {
  OutputSlopes out{};
  const float* cov = &act.cov_out[(v * k + j) * 7];
  for (int r = 0; r < 3; ++r) {
    // log_scale = s + log(sigmoid(x)): d / dx = sigmoid(-x); rotation = raw.
    for (int o = 0; o < 3; ++o)
      out.conic[r * 7 + o] =
          static_cast<float>(jac.base(kViewConicA + r, kParamLogScale0 + o) * Sigmoid(-double(cov[o])));
    for (int o = 0; o < 4; ++o) out.conic[r * 7 + 3 + o] = static_cast<float>(jac.base(kViewConicA + r, kParamRotW + o));
  }
  // opacity = tanh(z): the decoder's logit(tanh z) and the renderer's sigmoid cancel.
  const double t = std::tanh(double(act.opacity_pre[v * k + j]));
  out.opacity[0] = static_cast<float>(1.0 - t * t);
  // colour = sigmoid(y) (f_dc = (sigmoid(y) - 0.5) / C0), 0 slope where the renderer clamps it.
  for (int c = 0; c < 3; ++c) {
    const double s = Sigmoid(double(act.color_pre[(v * k + j) * 3 + c]));
    out.colour[c * 3 + c] = static_cast<float>(s * (1.0 - s) * jac.colour_slope[c]);
  }
  return out;
}

// Decoded Gaussian (v, j)'s rows: through the second layers to the hidden
// units, then through the ReLU and the first layers' feature columns to f'.
template <int kF>
void InputRows(const ScaffoldJacobianWeights& w, const render_internal::ScaffoldViewActivations& act, std::size_t v,
               int j, const ViewJacobian& jac, FeatureJacobianScratch& scratch, float* __restrict input) {
  const int f = w.feat_dim, k = w.n_offsets;
  const OutputSlopes slopes = OutputSlopesOf(act, v, j, k, jac);
  float* __restrict hidden = scratch.hidden.data();
  RowsTimes<3, kF>(slopes.conic, 7, &w.cov_out[std::size_t(7 * j) * f], f, hidden + kFeatureConicA * f);
  RowsTimes<1, kF>(slopes.opacity, 1, &w.opacity_out[std::size_t(j) * f], f, hidden + kFeatureOpacity * f);
  RowsTimes<3, kF>(slopes.colour, 3, &w.color_out[std::size_t(3 * j) * f], f, hidden + kFeatureRed * f);
  const float* hidden_pre = &act.hidden_pre[v * 3 * f];  // opacity, cov, colour blocks
  int* units = scratch.units.data();
  int count = PassedUnits(hidden_pre + f, f, units);
  ThroughUnits<3, kF>(hidden + kFeatureConicA * f, units, count, w.cov_in.data(), f, input + kFeatureConicA * f);
  count = PassedUnits(hidden_pre, f, units);
  ThroughUnits<1, kF>(hidden + kFeatureOpacity * f, units, count, w.opacity_in.data(), f, input + kFeatureOpacity * f);
  count = PassedUnits(hidden_pre + 2 * f, f, units);
  ThroughUnits<3, kF>(hidden + kFeatureRed * f, units, count, w.color_in.data(), f, input + kFeatureRed * f);
}

// out = x^T B for f'[i] = w0 f[4 (i mod F/4)] + w1 f[2 (i mod F/2)] + w2 f[i].
void ThroughBank(const float* __restrict x, const float* bank, int f, float* __restrict out) {
  const int quarter = f / 4, half = f / 2;
  for (int i = 0; i < f; ++i) out[i] = bank[2] * x[i];
  for (int i = 0; i < f; ++i) {
    out[4 * (i % quarter)] += bank[0] * x[i];
    out[2 * (i % half)] += bank[1] * x[i];
  }
}

}  // namespace

ScaffoldJacobianWeights MakeScaffoldJacobianWeights(const ScaffoldGsModel& model) {
  ScaffoldJacobianWeights w;
  const int f = model.config.feat_dim, k = model.config.n_offsets;
  w.feat_dim = f;
  w.n_offsets = k;
  w.feature_bank = model.config.use_feat_bank;
  w.opacity_out = FeatureBlock(model.opacity_mlp.output, k, f);
  w.cov_out = FeatureBlock(model.cov_mlp.output, 7 * k, f);
  w.color_out = FeatureBlock(model.color_mlp.output, 3 * k, f);
  w.opacity_in = FeatureBlock(model.opacity_mlp.hidden, f, f);
  w.cov_in = FeatureBlock(model.cov_mlp.hidden, f, f);
  w.color_in = FeatureBlock(model.color_mlp.hidden, f, f);
  return w;
}

void FeatureJacobian(const ScaffoldJacobianWeights& weights, const render_internal::ScaffoldViewActivations& act,
                     std::size_t i, const ViewJacobian& jac, FeatureJacobianScratch* scratch, float* out) {
  const int f = weights.feat_dim, k = weights.n_offsets;
  const std::size_t v = act.kept_slots[i] / k, rows = std::size_t(kNumFeatureQuantities) * f;
  const int j = static_cast<int>(act.kept_slots[i] % k);
  scratch->hidden.resize(rows);
  scratch->input.resize(rows);
  scratch->units.resize(f);
  // Without the bank f' = f: the rows go straight to out.
  float* input = weights.feature_bank ? scratch->input.data() : out;
  if (f == 32)  // the reference's default: the loops' trip count known
    InputRows<32>(weights, act, v, j, jac, *scratch, input);
  else
    InputRows<0>(weights, act, v, j, jac, *scratch, input);
  if (!weights.feature_bank) return;
  for (int r = 0; r < kNumFeatureQuantities; ++r) ThroughBank(input + r * f, &act.bank_weights[3 * v], f, out + r * f);
}

void OffsetJacobian(const ScaffoldGsModel& model, std::size_t anchor, const ViewJacobian& jac, double* out) {
  for (int c = 0; c < 3; ++c) {
    const double scale = std::exp(double(model.scalings[6 * anchor + c]));
    for (int q = 0; q < kNumViewQuantities; ++q) out[q * 3 + c] = jac.base(q, kParamMeanX + c) * scale;
  }
}

}  // namespace ugs::gradients_internal
