#pragma once
// Image comparison metrics shared by tests and benchmarks. Images must have equal sizes (throws Error).
#include <cstddef>

#include "renderer/image/Film.h"

namespace lucent {

// sqrt(mean over pixels and channels of (a - b)^2 / (b^2 + 0.01)): the same relative measure as the
// film's error estimate (CONTRACT §4), with b the reference.
double relativeRmse(const Image& a, const Image& reference);
double rmse(const Image& a, const Image& b);
double maxAbsDiff(const Image& a, const Image& b);
// Mean over pixels of each channel, and of all channels.
DVec3 meanColor(const Image& img);
double meanValue(const Image& img);
// Pixels with at least one NaN/Inf channel.
std::size_t countNonFinite(const Image& img);

}  // namespace lucent
