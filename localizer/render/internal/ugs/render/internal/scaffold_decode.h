// Internal to ugs_render: the Scaffold-GS decode with its intermediates, for
// the gradient library (the decoder's backward pass and the Fisher
// information over anchor features need the forward's MLP inputs, hidden
// pre-activations, outputs, feature-bank weights, visible anchors and kept
// mask). ScaffoldDecoder::Decode runs the same function without keeping
// them, so the two cannot drift apart. Not part of the runtime's public API.
//
// Matrices are column-major with one column per visible anchor v (its index
// in `visible`): anchor v's values are contiguous, at v * rows.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/gaussians.h"
#include "ugs/formats/pose.h"
#include "ugs/formats/scaffold_gs.h"
#include "ugs/render/scaffold_decoder.h"

namespace ugs::render_internal {

// Anchors per decode chunk. Chunk boundaries are fixed by this constant, not
// by the thread count: a chunk's GEMMs round the same way whichever thread
// runs it, so the decode is identical for any number of threads.
inline constexpr std::size_t kScaffoldChunkAnchors = 128;

// The three first layers fused into one matrix over the common input rows
// [f' (F), view direction (3), distance (1)]:
//   rows [0, F) opacity, [F, 2F) cov, [2F, 3F) colour.
// An MLP without the distance input (add_*_dist false) gets a zero weight in
// the distance column, which adds exactly +0 to its sums; so one GEMM serves
// every combination of the dist flags. The colour MLP's appearance input is
// the same vector for every anchor of a view: its contribution
// W_app * appearance is folded into the colour bias (in double).
struct ScaffoldFirstLayer {
  int input_rows = 0;   // F + 4
  int hidden_rows = 0;  // 3F
  std::vector<float> weight;      // hidden_rows x input_rows, row-major
  std::vector<float> bias;        // hidden_rows
  std::vector<float> appearance;  // A: the embedding row (or mean of rows) the colour MLP reads
};

// Throws std::invalid_argument when appearance_index names no row.
ScaffoldFirstLayer MakeScaffoldFirstLayer(const ScaffoldGsModel& model, int appearance_index);

struct ScaffoldViewActivations {
  int feat_dim = 0;   // F
  int n_offsets = 0;  // k

  // Anchors that passed the prefilter, ascending (PrefilterAnchors).
  std::vector<uint32_t> visible;  // Nv

  // The MLP inputs [f', v_hat, d] per visible anchor, (F + 4) x Nv: f' the
  // feature (mixed by the feature bank when the model has one), v_hat the
  // unit direction from the camera centre to the anchor, d the distance.
  // opacity_mlp reads rows [0, F + 3) and row F + 3 when add_opacity_dist,
  // likewise cov_mlp; color_mlp also reads first_layer.appearance.
  std::vector<float> input;
  ScaffoldFirstLayer first_layer;

  // use_feat_bank only (else empty): the bank MLP reads input rows [F, F + 4).
  std::vector<float> bank_hidden_pre;  // F x Nv, before the ReLU
  std::vector<float> bank_logits;      // 3 x Nv, before the softmax
  std::vector<float> bank_weights;     // 3 x Nv, softmax: f'[i] = w0 f[4(i mod F/4)] + w1 f[2(i mod F/2)] + w2 f[i]

  // The three first layers' pre-activations, 3F x Nv (rows as ScaffoldFirstLayer).
  std::vector<float> hidden_pre;
  // The second layers' outputs, before the output activations.
  std::vector<float> opacity_pre;  // k x Nv: neural opacity = tanh
  std::vector<float> cov_out;      // 7k x Nv: offset j's rows [7j, 7j + 3) scale logits, [7j + 3, 7j + 7) quaternion
  std::vector<float> color_pre;    // 3k x Nv: rgb = sigmoid

  // Slot v * k + j (visible anchor v, offset j) is kept iff tanh(opacity_pre) > 0.
  std::vector<uint8_t> kept;         // Nv * k
  std::vector<uint32_t> kept_slots;  // M, ascending: the decoded cloud's Gaussian i is slot kept_slots[i]

  std::size_t num_visible() const { return visible.size(); }
};

// Working memory of one decoder (thread-local chunk scratch, per-chunk
// output staging), kept between views.
class ScaffoldDecodeWorkspace {
 public:
  ScaffoldDecodeWorkspace();
  ~ScaffoldDecodeWorkspace();
  ScaffoldDecodeWorkspace(ScaffoldDecodeWorkspace&&) noexcept;
  ScaffoldDecodeWorkspace& operator=(ScaffoldDecodeWorkspace&&) noexcept;

  struct Impl;
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

// ScaffoldDecoder::Decode (same validation, same results); activations, when
// not null, receives the intermediates above. cloud and element_index may be
// null (then only the activations are filled).
void DecodeScaffoldView(const ScaffoldGsModel& model, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                        const ScaffoldDecodeOptions& options, ScaffoldDecodeWorkspace* workspace,
                        ScaffoldViewActivations* activations, GaussianCloud* cloud,
                        std::vector<uint32_t>* element_index, ScaffoldDecodeSummary* summary = nullptr);

// Throws std::invalid_argument naming what is wrong with the options, the
// camera, the pose or the model's shapes (array sizes and MLP shapes; the
// values are not scanned: that is O(N) per view; ScaffoldGsModel::Validate
// checks them once, at load).
void CheckScaffoldDecodeInputs(const ScaffoldGsModel& model, const PinholeCamera& camera,
                               const Rigid3d& cam_from_world, const ScaffoldDecodeOptions& options);

// The output conversions over n values (vectorised; out may alias the
// input), stable where the naive formulas are not: log(sigmoid(x)) without
// underflow for x << 0, and logit(tanh(z)) (z > 0) finite even where tanh(z)
// rounds to 1.
// ShDcOfColourLogit gives the SH DC coefficient of rgb = sigmoid(x),
// (rgb - 0.5) / kShC0. Each value's result depends on it alone, not on its
// position or its buffer's alignment.
void LogSigmoid(const float* x, float* out, std::size_t n);
void LogitOfTanh(const float* z, float* out, std::size_t n);
void ShDcOfColourLogit(const float* x, float* out, std::size_t n);

}  // namespace ugs::render_internal
