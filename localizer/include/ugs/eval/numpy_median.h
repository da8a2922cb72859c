// numpy's median, which GS-CPR's and ACE's
// scripts report (the mean of the two middle values for an even count;
// infinities sort last; infinite for no values).
#pragma once

#include <algorithm>
#include <limits>
#include <vector>

namespace ugs {

inline double NumpyMedian(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::infinity();
  const std::size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  const double upper = values[mid];
  if (values.size() % 2 == 1) return upper;
  const double lower = *std::max_element(values.begin(), values.begin() + mid);
  return 0.5 * (lower + upper);
}

}  // namespace ugs
