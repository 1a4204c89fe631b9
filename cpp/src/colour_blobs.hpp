#pragma once
//! @file colour_blobs.hpp
//! Internal to the detector (not installed): the colour classification of a row and the
//! 8-connected labelling of a mask, single-threaded (the detector is one core's work;
//! cv::connectedComponentsWithStats runs a parallel version when OpenCV has threads).
#include <algorithm>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace formation::detail {

//! The colour rule of one pixel: *mt = 255 where it is top colour (saturated: chroma >=
//! minc and chroma * 2 >= max; red is the max and (r - max(g, b)) * 256 >= dom * chroma),
//! *mb = 255 where it is bottom colour (the same with blue, red not the max), else 0.
//! Requires minc <= 256 and dom <= 256 (every product then fits 16 bits).
//! Branch-free so that the loops over it vectorise (about 4x the per-pixel branches): max
//! and min in 8 bits (SSE2 has them for bytes only), products in 16, all-ones 16-bit masks
//! combined bitwise (the vectoriser takes no mixed-width conditionals).
//! constexpr so that a test evaluates it at compile time, where undefined behaviour is an
//! error: the differences are taken modulo 2^16 before the shift (a negative int shifted
//! left, as r - max(g, b) < 0 was, is undefined in C++17; UBSan found it, fuzz/).
constexpr void classify_pixel(uint8_t b, uint8_t g, uint8_t r, uint16_t minc, uint16_t dom, uint8_t* mt, uint8_t* mb) {
  const uint8_t gb = std::max(g, b), gr = std::max(g, r);
  const uint8_t mx = std::max(r, gb), mn = std::min(b, std::min(g, r));
  const uint16_t chroma = static_cast<uint16_t>(mx - mn);
  const uint16_t lim = static_cast<uint16_t>(dom * chroma);
  const uint16_t m16 = mx, r16 = r, b16 = b;
  const uint16_t sat = static_cast<uint16_t>(-static_cast<uint16_t>(chroma >= minc) &
                                             -static_cast<uint16_t>(static_cast<uint16_t>(2 * chroma) >= m16));
  const uint16_t is_r = static_cast<uint16_t>(-static_cast<uint16_t>(r16 == m16));
  const uint16_t is_b = static_cast<uint16_t>(~is_r & -static_cast<uint16_t>(b16 == m16));
  const uint16_t dom_r = static_cast<uint16_t>(-static_cast<uint16_t>(static_cast<uint16_t>(static_cast<uint16_t>(r16 - gb) << 8) >= lim));
  const uint16_t dom_b = static_cast<uint16_t>(-static_cast<uint16_t>(static_cast<uint16_t>(static_cast<uint16_t>(b16 - gr) << 8) >= lim));
  *mt = static_cast<uint8_t>(sat & is_r & dom_r);
  *mb = static_cast<uint8_t>(sat & is_b & dom_b);
}

//! Colour zone masks of one row's even pixels x = 0, 2, 4, ... (n of them) from full-width
//! B, G and R planes (classify_pixel).
void classify_row(const uint8_t* __restrict pb, const uint8_t* __restrict pg, const uint8_t* __restrict pr,
                  uint8_t* __restrict mt, uint8_t* __restrict mb, int n, uint16_t minc, uint16_t dom);

//! The same masks straight from one row of interleaved B, G, R pixels (at least 2 n of
//! them), where this CPU has a kernel for it (x86-64 with AVX2: colour_blobs_avx2.cpp).
//! Returns false, writing nothing, where it has none: then split the image and use
//! classify_row.
bool classify_bgr_row(const uint8_t* __restrict bgr, uint8_t* __restrict mt, uint8_t* __restrict mb, int n,
                      uint16_t minc, uint16_t dom);
//! "avx2" where classify_bgr_row has a kernel on this CPU, else "split".
const char* classify_kernel_name() noexcept;
#if defined(__x86_64__) && defined(__GNUC__)
#define FORMATION_HAVE_X86_BGR_ROW 1
//! The AVX2 kernel behind it (call it only when the CPU has AVX2).
void classify_bgr_row_avx2(const uint8_t* __restrict bgr, uint8_t* __restrict mt, uint8_t* __restrict mb, int n,
                           uint16_t minc, uint16_t dom);
#endif

//! One 8-connected component of a mask, in mask pixels.
struct BlobStats {
  int x0, y0, x1, y1;  //!< bounding box, inclusive-exclusive
  int area;            //!< pixels
  double cx, cy;       //!< centroid
};

//! Run-length labelling with union-find. Components come in raster order of their first
//! pixel (as OpenCV's SAUF labels); the buffers are kept between calls.
class BlobLabeller {
 public:
  //! The components of `mask` (CV_8U, nonzero = set) into `out` (cleared first).
  void label(const cv::Mat& mask, std::vector<BlobStats>& out);

 private:
  struct Run {
    int y, xs, xe, parent;  // row y, pixels [xs, xe)
  };
  int find_root(int i);
  void unite(int a, int b);
  std::vector<Run> runs_;
  std::vector<int> blob_of_;
};

}  // namespace formation::detail
