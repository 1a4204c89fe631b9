// Suppression (docs/mark.md, "Suppression"): one detection per mark.
#include "detector/suppress.hpp"

#include <algorithm>

namespace formation::det {

void suppress(std::vector<Detection>& cand, std::vector<Detection>& out) {
  // The best quality first; a candidate whose box overlaps a kept one by more than
  // kSameMarkOverlap of the smaller box is the same mark.
  std::sort(cand.begin(), cand.end(), [](const Detection& a, const Detection& b) { return a.quality > b.quality; });
  for (const Detection& d : cand) {
    bool dup = false;
    for (const Detection& o : out) {
      const double inter = (d.box & o.box).area();
      if (inter > kSameMarkOverlap * std::min(d.box.area(), o.box.area())) dup = true;
    }
    if (!dup) out.push_back(d);
  }
}

}  // namespace formation::det
