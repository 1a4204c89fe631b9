#pragma once
// Suppression: one detection per mark among the candidates that measured.

#include <vector>

#include "detector/constants.hpp"
#include "formation/detector.hpp"

namespace formation::det {

//! Appends to `out` the candidates by falling quality, each unless its box overlaps one
//! kept before (`cand` is reordered).
void suppress(std::vector<Detection>& cand, std::vector<Detection>& out);

}  // namespace formation::det
