// Internal to the formats libraries: the one wording of a non-finite value
// in a named array, which every validation of stored parameters reports.
#pragma once

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

namespace ugs::formats_internal {

// "<name>[i] is <value>, not a finite number." for the first non-finite
// value; empty when every value is finite.
inline std::string FirstNonFinite(const std::string& name, const std::vector<float>& values) {
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      std::ostringstream out;
      out << name << "[" << i << "] is " << values[i] << ", not a finite number.";
      return out.str();
    }
  }
  return {};
}

}  // namespace ugs::formats_internal
