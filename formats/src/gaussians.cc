#include "ugs/formats/gaussians.h"

#include <cmath>
#include <sstream>

#include "ply_header.h"

namespace ugs {
namespace {

// Arrays this large get fresh memory advised for huge pages before they are
// zero-filled (see ply::AdviseHugePages: page faults dominate loading).
constexpr std::size_t kHugePageArrayBytes = std::size_t{4} << 20;

void AssignZeros(std::vector<float>& array, std::size_t count) {
  if (count * sizeof(float) >= kHugePageArrayBytes && array.capacity() < count) {
    std::vector<float>().swap(array);  // drop the old block so that reserve gets untouched memory
    array.reserve(count);
    ply::AdviseHugePages(array.data(), count * sizeof(float));
  }
  array.assign(count, 0.0f);
}

struct NamedArray {
  const char* name;
  const std::vector<float>* values;
  std::size_t per_gaussian;
};

std::string SizeMismatch(const NamedArray& array, std::size_t n) {
  std::ostringstream out;
  out << array.name << " holds " << array.values->size() << " values but " << n
      << " Gaussians need " << n * array.per_gaussian << ".";
  return out.str();
}

std::string NonFinite(const NamedArray& array, std::size_t index) {
  std::ostringstream out;
  out << array.name << "[" << index << "] (Gaussian " << index / array.per_gaussian << ") is "
      << (*array.values)[index] << ", not a finite number.";
  return out.str();
}

}  // namespace

void GaussianCloud::resize(std::size_t n) {
  const std::size_t k = static_cast<std::size_t>(num_sh_coefficients());
  // assign rather than resize: the contract is all-zero values, also for
  // entries that existed before.
  AssignZeros(means, 3 * n);
  AssignZeros(log_scales, 3 * n);
  AssignZeros(rotations, 4 * n);
  AssignZeros(opacity_logits, n);
  AssignZeros(sh, n * k * 3);
}

std::string GaussianCloud::Validate() const {
  if (sh_degree < 0 || sh_degree > 3) {
    return "sh_degree is " + std::to_string(sh_degree) + ", outside 0..3.";
  }
  const std::size_t n = size();
  const NamedArray arrays[] = {
      {"means", &means, 3},
      {"log_scales", &log_scales, 3},
      {"rotations", &rotations, 4},
      {"opacity_logits", &opacity_logits, 1},
      {"sh", &sh, static_cast<std::size_t>(num_sh_coefficients()) * 3},
  };
  for (const NamedArray& array : arrays) {
    if (array.values->size() != n * array.per_gaussian) return SizeMismatch(array, n);
  }
  for (const NamedArray& array : arrays) {
    for (std::size_t i = 0; i < array.values->size(); ++i) {
      if (!std::isfinite((*array.values)[i])) return NonFinite(array, i);
    }
  }
  return {};
}

std::size_t GaussianCloud::ByteSize() const {
  return sizeof(float) *
         (means.size() + log_scales.size() + rotations.size() + opacity_logits.size() + sh.size());
}

}  // namespace ugs
