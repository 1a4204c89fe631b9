#include "colour_blobs.hpp"

#include <algorithm>
#include <cstring>

namespace formation::detail {

void classify_row(const uint8_t* __restrict pb, const uint8_t* __restrict pg, const uint8_t* __restrict pr,
                  uint8_t* __restrict mt, uint8_t* __restrict mb, int n, uint16_t minc, uint16_t dom) {
  for (int x = 0; x < n; ++x) classify_pixel(pb[2 * x], pg[2 * x], pr[2 * x], minc, dom, mt + x, mb + x);
}

namespace {
using BgrRowFn = void (*)(const uint8_t*, uint8_t*, uint8_t*, int, uint16_t, uint16_t);
BgrRowFn resolve_bgr_row() noexcept {
#if defined(FORMATION_HAVE_X86_BGR_ROW)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2")) return classify_bgr_row_avx2;
#endif
  return nullptr;
}
const BgrRowFn chosen_bgr_row = resolve_bgr_row();
}  // namespace

const char* classify_kernel_name() noexcept { return chosen_bgr_row ? "avx2" : "split"; }

bool classify_bgr_row(const uint8_t* __restrict bgr, uint8_t* __restrict mt, uint8_t* __restrict mb, int n,
                      uint16_t minc, uint16_t dom) {
  if (!chosen_bgr_row) return false;
  chosen_bgr_row(bgr, mt, mb, n, minc, dom);
  return true;
}

int BlobLabeller::find_root(int i) {
  while (runs_[i].parent != i) {
    runs_[i].parent = runs_[runs_[i].parent].parent;  // path halving
    i = runs_[i].parent;
  }
  return i;
}

void BlobLabeller::unite(int a, int b) {
  a = find_root(a);
  b = find_root(b);
  if (a < b) runs_[b].parent = a;  // the root stays the blob's first run
  else if (b < a) runs_[a].parent = b;
}

void BlobLabeller::label(const cv::Mat& mask, std::vector<BlobStats>& out) {
  CV_Assert(mask.type() == CV_8U);
  out.clear();
  runs_.clear();
  const int H = mask.rows, W = mask.cols;
  int prev_begin = 0, prev_end = 0;  // the previous row's runs
  for (int y = 0; y < H; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    const int row_begin = static_cast<int>(runs_.size());
    int j = prev_begin;  // the first previous-row run that can still touch
    int x = 0;
    while (x < W) {
      // Skip empty stretches eight bytes at a time (most of a mask is empty).
      while (x + 8 <= W) {
        uint64_t w8;
        std::memcpy(&w8, m + x, 8);
        if (w8) break;
        x += 8;
      }
      while (x < W && !m[x]) ++x;
      if (x >= W) break;
      const int xs = x;
      while (x < W && m[x]) ++x;
      const int id = static_cast<int>(runs_.size());
      runs_.push_back({y, xs, x, id});
      // 8-connected to a previous-row run [ps, pe) when ps <= x and pe >= xs.
      while (j < prev_end && runs_[j].xe < xs) ++j;
      for (int k = j; k < prev_end && runs_[k].xs <= x; ++k) unite(k, id);
    }
    prev_begin = row_begin;
    prev_end = static_cast<int>(runs_.size());
  }
  // Roots are their blob's first run: blobs numbered in raster order of the first pixel.
  blob_of_.assign(runs_.size(), -1);
  for (size_t i = 0; i < runs_.size(); ++i) {
    const Run& rn = runs_[i];
    const int root = find_root(static_cast<int>(i));
    if (blob_of_[root] < 0) {
      blob_of_[root] = static_cast<int>(out.size());
      out.push_back({rn.xs, rn.y, rn.xe, rn.y + 1, 0, 0.0, 0.0});
    }
    BlobStats& b = out[blob_of_[root]];
    const int len = rn.xe - rn.xs;
    b.x0 = std::min(b.x0, rn.xs);
    b.x1 = std::max(b.x1, rn.xe);
    b.y1 = rn.y + 1;
    b.area += len;
    b.cx += 0.5 * (rn.xs + rn.xe - 1) * len;  // sums until the end
    b.cy += static_cast<double>(rn.y) * len;
  }
  for (BlobStats& b : out) {
    b.cx /= b.area;
    b.cy /= b.area;
  }
}

}  // namespace formation::detail
