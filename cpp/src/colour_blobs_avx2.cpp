// Compiled with -mavx2 (cpp/CMakeLists.txt); called only when the CPU has it.
// detail::classify_bgr_row straight from interleaved pixels: the portable path splits the
// image into planes first (cv::split) because the classification vectorises only on
// contiguous channels, and with the even-column stride it still costs about 16
// instructions a pixel, split included. Here byte shuffles pick each even pixel's B, G
// and R out of 48 bytes into 16-bit lanes, eight pixels at a time, and the rule of
// classify_row runs on those lanes with the same integer operations, so the masks are the
// same to the bit (tests/cpp/test_colour_blobs.cpp).
#include <immintrin.h>

#include <array>
#include <cstdint>

#include "colour_blobs.hpp"

namespace formation::detail {

namespace {

// pshufb masks: for 48-byte chunk q (of three 16-byte loads) and channel c, 16-bit lane j
// takes byte 6 j + c (even pixel 2 j) when it lies in chunk q, else zero (0x80).
struct Shuffles {
  alignas(16) uint8_t m[3][3][16];  // [channel][chunk][byte]
};
constexpr Shuffles make_shuffles() {
  Shuffles s{};
  for (int c = 0; c < 3; ++c)
    for (int q = 0; q < 3; ++q)
      for (int j = 0; j < 8; ++j) {
        const int o = 6 * j + c;
        s.m[c][q][2 * j] = static_cast<uint8_t>(o / 16 == q ? o % 16 : 0x80);
        s.m[c][q][2 * j + 1] = 0x80;
      }
  return s;
}
constexpr Shuffles kShuffles = make_shuffles();

// Unsigned 16-bit a >= b, all ones or zero per lane.
inline __m128i ge_u16(__m128i a, __m128i b) { return _mm_cmpeq_epi16(_mm_max_epu16(a, b), a); }

inline __m128i channel(__m128i c0, __m128i c1, __m128i c2, int c) {
  const __m128i* m = reinterpret_cast<const __m128i*>(kShuffles.m[c]);
  return _mm_or_si128(_mm_or_si128(_mm_shuffle_epi8(c0, _mm_load_si128(m)), _mm_shuffle_epi8(c1, _mm_load_si128(m + 1))),
                      _mm_shuffle_epi8(c2, _mm_load_si128(m + 2)));
}

}  // namespace

void classify_bgr_row_avx2(const uint8_t* __restrict bgr, uint8_t* __restrict mt, uint8_t* __restrict mb, int n,
                           uint16_t minc, uint16_t dom) {
  const __m128i vminc = _mm_set1_epi16(static_cast<short>(minc)), vdom = _mm_set1_epi16(static_cast<short>(dom));
  int x = 0;
  // Eight even pixels span 16 pixels, 48 bytes: all inside the row while x + 8 <= n.
  for (; x + 8 <= n; x += 8) {
    const uint8_t* p = bgr + 6 * x;
    const __m128i c0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
    const __m128i c1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 16));
    const __m128i c2 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 32));
    const __m128i b = channel(c0, c1, c2, 0), g = channel(c0, c1, c2, 1), r = channel(c0, c1, c2, 2);
    const __m128i gb = _mm_max_epi16(g, b), gr = _mm_max_epi16(g, r);
    const __m128i mx = _mm_max_epi16(r, gb), mn = _mm_min_epi16(b, _mm_min_epi16(g, r));
    const __m128i chroma = _mm_sub_epi16(mx, mn);
    const __m128i lim = _mm_mullo_epi16(vdom, chroma);
    const __m128i sat = _mm_and_si128(ge_u16(chroma, vminc), ge_u16(_mm_add_epi16(chroma, chroma), mx));
    const __m128i is_r = _mm_cmpeq_epi16(r, mx);
    const __m128i is_b = _mm_andnot_si128(is_r, _mm_cmpeq_epi16(b, mx));
    const __m128i dom_r = ge_u16(_mm_slli_epi16(_mm_sub_epi16(r, gb), 8), lim);
    const __m128i dom_b = ge_u16(_mm_slli_epi16(_mm_sub_epi16(b, gr), 8), lim);
    const __m128i t = _mm_and_si128(sat, _mm_and_si128(is_r, dom_r));
    const __m128i u = _mm_and_si128(sat, _mm_and_si128(is_b, dom_b));
    // All-ones lanes pack to 0xFF (signed saturation of -1), zero lanes to 0.
    _mm_storel_epi64(reinterpret_cast<__m128i*>(mt + x), _mm_packs_epi16(t, t));
    _mm_storel_epi64(reinterpret_cast<__m128i*>(mb + x), _mm_packs_epi16(u, u));
  }
  for (; x < n; ++x) classify_pixel(bgr[6 * x], bgr[6 * x + 1], bgr[6 * x + 2], minc, dom, mt + x, mb + x);
}

}  // namespace formation::detail
