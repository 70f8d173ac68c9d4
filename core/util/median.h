// The median of a sample, shared by the benchmarks (median step and window times) and the
// semantic-gesture detector (median joint speed).
#pragma once

#include <vector>

namespace llanim {

// The middle value; the mean of the two middle values for an even count; NaN when `v` is empty.
double median(std::vector<double> v);

}  // namespace llanim
