// Internal to ugs_gradients: the forward's blending replayed pixel by pixel,
// with each blended Gaussian's first-order derivatives at that pixel. For
// Jacobian work that must combine several Gaussians' derivatives within one
// pixel before squaring (the Fisher information over Scaffold-GS anchor
// features: an anchor's neural Gaussians share its feature), which the
// per-Gaussian sums of rasterizer_backward.cc cannot give.
//
// The replay is the forward's (rasterizer.cc BlendLanes) in the scalar
// instantiation of splat_math.h: the same IEEE operations on the same floats
// (this library is built with -ffp-contract=off), so the same footprint,
// 1/255, 1e-4 and 0.99 decisions and the same transmittances. The
// derivatives follow rasterizer_backward.cc's sweep (docs/fisher.md), except
// that each Gaussian's transmittance is the one the forward recorded rather
// than T_after / (1 - alpha).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "ugs/render/internal/tile_lists.h"

namespace ugs::gradients_internal {

// d alpha / d(mean x, mean y, conic a, b, c, opacity), ViewQuantity order.
inline constexpr int kNumAlphaSlopes = 6;

// One Gaussian blended into one pixel.
struct BlendedContribution {
  uint32_t position;  // in the tile's list: entries[offsets[tile] + position]
  uint32_t sorted;    // index into DepthSortedGaussians
  // h: alpha * d power / d(u, v, a, b, c), and exp(power) for the opacity;
  // all zero where alpha is capped at 0.99 (a constant there).
  float slope[kNumAlphaSlopes];
  float d_colour[3];    // d (sum_i w_i rgb_i + T_final bg) / d alpha = T (rgb - S_rgb)
  float d_depth_sum;    // d sum(w z) / d alpha = T (z - S_z)
  float d_weight_sum;   // d sum(w) / d alpha = T_final / (1 - alpha)
  float weight;         // w = alpha T = d composite / d (its colour or depth)
};

// One pixel's blend, contributions back to front (as the sweep finds them).
struct PixelBlend {
  int x = 0, y = 0;
  float final_transmittance = 1;
  float weight_sum = 0;  // sum(w), as the forward sums it
  float depth_sum = 0;   // sum(w z)
  std::span<const BlendedContribution> contributions;
};

// The derivative of one output channel of the pixel with respect to one
// Gaussian's view quantities q: g = d_alpha * h + weight * e_quantity
// (e: the unit vector of the channel's own quantity, its colour channel or
// its depth). Colour channels use the composite as is; the expected depth
// D / W uses d/d alpha = (dD - depth dW) / W and d/dz = w / W.
struct ChannelGradient {
  float d_alpha;
  float weight;
  int quantity;  // ViewQuantity: kViewRed + c, or kViewDepth
};

struct OutputChannels {
  bool rgb = true;
  bool depth = false;
  int count() const { return (rgb ? 3 : 0) + (depth ? 1 : 0); }
};

// Fills out[0 .. channels.count()) for contribution c of pixel p (colour
// channels first, then depth); p must have contributions (W > 0).
void ChannelGradients(const PixelBlend& p, const BlendedContribution& c, const OutputChannels& channels,
                      ChannelGradient* out);

// Replays tiles pixel by pixel with reusable working memory. Not
// thread-safe: one per thread.
class PixelBlendReplay {
 public:
  // Calls visit(pixel) for every image pixel of tile t, row by row, with its
  // contributions; background is the colour composite's (the options').
  template <class Visit>
  void ForEachPixel(const render_internal::ViewLists& view, int width, int height, int t, const float background[3],
                    Visit&& visit) {
    BeginTile(view, width, height, t);
    for (int y = y0_; y < y1_; ++y) {
      ForwardRow(view, y);
      for (int x = x0_; x < x1_; ++x) visit(Pixel(view, x, y, background));
    }
  }

 private:
  // What the forward blended at one pixel, front to back.
  struct Blended {
    uint32_t position;
    float alpha, transmittance, power;
  };
  void BeginTile(const render_internal::ViewLists& view, int width, int height, int t);
  // The forward over one row of the tile, 16 lanes at once as rasterizer.cc.
  void ForwardRow(const render_internal::ViewLists& view, int y);
  // The back-to-front sweep of one pixel of the current row.
  const PixelBlend& Pixel(const render_internal::ViewLists& view, int x, int y, const float background[3]);

  std::size_t begin_ = 0, end_ = 0;  // the tile's range of entries
  int x0_ = 0, y0_ = 0, x1_ = 0, y1_ = 0;
  std::vector<Blended> lanes_[render_internal::kTileSize];  // per column of the row
  float final_transmittance_[render_internal::kTileSize];
  float weight_sum_[render_internal::kTileSize];
  float depth_sum_[render_internal::kTileSize];
  std::vector<BlendedContribution> contributions_;
  PixelBlend pixel_;
};

}  // namespace ugs::gradients_internal
