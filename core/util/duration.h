// Durations for progress lines (training ETA, text-feature extraction ETA).
#pragma once

#include <string>

namespace llanim {

// "42s", "3m07s", "2h05m" (rounded to the second); "?" for a negative or non-finite value.
std::string format_duration(double seconds);

}  // namespace llanim
