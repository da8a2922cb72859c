#include "pixel_blend.h"

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "ugs/gradients/projection_jacobian.h"
#include "ugs/render/splat_math.h"

namespace ugs::gradients_internal {

using render_internal::BlendGaussian;
using render_internal::kTileSize;

namespace {

const Int16 kLaneOffsets = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};

bool Any(Int16 mask) {
  uint64_t parts[8];
  std::memcpy(parts, &mask, sizeof mask);
  return (parts[0] | parts[1] | parts[2] | parts[3] | parts[4] | parts[5] | parts[6] | parts[7]) != 0;
}

}  // namespace

void ChannelGradients(const PixelBlend& p, const BlendedContribution& c, const OutputChannels& channels,
                      ChannelGradient* out) {
  int n = 0;
  if (channels.rgb)
    for (int ch = 0; ch < 3; ++ch) out[n++] = {c.d_colour[ch], c.weight, kViewRed + ch};
  if (channels.depth) {
    // As InformationPolicy: 1 / W and depth = D / W in float.
    const float inv_weight = 1.0f / p.weight_sum, depth = p.depth_sum / p.weight_sum;
    out[n++] = {(c.d_depth_sum - depth * c.d_weight_sum) * inv_weight, c.weight * inv_weight, kViewDepth};
  }
}

void PixelBlendReplay::BeginTile(const render_internal::ViewLists& view, int width, int height, int t) {
  const int tiles_x = view.lists.tiles_x;
  x0_ = (t % tiles_x) * kTileSize;
  y0_ = (t / tiles_x) * kTileSize;
  x1_ = std::min(x0_ + kTileSize, width);
  y1_ = std::min(y0_ + kTileSize, height);
  begin_ = view.lists.offsets[t];
  end_ = view.lists.offsets[t + 1];
}

// rasterizer.cc BlendLanes for the 16 pixels of row y (the forward blends
// one or two rows per vector; the lanes' arithmetic is the same), recording
// per pixel what it blends.
void PixelBlendReplay::ForwardRow(const render_internal::ViewLists& view, int y) {
  for (auto& lane : lanes_) lane.clear();
  const Int16 lane_x = kLaneOffsets + x0_;
  const Float16 zero{};
  Float16 t = zero + 1.0f, weight_sum = zero, depth_sum = zero;
  Int16 active = lane_x < x1_;
  const float row = static_cast<float>(y);
  for (std::size_t e = begin_; e < end_; ++e) {
    const BlendGaussian& g = view.sorted.gaussians[view.lists.entries[e]];
    if (y < g.y_min || y > g.y_max) continue;
    const Float16 dx = g.mean_x - __builtin_convertvector(lane_x, Float16);
    const float dy = g.mean_y - row;
    const Float16 power = GaussianPower(g.conic_a, g.conic_b, g.conic_c, dx, dy);
    const Float16 alpha = GaussianAlpha(g.opacity, power);
    const Int16 live = (lane_x >= g.x_min) & (lane_x <= g.x_max) & (alpha >= kMinAlpha) & active;
    if (!Any(live)) continue;
    const Float16 next_t = t * (1.0f - alpha);
    const Int16 stop = live & (next_t < kMinTransmittance);
    const Int16 blend = live & ~stop;
    const Float16 w = blend ? alpha * t : zero;
    weight_sum = weight_sum + w;
    depth_sum = depth_sum + w * g.depth;
    const uint32_t position = static_cast<uint32_t>(e - begin_);
    for (int l = 0; l < kTileSize; ++l)
      if (blend[l]) lanes_[l].push_back({position, alpha[l], t[l], power[l]});
    t = blend ? next_t : t;
    active = stop ? Int16{} : active;
    if (!Any(active)) break;  // every pixel of the row has stopped
  }
  for (int l = 0; l < kTileSize; ++l) {
    final_transmittance_[l] = t[l];
    weight_sum_[l] = weight_sum[l];
    depth_sum_[l] = depth_sum[l];
  }
}

// The back-to-front sweep over what the forward blended at (x, y).
const PixelBlend& PixelBlendReplay::Pixel(const render_internal::ViewLists& view, int x, int y,
                                          const float background[3]) {
  const auto gaussian = [&](uint32_t position) -> const BlendGaussian& {
    return view.sorted.gaussians[view.lists.entries[begin_ + position]];
  };
  const int lane = x - x0_;
  const std::vector<Blended>& blended = lanes_[lane];
  const float t = final_transmittance_[lane];  // T_final
  contributions_.resize(blended.size());
  float behind[4] = {background[0], background[1], background[2], 0.0f};  // S_f: colour, depth
  for (std::size_t k = blended.size(); k-- > 0;) {
    const Blended& b = blended[k];
    const BlendGaussian& g = gaussian(b.position);
    BlendedContribution& c = contributions_[blended.size() - 1 - k];
    c.position = b.position;
    c.sorted = view.lists.entries[begin_ + b.position];
    c.weight = b.alpha * b.transmittance;
    const float features[4] = {g.rgb[0], g.rgb[1], g.rgb[2], g.depth};
    for (int f = 0; f < 3; ++f) c.d_colour[f] = b.transmittance * (features[f] - behind[f]);
    c.d_depth_sum = b.transmittance * (features[3] - behind[3]);
    for (int f = 0; f < 4; ++f) behind[f] = b.alpha * features[f] + (1.0f - b.alpha) * behind[f];
    // sum(w) = 1 - T_final = 1 - prod (1 - alpha_j): no cancellation this way.
    c.d_weight_sum = t / (1.0f - b.alpha);
    const float gauss = ExpNonPositive(b.power);
    if (g.opacity * gauss > kMaxAlpha) {  // capped: alpha is the constant 0.99
      std::fill(std::begin(c.slope), std::end(c.slope), 0.0f);
      continue;
    }
    // power = -(a dx^2 + c dy^2) / 2 - b dx dy and d alpha / d power = alpha.
    const float dx = g.mean_x - static_cast<float>(x), dy = g.mean_y - static_cast<float>(y);
    c.slope[0] = b.alpha * (0.0f - (g.conic_a * dx + g.conic_b * dy));
    c.slope[1] = b.alpha * (0.0f - (g.conic_b * dx + g.conic_c * dy));
    c.slope[2] = b.alpha * (-0.5f * dx * dx);
    c.slope[3] = b.alpha * (-dx * dy);
    c.slope[4] = b.alpha * (-0.5f * dy * dy);
    c.slope[5] = gauss;
  }
  pixel_ = {x, y, t, weight_sum_[lane], depth_sum_[lane], contributions_};
  return pixel_;
}

}  // namespace ugs::gradients_internal
