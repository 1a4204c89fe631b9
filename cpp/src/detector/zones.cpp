// Colour zones and blobs (docs/mark.md, "Colour zones"): every other column classified
// as top colour (red dominant), bottom colour (blue dominant) or neither; connected
// components of both masks; and the colour-score edge along a row the silhouette uses.
#include <algorithm>
#include <cmath>
#include <limits>

#include "detector/impl.hpp"

namespace formation {

void MarkDetector::Impl::find_blobs(const cv::Mat& mask, std::vector<Blob>& out) {
  out.clear();
  labeller_.label(mask, blob_stats_);
  for (const detail::BlobStats& st : blob_stats_) {
    if (st.area < 3) continue;
    Blob b;
    b.x0 = 2 * st.x0;  // the masks hold every other column
    b.x1 = 2 * st.x1;
    b.y0 = st.y0;
    b.y1 = st.y1;
    b.area = st.area;
    b.cx = 2 * st.cx + 0.5;
    b.cy = st.cy;
    out.push_back(b);
  }
  // A cluttered frame can hold hundreds of specks: keep the largest 64 (raster order
  // would drop the marks low in the image, whatever their size).
  if (out.size() > kMaxBlobs) {
    std::nth_element(out.begin(), out.begin() + kMaxBlobs, out.end(),
                     [](const Blob& a, const Blob& b) { return a.area > b.area; });
    out.resize(kMaxBlobs);
  }
}

// Colour classification on every other column (section 2): a pixel is "top colour"
// when R dominates with enough chroma, "bottom colour" when B does.
void MarkDetector::Impl::classify(const cv::Mat& bgr) {
  const int H = bgr.rows, W2 = bgr.cols / 2;
  mask_top.create(H, W2, CV_8U);
  mask_bottom.create(H, W2, CV_8U);
  const int min_chroma = cfg.min_chroma;
  const int dom = static_cast<int>(cfg.min_dominance * 256);
  // A pixel is a colour zone's when saturated (chroma >= min_chroma and >= 50 % of its
  // max) and its channel dominates (detail::classify_pixel): straight from the BGR rows
  // where the CPU has a kernel for that, else on the channel planes (cv::split is SIMD),
  // where the branch-free rule vectorises. validate() keeps both thresholds in its
  // 16-bit range.
  const uint16_t minc = static_cast<uint16_t>(min_chroma), dm = static_cast<uint16_t>(dom);
  if (detail::classify_bgr_row(bgr.ptr<uint8_t>(0), mask_top.ptr<uint8_t>(0), mask_bottom.ptr<uint8_t>(0), W2, minc, dm)) {
    for (int y = 1; y < H; ++y)
      detail::classify_bgr_row(bgr.ptr<uint8_t>(y), mask_top.ptr<uint8_t>(y), mask_bottom.ptr<uint8_t>(y), W2, minc, dm);
    return;
  }
  cv::split(bgr, planes_);
  for (int y = 0; y < H; ++y) {
    detail::classify_row(planes_[0].ptr<uint8_t>(y), planes_[1].ptr<uint8_t>(y), planes_[2].ptr<uint8_t>(y),
                         mask_top.ptr<uint8_t>(y), mask_bottom.ptr<uint8_t>(y), W2, minc, dm);
  }
}

// Sub-pixel position of the strongest gradient of the colour score along a row between
// u_from and u_to (sign +1: rising to the right). Returns NaN when none is clear.
double MarkDetector::Impl::row_edge(int v, double u_from, double u_to, int sign, bool use_red, bool smooth) const {
  const int W = img->cols;
  int a = std::max(1, static_cast<int>(std::floor(std::min(u_from, u_to))));
  int b = std::min(W - 2, static_cast<int>(std::ceil(std::max(u_from, u_to))));
  if (b - a < 2) return std::numeric_limits<double>::quiet_NaN();
  const uint8_t* p = img->ptr<uint8_t>(v);
  const uint8_t* pu = smooth && v > 0 ? img->ptr<uint8_t>(v - 1) : p;
  const uint8_t* pd = smooth && v + 1 < img->rows ? img->ptr<uint8_t>(v + 1) : p;
  auto one = [&](const uint8_t* q, int u) {
    const int bb = q[3 * u], gg = q[3 * u + 1], rr = q[3 * u + 2];
    const int s = use_red ? rr - std::max(gg, bb) : bb - std::max(gg, rr);
    return std::max(s, 0);
  };
  // Optionally the mean of three rows: the zone is tall enough and noise dominates.
  auto score = [&](int u) {
    return smooth ? (one(pu, u) + 2 * one(p, u) + one(pd, u)) * 0.25 : static_cast<double>(one(p, u));
  };
  double best = 0;
  int bi = -1;
  double prev = score(a - 1), cur = score(a);
  double peak = 0;
  for (int u = a; u <= b; ++u) {
    const double next = score(u + 1);
    const double g = sign * (next - prev) * 0.5;
    peak = std::max(peak, std::max(cur, next));
    if (g > best) {
      best = g;
      bi = u;
    }
    prev = cur;
    cur = next;
  }
  if (bi < 0 || best < 0.1 * peak || best < (smooth ? 4 : 5)) return std::numeric_limits<double>::quiet_NaN();
  // Parabola through the gradient at bi-1, bi, bi+1.
  auto grad = [&](int u) { return sign * (score(u + 1) - score(u - 1)) * 0.5; };
  if (bi - 1 < 1 || bi + 1 > W - 2) return bi;
  const double gm = grad(bi - 1), g0 = grad(bi), gp = grad(bi + 1);
  const double den = gm - 2 * g0 + gp;
  double off = den < 0 ? 0.5 * (gm - gp) / den : 0.0;
  off = std::clamp(off, -0.5, 0.5);
  return bi + off;
}

}  // namespace formation
