#pragma once
//! @file colour_blobs.hpp
//! Internal to the detector (not installed): the colour classification of a row and the
//! 8-connected labelling of a mask, single-threaded (the detector is one core's work;
//! cv::connectedComponentsWithStats runs a parallel version when OpenCV has threads).
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace formation::detail {

//! Colour zone masks of one row's even pixels x = 0, 2, 4, ... (n of them) from full-width
//! B, G and R planes: mt[i] = 255 where pixel 2i is top colour (saturated: chroma >= minc
//! and chroma * 2 >= max; red is the max and (r - max(g, b)) * 256 >= dom * chroma),
//! mb[i] = 255 where it is bottom colour (the same with blue, red not the max), else 0.
//! Requires minc <= 256 and dom <= 256 (every product then fits 16 bits).
void classify_row(const uint8_t* __restrict pb, const uint8_t* __restrict pg, const uint8_t* __restrict pr,
                  uint8_t* __restrict mt, uint8_t* __restrict mb, int n, uint16_t minc, uint16_t dom);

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
