// The Gaussian map as stored: raw, pre-activation parameters (the INRIA 3DGS
// convention), structure-of-arrays so that readers fill and the renderer reads
// contiguous memory.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace ugs {

// Spherical-harmonics zeroth-band constant (3DGS): colour = 0.5 + kShC0 * f_dc.
inline constexpr double kShC0 = 0.28209479177387814;

inline constexpr int NumShCoefficients(int sh_degree) {
  return (sh_degree + 1) * (sh_degree + 1);
}

struct GaussianCloud {
  int sh_degree = 0;  // 0..3

  // Per Gaussian i (N = size()):
  std::vector<float> means;           // 3N: x y z, world frame.
  std::vector<float> log_scales;      // 3N: scale = exp(log_scale).
  std::vector<float> rotations;       // 4N: quaternion w x y z, not normalised.
  std::vector<float> opacity_logits;  // N: opacity = sigmoid(logit).
  // N * K * 3 with K = NumShCoefficients(sh_degree), coefficient-major per
  // Gaussian: sh[(i * K + k) * 3 + c]. k = 0 is the DC term (f_dc_c); k >= 1
  // are the 3DGS f_rest bands (f_rest stored channel-major in the PLY).
  std::vector<float> sh;

  std::size_t size() const { return opacity_logits.size(); }
  int num_sh_coefficients() const { return NumShCoefficients(sh_degree); }

  // Allocates every array for n Gaussians (values zero).
  void resize(std::size_t n);

  // Empty string when every array has the size size() implies, sh_degree is in
  // 0..3 and every value is finite; otherwise a sentence naming the first
  // offending array, index and value.
  std::string Validate() const;

  // Bytes held by the parameter arrays.
  std::size_t ByteSize() const;
};

}  // namespace ugs
