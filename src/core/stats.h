// Small order statistics shared by the solvers.
#pragma once

#include <algorithm>
#include <vector>

namespace gth {

// The upper median (element n/2 of the sorted values; no averaging, so it is one of the values),
// 0 for an empty list. Takes a copy: nth_element reorders it.
inline double UpperMedian(std::vector<double> values) {
  if (values.empty()) return 0;
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  return values[mid];
}

}  // namespace gth
