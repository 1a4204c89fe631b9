// Identity-mark detector (paper section IV, Fig. 5): colour zones -> candidates ->
// per-column profiles along the cylinder's vertical lines -> ring code, distance,
// bearing, azimuth. The maths is in docs/mark.md; section numbers below refer to it.
#include "formation/detector.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>

#include "colour_blobs.hpp"
#include "detector_kernel.hpp"
#include "formation/types.hpp"

namespace formation {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTau = 2.0 * kPi;
constexpr int kMaxColumns = 48;
constexpr int kMaxSamples = 320;
constexpr size_t kMaxBlobs = 64;  // colour blobs per zone and frame

// Red and blue chroma of a BGR pixel: the channel's lead over the larger of the others.
int red_chroma(const uint8_t* p) { return std::max(0, p[2] - std::max(p[0], p[1])); }
int blue_chroma(const uint8_t* p) { return std::max(0, p[0] - std::max(p[1], p[2])); }
// Luma (0.299 R + 0.587 G + 0.114 B) of a BGR pixel.
float luma_of(const uint8_t* p) { return 0.114f * p[0] + 0.587f * p[1] + 0.299f * p[2]; }

double wrap2pi(double a) {
  a = std::fmod(a, kTau);
  if (a < 0) a += kTau;
  if (a >= kTau) a -= kTau;
  return a;
}

double wrappi(double a) {
  a = wrap2pi(a);
  return a > kPi ? a - kTau : a;
}

using kernel::bounded_fit_residual;  // detector_kernel.hpp: the codeword fit of both ring models

struct Blob {
  int x0, y0, x1, y1;  // full-resolution, inclusive-exclusive
  int area;
  double cx, cy;
};

// One vertical line of the cylinder sampled into a profile (section 3).
struct Column {
  double x_n = 0;      // normalised undistorted x of the line
  double theta = 0;    // [rad] its horizontal angle, image-right positive
  double psi = 0;      // [rad] surface angle from the facing point, viewer's right positive
  bool valid = false;
  int n = 0;           // samples
  double y0 = 0, dy = 0;  // sample i is at normalised y0 + i*dy
  float lum[kMaxSamples];   // luma: the (dark) colour zones and the black print are below half
  float red[kMaxSamples];   // R - max(G, B)
  float blue[kMaxSamples];  // B - max(G, R)
  // Vertical mapping y_n = a + b * Y (Y: fraction of the mark height from the top).
  double a = 0, b = 0;
  double lo = 0, hi = 0, thr = 0;  // luminance levels in the ring region
  double f_coarse = -1, f_fine = -1;
  double zone_px = 0;  // [px] mark height at this column
  double rho = 0;      // [m] horizontal range to the surface point of this line
  double fit_rms = 1;  // misfit of the decoded codeword's rings, relative to their contrast
};

}  // namespace

struct MarkDetector::Impl {
  Camera cam;
  MarkSpec spec;
  DetectorConfig cfg;
  double last_time = 0;
  cv::Mat mask_top, mask_bottom;
  detail::BlobLabeller labeller_;
  std::vector<detail::BlobStats> blob_stats_;
  cv::Mat planes_[3];  // classify(): the image's B, G and R planes
  std::vector<Blob> tops, bottoms;
  std::vector<char> used_bottom;
  std::vector<char> pair_measured;  // [top * bottoms + bottom]: measured as a regular pair
  // measure() with the columns' own vertical mappings on a far mark (joint_off_), and a
  // far read of some pass of the candidate that failed on the joint mapping (far_retry_).
  bool joint_off_ = false, far_retry_ = false;
  bool merged_seed_ = false;  // measure() of a seed from overlapping merged zones
  // Extents that failed in this frame. A mark's red and blue blobs seed up to three
  // candidates (the pair, and each blob alone with its partner placed), and the extent
  // along the central column is the same for all whose centres round to one column:
  // everything measure() does after the extent depends on that column, the two colour
  // edges and the pass (merged seed, joint mapping), so such a candidate fails again.
  struct FailedExtent {
    int uc;
    double v_rb, v_bt;
    bool merged, joint_off, far_retry;
  };
  std::vector<FailedExtent> failed_extents_;
  std::vector<Column> cols;
  // cols of a first pass, kept while measure() tries a second one with forced limbs (which
  // lays its own columns): the first pass goes on with them if the second fails.
  std::vector<Column> cols_first_;
  std::vector<Detection> cand;
  const cv::Mat* img = nullptr;
  std::array<int, 32> rejects{};
  bool debug_ = std::getenv("FORMATION_MARK_DEBUG") != nullptr;  // per reason, since construction (tuning aid)

  std::vector<std::array<uint8_t, MarkSpec::kRings>> codebook_;
  static constexpr int kAlphas = 4;  // blur leak 0, 0.1, 0.2, 0.3 into each neighbour ring
  static constexpr double kAlphaStep = 0.1;
  struct Model {
    double pred[MarkSpec::kRings];
    double sp, spp, inv_den;
  };
  std::vector<Model> models_;
  // The leak model's fit of codeword cid at leak level ai, given the reads' sums sv, svv
  // and their product svp with its prediction.
  double leak_residual(int cid, int ai, double svp, double sv, double svv) const {
    constexpr double n = MarkSpec::kRings;
    const Model& mdl = models_[cid * kAlphas + ai];
    return bounded_fit_residual((n * svp - mdl.sp * sv) * mdl.inv_den, n, sv, svv, mdl.sp, mdl.spp, svp);
  }
  // The same sums per leak level over all codewords (kernel::CodeFitArgs), and the leak's
  // coefficients 2 (1 - 2 alpha) and 2 alpha.
  std::vector<double> fit_sp_, fit_spp_, fit_inv_den_;
  double fit_cb_[kAlphas], fit_cn_[kAlphas];
  static constexpr int kLoRings = 7;  // decode tables: rings 0-6 and 7-12
  static constexpr int kCodes = MarkSpec::kMaxId + 1;
  static_assert(kCodes % kernel::kCodeBlock == 0, "the codeword tables need no padding");
  std::vector<uint16_t> code_mask_;  // bit k: ring k of the codeword is black
  // The far-mark ring model (section 5): a pixel row's response to the print above an
  // image row y is edge_cdf(row - y), the integral of a 1 px box (the pixel) blurred by
  // a Gaussian; tabulated for a few blur levels over +-kEdgeHalf px in 1/kEdgeSteps px.
  static constexpr int kSigmas = 4;
  static constexpr double kSigmaPx[kSigmas] = {0.4, 0.55, 0.7, 0.85};
  static constexpr double kEdgeHalf = 4.5;
  // A far read whose registration search fell short of the margin stands only on a far
  // model fit this clear (its usual bar: min_id_margin and max_id_rms).
  static constexpr double kLooseFarMargin = 0.15;
  static constexpr double kLooseFarRms = 0.12;
  static constexpr double kFrameWhite = 0.3;   // a frame ring this white: the registration is off
  static constexpr double kGuardDark = -0.8;   // a guard this dark: the rings are a ring off
  static constexpr double kMaxWhiteChroma = 0.45;  // chroma / luma of the print's white rings (section 5)
  // Chroma / luma of colour print at least (section 3): white print under coloured light
  // reads 0.1-0.2, a colour zone 1 or more.
  static constexpr float kPrintSaturation = 0.5f;
  static constexpr double kTightPitchPx = 1.2;  // [px] rings this small need kLooseFarMargin
  // One vertical mapping for the columns of a far mark (section 4): rings under this many
  // pixels, and the colour edges' mean within this many samples of their median.
  static constexpr double kJointRingPx = 2.5, kJointWindow = 1.5;
  // A lone zone's partner from a colour run in its central column: tried when the mark it
  // makes is at least kLoneNarrow and at most kLoneTaller times as tall as the zone's
  // width says (a dim zone's chroma fades before the limbs: its blob is narrow; a 3.1 m
  // mark in a dim room had a blue blob 16 px wide under a 34 px mark, and no red blob).
  // On 30,000 cached frames (seeds 2025-2027): 11 / 9 / 12 more unoccluded marks read
  // within 4 m, no wrong ID or false detection, for 8 % more time per frame (1.88 ->
  // 2.03 ms, the best of 3 runs in separate processes): the failing tries on clutter run
  // the far search. Dropped once for that cost; back since the ring reads and the
  // azimuth fit lost their divisions and calls (12-15 % of the frame time).
  static constexpr double kLoneNarrow = 1.2, kLoneTaller = 3.2;
  // A limb's profile is notched (section 6) when it comes back by more than kNotch of its
  // step within 2 px of dipping: then the limb scan's axis lies off that side. Only
  // on marks at least kNotchWidthPx wide (within about 3 m): the square root that makes
  // the notch is a near mark's (at 3.7-3.8 m the steps moved 4 reads by 0.01-0.03 deg,
  // two of them the wrong way).
  static constexpr double kNotch = 0.2, kNotchWidthPx = 35.0;
  // The coded fine zone's fraction at 7.5 deg knots: every slope of the pattern starts on
  // one, so interpolating them is exact, and inline (the azimuth fit evaluates it ~10^4
  // times per mark: 7 % of the frame time as a call).
  static constexpr int kFineKnots = 48;
  bool fine_table_ = false;
  double fine_knot_[kFineKnots + 1] = {};
  double fine_at(double a) const {
    if (!fine_table_) return fine_fraction(spec, a);
    double x = a * (kFineKnots / kTau);
    x -= kFineKnots * std::floor(x / kFineKnots);
    const int i = std::min(static_cast<int>(x), kFineKnots - 1);
    return fine_knot_[i] + (x - i) * (fine_knot_[i + 1] - fine_knot_[i]);
  }
  static constexpr int kEdgeSteps = 64;
  std::vector<double> edge_cdf_[kSigmas];
  double edge_cdf(int si, double x) const {
    if (x <= -kEdgeHalf) return 0.0;
    if (x >= kEdgeHalf) return 1.0;
    const double t = (x + kEdgeHalf) * kEdgeSteps;
    const int i = static_cast<int>(t);
    const double* e = edge_cdf_[si].data();
    return e[i] + (t - i) * (e[i + 1] - e[i]);
  }

  Impl(const Camera& c, const MarkSpec& s, const DetectorConfig& k) : cam(c), spec(s), cfg(k) {
    for (int id = 0; id <= MarkSpec::kMaxId; ++id) {
      codebook_.push_back(mark_rings(id));
      uint16_t mask = 0;
      for (int k = 0; k < MarkSpec::kRings; ++k) mask |= static_cast<uint16_t>(codebook_.back()[k] ? 1u << k : 0u);
      code_mask_.push_back(mask);
    }
    // Predicted normalised ring samples of every codeword for a few blur leak levels.
    models_.resize(codebook_.size() * kAlphas);
    for (size_t id = 0; id < codebook_.size(); ++id)
      for (int ai = 0; ai < kAlphas; ++ai) {
        const double alpha = kAlphaStep * ai;
        const auto& c = codebook_[id];
        Model& m = models_[id * kAlphas + ai];
        double sp = 0, spp = 0;
        for (int k = 0; k < MarkSpec::kRings; ++k) {
          const double left = k > 0 ? c[k - 1] : 0.0, right = k + 1 < MarkSpec::kRings ? c[k + 1] : 0.0;
          m.pred[k] = 1.0 - 2.0 * ((1 - 2 * alpha) * c[k] + alpha * (left + right));
          sp += m.pred[k];
          spp += m.pred[k] * m.pred[k];
        }
        m.sp = sp;
        m.spp = spp;
        const double den = MarkSpec::kRings * spp - sp * sp;
        m.inv_den = den > 1e-9 ? 1.0 / den : 0.0;
      }
    fit_sp_.resize(kAlphas * kCodes);
    fit_spp_.resize(kAlphas * kCodes);
    fit_inv_den_.resize(kAlphas * kCodes);
    for (int ai = 0; ai < kAlphas; ++ai) {
      const double alpha = kAlphaStep * ai;
      fit_cb_[ai] = 2.0 * (1.0 - 2.0 * alpha);
      fit_cn_[ai] = 2.0 * alpha;
      for (int id = 0; id < kCodes; ++id) {
        const Model& m = models_[id * kAlphas + ai];
        fit_sp_[ai * kCodes + id] = m.sp;
        fit_spp_[ai * kCodes + id] = m.spp;
        fit_inv_den_[ai * kCodes + id] = m.inv_den;
      }
    }
    // Box (-1/2, 1/2) * N(0, sigma): its CDF at x is sigma (psi((x + 1/2) / sigma) -
    // psi((x - 1/2) / sigma)), psi(z) = z Phi(z) + phi(z).
    for (int si = 0; si < kSigmas; ++si) {
      const double sg = kSigmaPx[si];
      auto psi = [](double z) { return z * 0.5 * std::erfc(-z / std::sqrt(2.0)) + std::exp(-0.5 * z * z) / std::sqrt(2.0 * kPi); };
      edge_cdf_[si].resize(2 * static_cast<int>(kEdgeHalf * kEdgeSteps) + 2);
      for (size_t i = 0; i < edge_cdf_[si].size(); ++i) {
        const double x = -kEdgeHalf + static_cast<double>(i) / kEdgeSteps;
        edge_cdf_[si][i] = sg * (psi((x + 0.5) / sg) - psi((x - 0.5) / sg));
      }
    }
    if (s.azimuth_design == AzimuthDesign::Coded) {
      fine_table_ = true;
      for (int j = 0; j <= kFineKnots; ++j) fine_knot_[j] = fine_fraction(s, kTau * j / kFineKnots);
    }
    cols.resize(kMaxColumns);
    cols_first_.resize(kMaxColumns);
    tops.reserve(64);
    bottoms.reserve(64);
    cand.reserve(16);
  }

  // Bilinear sample of pixel (u, v) -> B, G, R; false when outside the image.
  bool bilinear(double u, double v, float c[3]) const {
    const int W = img->cols, H = img->rows;
    if (!(u >= 0 && v >= 0 && u <= W - 1.001 && v <= H - 1.001)) return false;
    const int iu = static_cast<int>(u), iv = static_cast<int>(v);
    const float fu = static_cast<float>(u - iu), fv = static_cast<float>(v - iv);
    const uint8_t* p0 = img->ptr<uint8_t>(iv) + 3 * iu;
    const uint8_t* p1 = img->ptr<uint8_t>(iv + 1) + 3 * iu;
    for (int k = 0; k < 3; ++k) {
      const float t = p0[k] + fu * (p0[k + 3] - p0[k]);
      const float bt = p1[k] + fu * (p1[k + 3] - p1[k]);
      c[k] = t + fv * (bt - t);
    }
    return true;
  }
  // Luma: the only full-resolution signal of a JPEG (4:2:0 halves the chroma, and a
  // per-channel value bleeds red into the white below the coarse edge).
  static float luma(const float c[3]) { return 0.114f * c[0] + 0.587f * c[1] + 0.299f * c[2]; }
  // The pixel's luma, red and blue chroma.
  bool sample(double u, double v, float* lum, float* red, float* blue) const {
    float c[3];
    if (!bilinear(u, v, c)) return false;
    *lum = luma(c);
    *red = c[2] - std::max(c[0], c[1]);
    *blue = c[0] - std::max(c[1], c[2]);
    return true;
  }
  // Its luma alone (the limb scans read only luma: a tenth of the frame time).
  bool sample_luma(double u, double v, float* lum) const {
    float c[3];
    if (!bilinear(u, v, c)) return false;
    *lum = luma(c);
    return true;
  }

  void find_blobs(const cv::Mat& mask, std::vector<Blob>& out) {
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
  void classify(const cv::Mat& bgr) {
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
  double row_edge(int v, double u_from, double u_to, int sign, bool use_red, bool smooth = false) const {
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

  // `forced`: limb angles (left, right) to use instead of measuring the silhouette: the
  // second pass of a candidate whose silhouette disagreed with its height (section 6).
  // forced: limbs to lay the columns on (a second pass); limbs_verified: they are a luma
  // pair that agreed with the rings' distance, so the outer columns need not vouch for them.
  bool measure(const Blob& T, const Blob& B, Detection& det, const double* forced = nullptr, bool limbs_verified = false);
  // measure() of a candidate, and once more without the joint vertical mapping of far
  // marks (section 4) when a pass failed on the code with it. The joint mapping reads more
  // far marks than the columns' own edges do, but not all of those: on 30,000 cached
  // frames (seeds 2025-2027) it gained 71-118 reads and lost 36-43. The second try takes
  // many of those back: on the six fresh seeds 2028-2033 (15,000 frames), 20 more marks
  // within 4 m (3 / 3 / 4 / 4 / 2 / 4), none lost, no wrong ID and no false detection.
  // The cost is a second measure of the far candidates that fail on the code, clutter
  // mostly: 9.6 % more instructions per frame on bench_mark.py's rooms, paid for by the
  // vectorised codeword fits and the inline projection (the build before: 13.69 M
  // instructions per frame; this one 13.14 M).
  bool measure_candidate(const Blob& T, const Blob& B, Detection& det) {
    far_retry_ = false;
    if (measure(T, B, det)) return true;
    if (!far_retry_) return false;
    joint_off_ = true;
    const bool ok = measure(T, B, det);
    joint_off_ = false;
    return ok;
  }
  void detect(const cv::Mat& bgr, std::vector<Detection>& out);
};

// Silhouette, columns, code, distance and azimuth of one candidate (sections 3-6).
bool MarkDetector::Impl::measure(const Blob& T, const Blob& B, Detection& det, const double* forced, bool limbs_verified) {
  const MarkSpec& s = spec;
  const double r = s.radius_m, Hm = s.height_m;
  // The extent (section 4) of a first pass, once measured: a failure is kept for the
  // candidates after it (failed_extents_).
  FailedExtent extent{-1, 0.0, 0.0, merged_seed_, joint_off_, false};
  auto reject = [&](int why) {
    ++rejects[std::min(why, 31)];
    if (extent.uc >= 0 && why != 31) {
      extent.far_retry = far_retry_;
      failed_extents_.push_back(extent);
    }
    if (debug_)
      std::fprintf(stderr, "reject %d: top [%d,%d]x[%d,%d] bottom [%d,%d]x[%d,%d]%s\n", why, T.x0, T.x1, T.y0, T.y1, B.x0,
                   B.x1, B.y0, B.y1, forced ? " (second pass)" : "");
    return false;
  };
  // --- Vertical extent (section 4) along the seed's central pixel column: the inner
  // edges of both colour zones (red -> black, black -> blue) do not depend on the ID. ---
  const int W = img->cols, Hh = img->rows;
  if (debug_)
    std::fprintf(stderr, "measure: top [%d,%d]x[%d,%d] bottom [%d,%d]x[%d,%d]%s\n", T.x0, T.x1, T.y0, T.y1, B.x0, B.x1, B.y0, B.y1,
                 joint_off_ ? " (own edges)" : "");
  const double h_seed = B.y1 - T.y0;
  const int uc = static_cast<int>(std::lround(0.5 * (T.cx + B.cx)));
  if (uc < 2 || uc > W - 3) return reject(17);
  const int v_from = std::max(1, static_cast<int>(T.y0 - 0.25 * h_seed) - 2);
  const int v_to = std::min(Hh - 2, static_cast<int>(T.y0 + 1.35 * h_seed) + 2);
  if (v_to - v_from < 8) return reject(18);
  float rs[4096], bs[4096], ls[4096];
  const int nv = std::min(4096, v_to - v_from + 1);
  for (int i = 0; i < nv; ++i) {
    const uint8_t* p = img->ptr<uint8_t>(v_from + i) + 3 * (uc - 1);
    float ra = 0, ba = 0, la = 0;
    for (int k = 0; k < 3; ++k, p += 3) {
      ra += red_chroma(p);
      ba += blue_chroma(p);
      la += luma_of(p);
    }
    rs[i] = ra / 3;
    bs[i] = ba / 3;
    ls[i] = la / 3;
  }
  // A colour plateau: at least the dominance share of the minimum chroma.
  const float min_plateau = static_cast<float>(cfg.min_dominance * cfg.min_chroma);
  // The maximum of one run of plateau samples in [i0, i1]: the last run (lowest) or the
  // first. The mark's red zone is the lowest red above its rings, and its blue the
  // highest below them: a zone that merged with a background of its colour (or of
  // orange, which is red too) brings other runs into the seed's rows.
  // A run counts when its peak is at least half the window's: JPEG's chroma leaves weak
  // blips of colour in the black print.
  auto plateau_run = [&](const float* x, int i0, int i1, bool last, float* peak) {
    float top = 0;
    for (int i = i0; i <= i1; ++i) top = std::max(top, x[i]);
    const float lim = std::max(min_plateau, 0.5f * top);
    int best = -1, cur = -1;
    float pk = 0;
    for (int i = i0; i <= i1 + 1; ++i) {
      if (i <= i1 && x[i] >= lim) {
        if (cur < 0 || x[i] > x[cur]) cur = i;
        continue;
      }
      if (cur < 0) continue;  // end of a run
      best = cur;
      pk = x[cur];
      cur = -1;
      if (!last) break;
    }
    *peak = pk;
    return best;
  };
  float pr = 0;
  const int red_pad = static_cast<int>(0.06 * h_seed) + 1;
  const int ir = plateau_run(rs, std::max(0, T.y0 - red_pad - v_from), std::min(nv - 1, T.y1 + red_pad - v_from), true, &pr);
  if (ir < 0) return reject(19);
  // The half crossing from a zone's peak towards the rings (dir +1: down from the red
  // peak, -1: up from the blue one), in samples; -1: none before `stop`.
  // A zone merged with a brighter background of its colour (a light blue box right below
  // the mark, a red one behind it): the run's peak is the background's, its half level
  // falls where background meets zone, and the zone's own plateau lies past it (a 1.21 m
  // mark's blue top 7 px low, its code unreadable). The samples right past that
  // crossing that read a quarter of the peak or more, as saturated as print
  // (kPrintSaturation: white print under coloured light is not), are the zone when
  // their median is a zone's chroma (cfg.min_chroma) and 4 of them or more, and half the
  // zone's thickness, lie within 25 % of it: a plateau, where the black print next to a
  // zone holds up to 3 px of its chroma (JPEG's half resolution and the blur; on a
  // 2.16 m mark 16-20 grey levels against the zone's 60, flat). The edge is then the
  // half crossing of that median. A zone with a background no brighter than itself reads
  // as before.
  auto zone_edge = [&](const float* x, int peak_i, float peak, int dir, int stop, auto&& zone_of) {
    int i = peak_i + dir;
    auto cross = [&](float level) {  // on from i: the crossing before the first sample under half
      for (; i != stop; i += dir)
        if (x[i] < 0.5f * level)
          return dir > 0 ? i - 1 + (x[i - 1] - 0.5 * level) / (x[i - 1] - x[i]) : i + (0.5 * level - x[i]) / (x[i + 1] - x[i]);
      return -1.0;
    };
    const double e = cross(peak);
    if (e < 0) return e;
    float run[256];
    int k = 0;
    for (int q = i; q != stop && k < 256 && x[q] >= 0.25f * peak && x[q] >= kPrintSaturation * ls[q]; q += dir) run[k++] = x[q];
    if (k < 4) return e;
    std::nth_element(run, run + k / 2, run + k);
    const float level = run[k / 2];  // the median: the sample next to the crossing is part of the step
    int flat = 0;  // a plateau, not the chroma JPEG bleeds into the black print next to a zone
    for (int n = 0; n < k; ++n) flat += std::abs(run[n] - level) <= 0.25f * level;
    if (flat < 4 || flat < 0.5 * zone_of(e) || level < cfg.min_chroma) return e;
    const double e2 = cross(level);
    if (debug_) std::fprintf(stderr, "zone merged with a brighter background: edge %.2f -> %.2f\n", e + v_from, e2 + v_from);
    return e2 < 0 ? e : e2;
  };
  // The red zone's thickness: from the seed's height, or from the blue zone's width when
  // that is less (a red zone merged with a red box has a tall seed).
  const double h_from_width = (B.x1 - B.x0) * Hm / (2.0 * r);
  double v_rb = zone_edge(rs, ir, pr, +1, nv, [&](double) { return s.top_colour * std::min(h_seed, h_from_width); });
  // The red zone's top edge is not a reference: a red background continues above the
  // mark often. Only its bottom edge (red -> white guard) is.
  if (v_rb < 0) return reject(20);
  // Blue: the first strong blue run below the red, where the layout puts it.
  const double Yr = s.top_colour, Yb = 1.0 - s.bottom_colour;
  const int ib0 = static_cast<int>(v_rb + 0.45 * h_seed), ib1 = std::min(nv - 1, static_cast<int>(v_rb + 1.2 * h_seed) + 1);
  float pb = 0;
  const int ib = plateau_run(bs, std::max(0, ib0), ib1, false, &pb);
  if (ib < 0) return reject(21);
  // Its thickness from the red edge to the blue one: the blue blob may have merged with
  // what lies below, the seed's height with it.
  double v_bt = zone_edge(bs, ib, pb, -1, static_cast<int>(v_rb), [&](double e) { return s.bottom_colour / (Yb - Yr) * (e - v_rb); });
  if (v_bt < 0) return reject(22);
  v_rb += v_from;
  v_bt += v_from;
  double tmp, yn_rb, yn_bt;
  cam.undistort_pixel(uc, v_rb, &tmp, &yn_rb);
  cam.undistort_pixel(uc, v_bt, &tmp, &yn_bt);
  if (!(yn_bt > yn_rb)) return reject(4);
  const double yscale = (yn_bt - yn_rb) / (Yb - Yr);
  const double yn_top = yn_rb - Yr * yscale, yn_bot = yn_rb + (1.0 - Yr) * yscale;
  const double height_px = (yn_bot - yn_top) * cam.fy;
  if (debug_) std::fprintf(stderr, "extent uc %d red bottom %.2f blue top %.2f height %.2f px\n", uc, v_rb, v_bt, height_px);
  if (!forced) {
    // The same extent as a candidate that failed: the same failure (and the same retry
    // on the columns' own edges, which finds its own failure here). The edges are equal
    // to rounding: each is its crossing's row plus the window's first row.
    for (const FailedExtent& f : failed_extents_)
      if (f.uc == uc && std::abs(f.v_rb - v_rb) < 1e-9 && std::abs(f.v_bt - v_bt) < 1e-9 && f.merged == merged_seed_ &&
          f.joint_off == joint_off_) {
        far_retry_ = f.far_retry;
        return reject(31);
      }
    extent.uc = uc;
    extent.v_rb = v_rb;
    extent.v_bt = v_bt;
  }
  if (height_px < cfg.min_height_px || height_px * s.ring < cfg.min_ring_px) return reject(5);
  // The mark's top and bottom rows at the seed's column, through the lens: extrapolating
  // the two edges linearly in distorted pixels put a 0.59 m mark's top 1.7 px above the
  // image (through the lens: 1.8 px inside it) and the border test below rejected it.
  double v_top_px, v_bot_px;
  {
    double xu, yu, uu;
    cam.undistort_pixel(uc, v_rb, &xu, &yu);
    cam.project_normalized(xu, yn_top, &uu, &v_top_px);
    cam.undistort_pixel(uc, v_bt, &xu, &yu);
    cam.project_normalized(xu, yn_bot, &uu, &v_bot_px);
  }

  // --- Silhouette (section 4): limb edges in the rows of both colour zones; the tangent
  // lines are symmetric about the axis direction. ---
  const double w_exp = height_px * 2.0 * r / Hm;
  // Rough geometry for the limb rows: a zone's row at the limb differs from its row at
  // the centre when the camera is above or below it (the rings image as arcs).
  double xc_n, yc_n;
  cam.undistort_pixel(uc, 0.5 * (v_rb + v_bt), &xc_n, &yc_n);
  const double g0 = std::atan(xc_n);
  const double d0 = Hm * cam.fy / height_px / std::cos(g0) + r;
  if (!(d0 > 1.05 * r)) return reject(5);
  const double dl0 = std::asin(r / d0);
  const double zc0 = (d0 - r) * std::cos(g0);
  const double tl0 = std::sqrt(d0 * d0 - r * r);
  double zs[2][2][256];  // [zone][side][row]: limb angle
  int zn[2][2] = {{0, 0}, {0, 0}};
  auto rows_of = [&](double va, double vb, int zone) {
    const bool red = zone == 0;
    int a0 = static_cast<int>(std::ceil(va + 0.6)), b0 = static_cast<int>(std::floor(vb - 0.6));
    if (a0 > b0) a0 = b0 = static_cast<int>(std::lround(0.5 * (va + vb)));
    const bool smooth = vb - va >= 4.5;
    for (int v = std::max(0, a0); v <= std::min(Hh - 1, b0) && zn[zone][0] < 256 && zn[zone][1] < 256; ++v) {
      double xn, yn;
      cam.undistort_pixel(uc, v, &xn, &yn);
      for (int k = 0; k < 2; ++k) {
        const double th = g0 + (k ? dl0 : -dl0);
        const double yl = yn * zc0 / (tl0 * std::cos(th));
        double u_s, v_s;
        cam.project_normalized(std::tan(th), yl, &u_s, &v_s);
        if (!std::isfinite(u_s) || !std::isfinite(v_s)) continue;
        const int vr = static_cast<int>(std::lround(v_s));
        if (vr < 0 || vr >= Hh) continue;
        const double win = 0.3 * w_exp + 2;
        const double e = k == 0 ? row_edge(vr, u_s - win, std::min(u_s + win, double(uc)), +1, red, smooth)
                                : row_edge(vr, std::max(u_s - win, double(uc)), u_s + win, -1, red, smooth);
        if (std::isnan(e)) continue;
        double xa, ya;
        cam.undistort_pixel(e, vr, &xa, &ya);
        if (!std::isfinite(xa)) continue;
        zs[zone][k][zn[zone][k]++] = std::atan(xa);
      }
    }
  };
  if (!forced) {
    rows_of(v_top_px, v_rb, 0);
    rows_of(v_bt, v_bot_px, 1);
  }
  auto median = [](double* v, int n) {
    std::nth_element(v, v + n / 2, v + n);
    return v[n / 2];
  };
  // Per side: both zones agree, or one zone merged with a background of its colour
  // (its edge moves out or vanishes): take the inner one.
  double th_side[2];
  int missing_side = -1;  // a side without any limb edge (merged with its background)
  // No limb edge on either side: both zones merged with backgrounds of their colours, or
  // their chroma is too weak at the limbs (dim light, far marks). The silhouette is then
  // the seed's centre and the width its height implies, and the candidate stands only if
  // the luma limbs find both ends of its ring pattern where the rings' distance puts
  // them, and its outer columns carry the codeword (section 6).
  bool no_limbs = false;
  for (int k = 0; k < 2 && !forced; ++k) {
    const bool h0 = zn[0][k] > 0, h1 = zn[1][k] > 0;
    if (!h0 && !h1) {
      if (missing_side >= 0) {
        no_limbs = true;
        break;
      }
      missing_side = k;
      continue;
    }
    const double m0 = h0 ? median(zs[0][k], zn[0][k]) : 0, m1 = h1 ? median(zs[1][k], zn[1][k]) : 0;
    if (h0 && h1) {
      if (std::abs(m0 - m1) < 1.2 / cam.fx) th_side[k] = (m0 * zn[0][k] + m1 * zn[1][k]) / (zn[0][k] + zn[1][k]);
      else th_side[k] = k == 0 ? std::max(m0, m1) : std::min(m0, m1);
    } else {
      th_side[k] = h0 ? m0 : m1;
    }
  }
  if (forced) {
    th_side[0] = forced[0];
    th_side[1] = forced[1];
  } else if (no_limbs) {
    missing_side = -1;
    th_side[0] = g0 - dl0;
    th_side[1] = g0 + dl0;
  } else if (missing_side >= 0) {
    // Provisional: the other limb and the rough width; the second pass fixes it.
    th_side[missing_side] = th_side[1 - missing_side] + (missing_side ? 2.0 : -2.0) * dl0;
  }
  const double th_l = th_side[0], th_r = th_side[1];
  const double gamma = 0.5 * (th_l + th_r);      // axis direction, image-right positive
  const double delta = 0.5 * (th_r - th_l);      // half the angular width
  if (!(delta > 1e-3 && delta < 1.2)) return reject(2);
  const double d_width = r / std::sin(delta);
  // Border: a limb at the image edge means the mark is cut. A limb 2 px inside still has
  // the background beyond it that its edge needs (marks with the right limb 2.4-2.5 px
  // from the border, 0.65-1.2 m away, read within 0.01 % of distance once let through).
  {
    double u_l, u_r, vv;
    cam.project_normalized(std::tan(th_l), yn_rb, &u_l, &vv);
    cam.project_normalized(std::tan(th_r), yn_rb, &u_r, &vv);
    if (debug_) std::fprintf(stderr, "border u %.2f %.2f v %.2f %.2f\n", u_l, u_r, v_top_px, v_bot_px);
    if (!(u_l >= 2.0 && u_r <= W - 3.0 && v_top_px >= 1.5 && v_bot_px <= Hh - 2.5)) return reject(3);  // NaN too
  }

  // --- Columns (section 3): vertical lines of the cylinder at surface angles psi. ---
  double d = d_width;
  const double width_px = 2.0 * std::tan(delta) * cam.fx;
  const double psi_vis = std::acos(std::min(1.0, r / d));
  const double psi_max = std::min(65.0 * kPi / 180, psi_vis - 10.0 * kPi / 180);
  if (psi_max < 0.3) return reject(6);
  int ncol = std::clamp(static_cast<int>(width_px * 0.8), 10, 36);
  // Samples every ~0.4 px on small marks; near marks need less than a pixel's precision.
  const int nsamp = std::clamp(static_cast<int>(height_px * 1.3 / std::max(0.4, height_px / 160.0)), 60, kMaxSamples);
  // Axis position in the (forward, right) plane.
  const double Ax = d * std::cos(gamma), Ay = d * std::sin(gamma);
  const double y_lo = yn_top - 0.06 * (yn_bot - yn_top), y_hi = yn_bot + 0.06 * (yn_bot - yn_top);
  // Samples of the mark itself (the same on every line: each is scaled by its depth).
  const int i_in0 = static_cast<int>(std::ceil((yn_top - y_lo) / (y_hi - y_lo) * (nsamp - 1)));
  const int i_in1 = static_cast<int>(std::floor((yn_bot - y_lo) / (y_hi - y_lo) * (nsamp - 1)));
  int nvalid = 0;
  double col_er[kMaxColumns], col_eb[kMaxColumns];  // the colour edges [samples]
  // A column's vertical mapping y_n = a + b Y from its colour edges at samples er, eb.
  auto map_edges = [&](Column& col, double er, double eb) {
    const double yr = col.y0 + er * col.dy, yb = col.y0 + eb * col.dy;
    col.b = (yb - yr) / (Yb - Yr);
    col.a = yr - col.b * Yr;
  };
  for (int c = 0; c < ncol; ++c) {
    Column& col = cols[c];
    col.valid = false;
    col.fit_rms = 1;
    col.psi = -psi_max + 2.0 * psi_max * (c + 0.5) / ncol;
    const double px = Ax - r * std::cos(gamma - col.psi), py = Ay - r * std::sin(gamma - col.psi);
    col.theta = std::atan2(py, px);
    col.x_n = py / px;
    col.n = nsamp;
    // y_n scales with 1 / depth along the cylinder: off-centre lines are farther, and
    // when the camera is above or below a near mark its zones image as arcs.
    const double zr = (Ax - r * std::cos(gamma)) / px;
    col.y0 = y_lo * zr;
    col.dy = (y_hi - y_lo) * zr / (nsamp - 1);
    // The line reaches 6 % of the height past both ends of the mark; a near mark whose
    // top or bottom is within that of the image border has those samples outside the
    // image (a 0.69 m mark 5 px above the bottom lost every central line, and with them
    // its azimuth). Nothing is read there: they repeat the last sample inside the image.
    int first = -1, last = -1;  // the samples inside the image
    for (int i = 0; i < nsamp; ++i) {
      double u, v;
      cam.project_normalized(col.x_n, col.y0 + i * col.dy, &u, &v);
      if (sample(u, v, &col.lum[i], &col.red[i], &col.blue[i])) {
        if (first < 0) first = i;
        last = i;
      } else if (first >= 0) {
        break;  // left the image
      }
    }
    if (first < 0 || first > i_in0 || last < i_in1) continue;
    for (float* x : {col.lum, col.red, col.blue}) {
      std::fill(x, x + first, x[first]);
      std::fill(x + last + 1, x + nsamp, x[last]);
    }
    // Colour edges (ID-independent): red -> dark at Y = top_colour, dark -> blue at
    // Y = 1 - bottom_colour. Half-plateau crossings.
    auto idx = [&](double yn) { return (yn * zr - col.y0) / col.dy; };
    const double span = yn_bot - yn_top;
    const int ir0 = std::max(0, static_cast<int>(idx(yn_top + 0.015 * span)));
    const int ir1 = std::min(nsamp - 1, static_cast<int>(idx(yn_top + (Yr - 0.015) * span)));
    const int ib0 = std::max(0, static_cast<int>(idx(yn_top + (Yb + 0.015) * span)));
    const int ib1 = std::min(nsamp - 1, static_cast<int>(idx(yn_top + 0.985 * span)));
    if (ir1 <= ir0 || ib1 <= ib0) continue;
    float pr = 0, pb = 0;
    for (int i = ir0; i <= ir1; ++i) pr = std::max(pr, col.red[i]);
    for (int i = ib0; i <= ib1; ++i) pb = std::max(pb, col.blue[i]);
    if (pr < min_plateau || pb < min_plateau) continue;
    // Red: scan down from the red plateau's maximum to the first sample below half.
    int imax = ir0;
    for (int i = ir0; i <= ir1; ++i) if (col.red[i] > col.red[imax]) imax = i;
    double er = -1;
    const int lim_r = std::min(nsamp - 1, static_cast<int>(idx(yn_top + (Yr + 0.08) * span)));
    for (int i = imax + 1; i <= lim_r; ++i)
      if (col.red[i] < 0.5f * pr) {
        er = i - 1 + (col.red[i - 1] - 0.5 * pr) / (col.red[i - 1] - col.red[i]);
        break;
      }
    int jmax = ib1;
    for (int i = ib0; i <= ib1; ++i) if (col.blue[i] > col.blue[jmax]) jmax = i;
    double eb = -1;
    const int lim_b = std::max(0, static_cast<int>(idx(yn_top + (Yb - 0.08) * span)));
    for (int i = jmax - 1; i >= lim_b; --i)
      if (col.blue[i] < 0.5f * pb) {
        eb = i + (0.5 * pb - col.blue[i]) / (col.blue[i + 1] - col.blue[i]);
        break;
      }
    if (er < 0 || eb < 0 || eb <= er) continue;
    col_er[c] = er;
    col_eb[c] = eb;
    map_edges(col, er, eb);
    col.valid = true;
    ++nvalid;
  }
  if (nvalid < std::max(5, ncol / 3)) return reject(7);
  // Far marks (rings under kJointRingPx): one vertical mapping for all columns. Every
  // line's samples are the mark's at the same fractions of its height (each line is
  // scaled by its depth), so the colour edges of all columns fall on one sample position,
  // and the columns' own edges scatter about it by the chroma's half resolution, a pixel
  // or more: each column's rings then sit at another offset, which smears the
  // column-averaged ring profile the code is read from. The edges' mean within
  // kJointWindow samples of their median replaces them. On 30,000 cached frames (seeds
  // 2025-2027) +7 / +17 / +33 unoccluded marks read within 4 m (71-118 new reads, 36-43
  // lost), and fewer far azimuths over 20 deg off (27 -> 12); one wrong ID (a 4.7 m mark 13
  // read as 229), which the luma-pair test of section 6 now stops.
  const bool joint = !joint_off_ && height_px * s.ring < kJointRingPx;
  // A far read that fails on this mapping is measured once more on the columns' own
  // edges (measure_candidate()).
  auto far_reject = [&]() {
    if (joint) far_retry_ = true;
    return reject(10);
  };
  if (joint) {
    double tmp_e[kMaxColumns];
    auto trimmed = [&](const double* e) {
      int n = 0;
      for (int c = 0; c < ncol; ++c) if (cols[c].valid) tmp_e[n++] = e[c];
      std::nth_element(tmp_e, tmp_e + n / 2, tmp_e + n);
      const double med = tmp_e[n / 2];
      double sum = 0;
      int k = 0;
      for (int i = 0; i < n; ++i) if (std::abs(tmp_e[i] - med) <= kJointWindow) { sum += tmp_e[i]; ++k; }
      return sum / k;
    };
    const double er = trimmed(col_er), eb = trimmed(col_eb);
    for (int c = 0; c < ncol; ++c)
      if (cols[c].valid) map_edges(cols[c], er, eb);
  }

  // --- Ring code (section 5). ---
  const double r0 = s.rings_top(), r1 = s.rings_bottom(), rh = s.ring;
  auto lum_at = [&](const Column& col, double Y) -> double {
    const double t = (col.a + col.b * Y - col.y0) / col.dy;
    if (t < 0 || t > col.n - 1.001) return std::numeric_limits<double>::quiet_NaN();
    const int i = static_cast<int>(t);
    const double f = t - i;
    return col.lum[i] + f * (col.lum[i + 1] - col.lum[i]);
  };
  // Levels per column over the rings and guards.
  for (int c = 0; c < ncol; ++c) {
    Column& col = cols[c];
    if (!col.valid) continue;
    double lo = 1e9, hi = -1e9;
    const int i0 = std::max(0, static_cast<int>((col.a + col.b * (r0 - 0.6 * s.guard_top) - col.y0) / col.dy));
    const int i1 = std::min(col.n - 1, static_cast<int>((col.a + col.b * (r1 + 0.6 * s.guard_bottom) - col.y0) / col.dy));
    for (int i = i0; i <= i1; ++i) {
      lo = std::min(lo, static_cast<double>(col.lum[i]));
      hi = std::max(hi, static_cast<double>(col.lum[i]));
    }
    col.lo = lo;
    col.hi = hi;
    col.thr = 0.5 * (lo + hi);
    if (hi - lo < 25) {
      col.valid = false;
      --nvalid;
    }
  }
  if (nvalid < std::max(5, ncol / 3)) return reject(8);
  // Mean normalised ring samples over the central columns, with a small shift search
  // (the colour edges are good to about half a pixel only).
  const double Yc = 0.5 * (r0 + r1);
  // Ring samples at a registration: shift [rings] and scale about the ring zone's centre,
  // relative to the columns' current mappings.
  // The rings' sample positions are linear in the ring index on every column, so a column
  // is inside the image for all of them when it is for the first and the last; and two
  // divisions per column instead of per sample (they were a third of this function's time).
  auto read_rings = [&](double shift, double scale, double* v, int c_from, int c_to) {
    for (int k = 0; k < MarkSpec::kRings; ++k) v[k] = 0;
    int n = 0;
    const double y_first = Yc + (r0 + 0.5 * rh - Yc) * scale + shift * rh, y_step = rh * scale;
    for (int c = c_from; c < c_to; ++c) {
      const Column& col = cols[c];
      if (!col.valid || std::abs(col.psi) > 0.8) continue;
      const double inv_dy = 1.0 / col.dy, inv_half = 2.0 / (col.hi - col.lo);
      const double t0 = (col.a + col.b * y_first - col.y0) * inv_dy, dt = col.b * y_step * inv_dy;
      const double t_end = t0 + (MarkSpec::kRings - 1) * dt, t_max = col.n - 1.001;
      if (!(t0 >= 0 && t0 <= t_max && t_end >= 0 && t_end <= t_max)) continue;
      for (int k = 0; k < MarkSpec::kRings; ++k) {
        const double t = t0 + k * dt;
        const int i = static_cast<int>(t);
        const double L = col.lum[i] + (t - i) * (col.lum[i + 1] - col.lum[i]);
        v[k] += (L - col.thr) * inv_half;
      }
      ++n;
    }
    if (n == 0) return 0;
    for (int k = 0; k < MarkSpec::kRings; ++k) v[k] /= n;
    return n;
  };
  // The chroma of the rings flagged in `white`: per ring, the column mean of max - min of
  // B, G and R over the luma at its centre; the median over those rings (-1: none). The
  // print's white is grey under any light (section 5, the neutral-white test).
  auto white_chroma = [&](const bool* white) -> double {
    double q[MarkSpec::kRings];
    int nq = 0;
    for (int i = 0; i < MarkSpec::kRings; ++i) {
      if (!white[i]) continue;
      double sc = 0, sl = 0;
      for (int cc = 0; cc < ncol; ++cc) {
        const Column& col = cols[cc];
        if (!col.valid) continue;
        double u, vv;
        cam.project_normalized(col.x_n, col.a + col.b * (r0 + (i + 0.5) * rh), &u, &vv);
        const int iu = static_cast<int>(std::lround(u)), iv = static_cast<int>(std::lround(vv));
        if (!(iu >= 0 && iv >= 0 && iu < W && iv < Hh)) continue;
        const uint8_t* px = img->ptr<uint8_t>(iv) + 3 * iu;
        sc += std::max({px[0], px[1], px[2]}) - std::min({px[0], px[1], px[2]});
        sl += 0.114 * px[0] + 0.587 * px[1] + 0.299 * px[2];
      }
      if (sl > 0) q[nq++] = sc / sl;
    }
    if (nq == 0) return -1.0;
    std::nth_element(q, q + nq / 2, q + nq);
    return q[nq / 2];
  };
  // Registration: the colour edges fix the rings to about half a pixel and their span to a
  // few per cent (JPEG halves the chroma resolution); search shift and scale for the
  // largest ring contrast, then fold them into every column's mapping.
  // The grid: shift +-0.4 ring in 0.08, scale steps of 1.2 % (+-3.6 % here; far marks
  // also try larger ones below).
  auto for_each_registration = [](int g_from, int g_to, int g_step, auto&& f, int s_half = 5, int s_min = 0) {
    for (int gi = g_from; gi <= g_to; gi += g_step)
      for (int si = -s_half; si <= s_half; ++si)
        if (std::abs(si) >= s_min) f(0.08 * si, 1.0 + 0.012 * gi);
  };
  // Codeword fits at several registrations: the best (its index, or -1) and its margin to
  // the best *other* codeword at any of them, so a search cannot buy a weaker margin.
  struct RegFit { int id; double r1, r2, sh, sc; };
  auto best_fit = [](const RegFit* regs, int nr, double* margin) {
    int bi = -1;
    for (int i = 0; i < nr; ++i)
      if (regs[i].id >= 0 && (bi < 0 || regs[i].r1 < regs[bi].r1)) bi = i;
    if (bi < 0) return -1;
    double second = 1e9;
    for (int i = 0; i < nr; ++i) second = std::min(second, regs[i].id != regs[bi].id ? regs[i].r1 : regs[i].r2);
    *margin = second - regs[bi].r1;
    return bi;
  };
  auto fold_registration = [&](double shift, double scale) {
    for (int c = 0; c < ncol; ++c) {
      Column& col = cols[c];
      col.a += col.b * (Yc * (1.0 - scale) + shift * rh);
      col.b *= scale;
    }
  };
  double best_shift = 0, best_energy = -1, best_scale = 1.0;
  double v[MarkSpec::kRings];
  // Every registration's samples are kept: once the contrast has picked one and the ID is
  // decoded there, the registration that codeword fits best is chosen from them (below).
  constexpr int kGrid = 7 * 11;
  double grid_v[kGrid][MarkSpec::kRings];
  double grid_sh[kGrid], grid_sc[kGrid];
  int ng = 0, g_best = -1;
  for_each_registration(-3, 3, 1, [&](double sh, double sc) {
    if (read_rings(sh, sc, grid_v[ng], 0, ncol) == 0) return;
    double e = 0;
    for (double x : grid_v[ng]) e += std::abs(x);
    grid_sh[ng] = sh;
    grid_sc[ng] = sc;
    if (e > best_energy) {
      best_energy = e;
      g_best = ng;
    }
    ++ng;
  });
  if (best_energy < 0) return reject(9);
  // Maximum-likelihood decoding over the 256 codewords (section 5): a ring's sample
  // leaks a fraction alpha into its neighbours (blur at ~1 px per ring), gain and offset
  // are free. The margin between the best and the second-best codeword, relative to the
  // contrast, is the error detection on top of the CRC.
  // The codeword's fitted leak level goes to *alpha_out (an index of the levels) if given.
  auto decode = [&](const double* vv, double* margin, double* rms_out, int* alpha_out = nullptr) {
    constexpr int n = MarkSpec::kRings;
    double sv = 0, svv = 0;
    for (int k = 0; k < n; ++k) {
      sv += vv[k];
      svv += vv[k] * vv[k];
    }
    // sum_k v_k pred_k = sv - 2 (1 - 2 alpha) B - 2 alpha N, where B sums the samples over
    // the codeword's black rings and N sums each black ring's neighbours' samples: both
    // from tables over the code's upper and lower ring halves (4 lookups per codeword
    // instead of 13 products per codeword and leak level).
    double tb_lo[1 << kLoRings], tb_hi[1 << (n - kLoRings)], tn_lo[1 << kLoRings], tn_hi[1 << (n - kLoRings)];
    double w[n];
    for (int k = 0; k < n; ++k) w[k] = (k > 0 ? vv[k - 1] : 0.0) + (k + 1 < n ? vv[k + 1] : 0.0);
    tb_lo[0] = tn_lo[0] = tb_hi[0] = tn_hi[0] = 0;
    for (int m = 1; m < (1 << kLoRings); ++m) {
      const int k = __builtin_ctz(m);
      tb_lo[m] = tb_lo[m & (m - 1)] + vv[k];
      tn_lo[m] = tn_lo[m & (m - 1)] + w[k];
    }
    for (int m = 1; m < (1 << (n - kLoRings)); ++m) {
      const int k = kLoRings + __builtin_ctz(m);
      tb_hi[m] = tb_hi[m & (m - 1)] + vv[k];
      tn_hi[m] = tn_hi[m & (m - 1)] + w[k];
    }
    double sb[kCodes], sn[kCodes], id_best[kCodes];
    for (int id = 0; id < kCodes; ++id) {
      const uint16_t mask = code_mask_[id];
      const int lo = mask & ((1 << kLoRings) - 1), hi = mask >> kLoRings;
      sb[id] = tb_lo[lo] + tb_hi[hi];
      sn[id] = tn_lo[lo] + tn_hi[hi];
    }
    kernel::CodeFitArgs fa;
    fa.n_codes = kCodes;
    fa.n_alphas = kAlphas;
    fa.n = n;
    fa.sp = fit_sp_.data();
    fa.spp = fit_spp_.data();
    fa.inv_den = fit_inv_den_.data();
    fa.cb = fit_cb_;
    fa.cn = fit_cn_;
    fa.sb = sb;
    fa.sn = sn;
    fa.sv = sv;
    fa.svv = svv;
    fa.best = id_best;
    kernel::fit_codes(fa);
    double best = 1e18, second = 1e18;
    int best_id = -1;
    for (int id = 0; id < kCodes; ++id) {
      if (id_best[id] < best) {
        second = best;
        best = id_best[id];
        best_id = id;
      } else if (id_best[id] < second) {
        second = id_best[id];
      }
    }
    // The winner's leak level (the first that fits it best, as the fits were scanned).
    int best_alpha = 0;
    if (alpha_out && best_id >= 0) {
      double b = 1e18;
      for (int ai = 0; ai < kAlphas; ++ai) {
        const double svp = sv - fit_cb_[ai] * sb[best_id] - fit_cn_[ai] * sn[best_id];
        const double res = leak_residual(best_id, ai, svp, sv, svv);
        if (res < b) {
          b = res;
          best_alpha = ai;
        }
      }
    }
    best = std::max(best, 0.0);
    second = std::max(second, 0.0);
    *rms_out = std::sqrt(best / n);
    *margin = std::sqrt(second / n) - std::sqrt(best / n);
    if (alpha_out) *alpha_out = best_alpha;
    return best_id;
  };
  // The far-mark model (see its use below): at the current registration and shifted by
  // +-0.08 ring, each codeword's best fit over the blur levels; the best codeword over
  // all, and its margin to the best other one at any of the three.
  auto decode_far = [&](int* out_id, double* out_margin, double* out_rms) {
    constexpr int n = MarkSpec::kRings;
    constexpr int kHi = n - kLoRings;
    // The region above the guard is the dark top colour (luma about 0.8 of the way from
    // white to black); below the rings, the fine zone's always-white margin.
    constexpr double d_above = 0.8;
    RegFit regs[3];
    int nr = 0;
    double id_best[MarkSpec::kMaxId + 1];
    for (int si = -1; si <= 1; ++si) {
      const double sh = 0.08 * si;
      double vv[n];
      if (read_rings(sh, 1.0, vv, 0, ncol) == 0) continue;
      auto mapY = [&](double Y) { return Y + sh * rh; };
      // W[b][k][j]: coverage of read k by ring j (j = n: the region above the guard),
      // averaged over four of the columns the reads come from, spread over the face.
      double W[kSigmas][n][n + 1] = {};
      int nw = 0;
      const int stride = std::max(1, ncol / 4);
      for (int c = 0; c < ncol; c += stride) {
        const Column& col = cols[c];
        if (!col.valid || std::abs(col.psi) > 0.8) continue;
        bool inside = true;
        for (int k = 0; k < n && inside; ++k) inside = !std::isnan(lum_at(col, mapY(r0 + (k + 0.5) * rh)));
        if (!inside) continue;
        // Image rows along this line: linear over the ring zone (a far mark is ~25 px).
        const double Ya = mapY(r0 - s.guard_top), Yb = mapY(r1);
        double ua, va, ub, vb;
        cam.project_normalized(col.x_n, col.a + col.b * Ya, &ua, &va);
        cam.project_normalized(col.x_n, col.a + col.b * Yb, &ub, &vb);
        const double dv = (vb - va) / (Yb - Ya);
        double edge[n + 1];
        for (int j = 0; j <= n; ++j) edge[j] = va + (mapY(r0 + j * rh) - Ya) * dv;
        for (int k = 0; k < n; ++k) {
          const double vk = va + (mapY(r0 + (k + 0.5) * rh) - Ya) * dv;
          const int row0 = static_cast<int>(std::floor(vk));
          const double f = vk - row0;
          const int j0 = std::max(0, k - 3), j1 = std::min(n - 1, k + 3);  // kEdgeHalf reaches ~3 rings
          for (int b = 0; b < kSigmas; ++b)
            for (int rr = 0; rr < 2; ++rr) {
              const double w = rr ? f : 1.0 - f, row = row0 + rr;
              // Each ring edge's response once (ring j's coverage is the difference of its
              // two edges', and neighbouring rings share one).
              double e_lo = edge_cdf(b, row - edge[j0]);
              for (int j = j0; j <= j1; ++j) {
                const double e_hi = edge_cdf(b, row - edge[j + 1]);
                W[b][k][j] += w * (e_lo - e_hi);
                e_lo = e_hi;
              }
              W[b][k][n] += w * (1.0 - edge_cdf(b, row - va));
            }
        }
        ++nw;
      }
      if (nw == 0) continue;
      double sv = 0, svv = 0;
      for (int k = 0; k < n; ++k) {
        sv += vv[k];
        svv += vv[k] * vv[k];
      }
      for (double& x : id_best) x = 1e18;
      for (int b = 0; b < kSigmas; ++b) {
        // Read k predicts pred_k = base_k - L_k(lo) - H_k(hi): base from the region
        // above, L and H twice the coverage by the black rings of the code's upper
        // (0-6) and lower (7-12) halves. The sums the fit needs come from per-half tables;
        // only L_k H_k couples the halves, and only where both reach (k = 4..9).
        constexpr int kLo = 1 << kLoRings, kHiN = 1 << kHi;
        constexpr int kc0 = kLoRings - 3, kc1 = kLoRings + 2;  // rings 3 away: W's reach
        double L[kLo][n], H[kHiN][n], base[n];
        double sL[kLo], vL[kLo], aL[kLo], sH[kHiN], vH[kHiN], aH[kHiN];
        double sb = 0, vb = 0, bb = 0;
        for (int k = 0; k < n; ++k) {
          for (int j = 0; j <= n; ++j) W[b][k][j] /= nw;
          base[k] = 1.0 - 2.0 * d_above * W[b][k][n];
          sb += base[k];
          vb += vv[k] * base[k];
          bb += base[k] * base[k];
          L[0][k] = H[0][k] = 0;
        }
        for (int m = 1; m < kLo; ++m)
          for (int k = 0; k < n; ++k) L[m][k] = L[m & (m - 1)][k] + 2.0 * W[b][k][__builtin_ctz(m)];
        for (int m = 1; m < kHiN; ++m)
          for (int k = 0; k < n; ++k) H[m][k] = H[m & (m - 1)][k] + 2.0 * W[b][k][kLoRings + __builtin_ctz(m)];
        auto sums = [&](const double* X, double* sx, double* vx, double* ax) {
          *sx = *vx = *ax = 0;
          for (int k = 0; k < n; ++k) {
            *sx += X[k];
            *vx += vv[k] * X[k];
            *ax += X[k] * X[k] - 2.0 * base[k] * X[k];
          }
        };
        for (int m = 0; m < kLo; ++m) sums(L[m], &sL[m], &vL[m], &aL[m]);
        for (int m = 0; m < kHiN; ++m) sums(H[m], &sH[m], &vH[m], &aH[m]);
        double c_sp[kCodes], c_spp[kCodes], c_svp[kCodes];
        for (int cid = 0; cid < kCodes; ++cid) {
          const int lo = code_mask_[cid] & (kLo - 1), hi = code_mask_[cid] >> kLoRings;
          double cross = 0;
          for (int k = kc0; k <= kc1; ++k) cross += L[lo][k] * H[hi][k];
          c_sp[cid] = sb - sL[lo] - sH[hi];
          c_svp[cid] = vb - vL[lo] - vH[hi];
          c_spp[cid] = bb + aL[lo] + aH[hi] + 2.0 * cross;
        }
        kernel::FarFitArgs fa;
        fa.n_codes = kCodes;
        fa.n = n;
        fa.sp = c_sp;
        fa.spp = c_spp;
        fa.svp = c_svp;
        fa.sv = sv;
        fa.svv = svv;
        fa.best = id_best;
        kernel::fit_codes_far(fa);
      }
      RegFit rg{-1, 1e9, 1e9, sh, 1.0};
      for (int cid = 0; cid <= MarkSpec::kMaxId; ++cid) {
        const double r = std::sqrt(id_best[cid] / n);
        if (r < rg.r1) {
          rg.r2 = rg.r1;
          rg.r1 = r;
          rg.id = cid;
        } else if (r < rg.r2) {
          rg.r2 = r;
        }
      }
      if (rg.id >= 0) regs[nr++] = rg;
    }
    const int bi = best_fit(regs, nr, out_margin);
    if (bi < 0) return;
    *out_id = regs[bi].id;
    *out_rms = regs[bi].r1;
  };
  // One codeword's misfit (rms, over the leak levels) to samples vv.
  auto code_rms = [&](const double* vv, int cid) {
    constexpr int n = MarkSpec::kRings;
    double sv = 0, svv = 0;
    for (int k = 0; k < n; ++k) {
      sv += vv[k];
      svv += vv[k] * vv[k];
    }
    double bestr = 1e18;
    for (int ai = 0; ai < kAlphas; ++ai) {
      const double* pred = models_[cid * kAlphas + ai].pred;
      double svp = 0;
      for (int k = 0; k < n; ++k) svp += vv[k] * pred[k];
      bestr = std::min(bestr, leak_residual(cid, ai, svp, sv, svv));
    }
    return std::sqrt(std::max(0.0, bestr) / n);
  };
  best_shift = grid_sh[g_best];
  best_scale = grid_sc[g_best];
  fold_registration(best_shift, best_scale);  // from here on the mappings are registered
  std::copy(grid_v[g_best], grid_v[g_best] + MarkSpec::kRings, v);
  double margin = 0, rms = 0;
  int face_alpha = 0;  // the leak level of the decode that decided the ID
  int id = decode(v, &margin, &rms, &face_alpha);
  bool far_folded = false;  // the far search below chose the registration
  bool far_loose = false;   // ... from a fit short of the margin (the far model must be clearer)
  // A frame ring (black in every codeword) that reads white: the rings lie half a ring or
  // more off, where a codeword one ring off can fit (below).
  const bool frame_white = std::max(v[0], v[MarkSpec::kRings - 1]) > kFrameWhite;
  if ((id < 0 || margin < cfg.min_id_margin || rms > cfg.max_id_rms || frame_white) && height_px * s.ring < 2.5) {
    // Far marks (rings under 2.5 px): the colour edges register the rings to a few per
    // cent only, and the largest contrast can pick a wrong registration. Decode at every
    // registration of the grid and keep the best fit; its margin is to the best other
    // codeword at any registration, so the search cannot buy a read with a weaker margin.
    // A read whose frame ring reads white (over kFrameWhite) goes here too, whatever its
    // margin: that margin is to the other codewords at one registration only. A 3.91 m
    // mark 157 (1001101111101) read as 197 (1011011111101) at the largest contrast, with
    // margin 0.212 and rms 0.198, its start ring at +0.86, and the far model agreed
    // (margin 0.257, rms 0.200; seed 2038 frame 1454). The search reads it as 157 at
    // scale +9.6 % (far model 0.259, rms 0.087). On the 12 fresh seeds 2028-2039 (30,000
    // frames): 32 more marks read within 5 m, 12 of them within 4 m, one lost (at 4.28 m);
    // with 0.5 for the bar, 16 more (8 within 4 m).
    RegFit regs[10 * 21];
    // Far clutter is turned down before the search when the rings that read bright here
    // are not the print's neutral white (the test of the decoded white rings below, on the
    // rings with v > 0): most far candidates that fail the code are striped boxes and
    // posters in the zones' colours (a red-and-black box over a blue floor), and the
    // search decoded all 210 registrations on each, then again on the retry of section 4.
    // On 3,000 cached frames (seeds 2030, 2031) it stops 427 of the 505 far searches on
    // clutter; the 252 far reads there had 0.01-0.20 (median 0.09) against the bar's 0.45.
    // Every row of the eight fresh seeds 2028-2035 reads the same; 11 % fewer instructions.
    {
      bool bright[MarkSpec::kRings];
      for (int k = 0; k < MarkSpec::kRings; ++k) bright[k] = v[k] > 0;
      const double bc = white_chroma(bright);
      if (debug_) std::fprintf(stderr, "far entry: bright-ring chroma %.3f height %.1f px\n", bc, height_px);
      if (bc > kMaxWhiteChroma) return reject(29);
    }
    // The best fit over the first grids whose margin fell short (r2 - r1): only for the
    // layout without a coarse zone, whose far reads the far model checks as well.
    const bool loose_ok = s.coarse_zone == 0;
    RegFit loose{-1, 0.0, 0.0, 0.0, 1.0};
    int nr = 0;
    // Adds the registrations of scale steps [g_from, g_to] (every g_step) to those decoded
    // so far, at shifts up to 0.4 ring, or (wide) at 0.48-0.8 ring; 1 when the best fit
    // over all of them is a read (folded in), 0 when it is not, -1 when the folded read
    // disagrees.
    auto far_search = [&](int g_from, int g_to, int g_step, bool wide = false) -> int {
      for_each_registration(g_from, g_to, g_step, [&](double sh, double sc) {
        double vv[MarkSpec::kRings], m, rr;
        if (read_rings(sh, sc, vv, 0, ncol) == 0) return;
        const int i = decode(vv, &m, &rr);
        regs[nr++] = {i, rr, rr + m, sh, sc};
      }, wide ? 10 : 5, wide ? 6 : 0);
      double g_margin = 0;
      const int bi = best_fit(regs, nr, &g_margin);
      if (bi < 0) return 0;
      if (debug_)
        std::fprintf(stderr, "far grid to %+.1f %%: id %d margin %.3f rms %.3f at %.2f %.3f\n", 1.2 * g_to, regs[bi].id, g_margin,
                     regs[bi].r1, regs[bi].sh, regs[bi].sc);
      if (g_margin < cfg.min_id_margin || regs[bi].r1 > cfg.max_id_rms) {
        // Short of the margin, but not of half of it: kept for the far model (below).
        if (loose_ok && !wide && g_margin >= 0.5 * cfg.min_id_margin && regs[bi].r1 <= cfg.max_id_rms && g_margin > loose.r2 - loose.r1)
          loose = {regs[bi].id, regs[bi].r1, regs[bi].r1 + g_margin, regs[bi].sh, regs[bi].sc};
        return 0;
      }
      fold_registration(regs[bi].sh, regs[bi].sc);
      far_folded = true;
      read_rings(0.0, 1.0, v, 0, ncol);
      id = decode(v, &margin, &rms, &face_alpha);
      if (id != regs[bi].id) return -1;
      margin = std::min(margin, g_margin);
      return 1;
    };
    int got = far_search(-3, 3, 1);  // the grid above
    // Then larger scales: the colour edges' span shrinks with distance (their zones are
    // 2-3 px of half-resolution chroma there): against the truth on 1,000 cached rooms, by
    // a median of 2.3 % at 3-3.5 m, 3.6 % at 3.5-4 m and 5.2 % at 4-4.5 m, and 4.7, 7.2 and
    // 11.4 % at the 10th percentile, beyond the grid's 3.6 %. Scales +4.8, +9.6 and
    // +14.4 % join the registrations the margin counts: on 3,000 cached rooms 3,282 marks
    // read within 4 m instead of 3,228.
    // (Smaller scales as well read fewer, 3,264 against 3,276 out to +-9.6 %: the extra
    // registrations cost more margin on true reads than they find.)
    if (got == 0) got = far_search(4, 12, 4);
    // Then shifts out to +-0.8 ring: each colour edge of a far mark is good to a pixel of
    // the half-resolution chroma, so the rings can be a whole ring (1.2 px at 3.7 m) off
    // where the edges put them, and some right reads had a frame ring reading white at
    // every shift above. These registrations join the others (the margin counts all) and
    // read at the full margin only: as near misses for the far model (below) they let a
    // wrong ID through (a 3.7 m mark 13 read as 229 at shift 0.8, far margin 0.20, rms
    // 0.07). On 20,000 cached frames (seeds 2025, 2026) 33 more marks read within 4 m.
    if (got == 0) got = far_search(-3, 3, 1, true);
    if (got == 0) got = far_search(4, 12, 4, true);
    if (got < 0) return far_reject();
    if (got == 0 && loose.id >= 0) {
      // No registration reads with the full margin, but one came within half of it: on
      // far marks those are mostly right reads (1.2-1.5 px per ring, where the leak
      // model's misfit leaves right codewords margins of 0.06-0.12 and its grid only
      // brackets the true registration), which the far model then explains tightly:
      // margin 0.2-0.4 at rms 0.02-0.1 on 3,000 cached rooms. So such a read goes on,
      // and stands only if the far model confirms it with more than its usual margin
      // (kLooseFarMargin, kLooseFarRms below). Clutter got there too (a poster of broad
      // black and white bands read as ID 90 with far margin 0.57 and rms 0.04), and the
      // checks after the code stop it: on 30,000 cached frames (seeds 2025-2027) 278 more
      // marks read within 4 m (3.5-4 m: 87.7 -> 92.2 % on seed 2025), no wrong ID and no
      // false detection; none either at a far bar of 0.12 and rms 0.15 (seeds 2025-2026,
      // 9 more reads). (Keeping fits down to a quarter of the margin read fewer: more
      // registrations compete.)
      fold_registration(loose.sh, loose.sc);
      far_folded = true;
      far_loose = true;
      read_rings(0.0, 1.0, v, 0, ncol);
      id = decode(v, &margin, &rms, &face_alpha);
      if (id != loose.id) return far_reject();
      margin = std::min(margin, loose.r2 - loose.r1);
    }
  }
  if (debug_) {
    std::fprintf(stderr, "decode id=%d margin=%.3f rms=%.3f shift=%.2f scale=%.3f v:", id, margin, rms, best_shift, best_scale);
    for (double x : v) std::fprintf(stderr, " %.2f", x);
    std::fprintf(stderr, "\n");
  }
  double far_margin = -1, far_rms = 1;  // the far model's fit (far marks only)
  bool far_tight = false;  // ... within the bar of a near miss (kLooseFarMargin, kLooseFarRms)
  if (height_px * s.ring < 2.5 && s.coarse_zone == 0) {
    // Far marks: a second model must agree. Under 2.5 px a ring's read depends on where
    // it falls on the pixel rows (centred on a row it keeps its contrast, across two it
    // loses half), which the uniform leak above cannot follow: it leaves rms ~0.1 and
    // margins of 0.08-0.12 on right reads. This model predicts each read from the rings'
    // coverage of the two rows it is interpolated from, under 1 px pixels and a Gaussian
    // blur (kSigmaPx), at the registration and +-0.08 ring: rms 0.04 and twice the margin
    // (0.44 against 0.22 on a 2.65 m mark). It fits clutter better too (alone, it passed
    // 57 non-mark candidates at min_id_margin where the leak model passed 33), so neither
    // decides alone: a far read needs both on the same codeword, this one's margin >=
    // min_id_margin and the leak model's >= half of it (with 15 registrations: 12 such
    // candidates; on 3,000 cached rooms 3,228 marks read instead of 3,215). It models
    // the top colour right above the guard: the layouts with a coarse zone (zigzag,
    // triangle) have an azimuth edge there, and decode with the leak model alone (with
    // the model regardless, they read 209 and 208 instead of 211 of 233 random marks).
    if (id < 0 || margin < 0.5 * cfg.min_id_margin || rms > cfg.max_id_rms) return far_reject();
    int far_id = -1;
    decode_far(&far_id, &far_margin, &far_rms);
    far_tight = far_margin >= kLooseFarMargin && far_rms <= kLooseFarRms;
    if (debug_) std::fprintf(stderr, "far model id=%d margin=%.3f rms=%.3f\n", far_id, far_margin, far_rms);
    if (far_id != id || far_margin < cfg.min_id_margin || far_rms > cfg.max_id_rms) return far_reject();
    // The far model must be clearer for a near miss (far_loose), and at the smallest rings
    // (under 1.2 px, 4 m and beyond) whatever the path: a 4.22 m mark 58 (rings
    // 1100100001011, 1.10 px) read as 138 (1001000001011) at far margin 0.132 (seed 2035,
    // frame 1514), its first rings one ring off.
    const bool far_clear = far_loose || height_px * s.ring < kTightPitchPx;
    if (far_clear && far_margin < kLooseFarMargin) return far_reject();
    if (far_loose && far_rms > kLooseFarRms) return far_reject();
    // The guards either side of the rings are white and 0.64 ring tall: the rings read a
    // ring further out (read_rings at a shift of -1 and +1) sample them at their middle,
    // blurred with the first or last ring and the colour zone beyond. When one reads as
    // black as a black ring, the rings lie a ring off, and the far model must explain the
    // read tightly (its bar for a near miss).
    // A 3.48 m mark 58 (1100100001011), whose dim red zone bled a ring into its black first
    // rings in the half-resolution chroma, read as 138 (1001000001011) with margin 0.309,
    // the far model agreeing with margin 0.195 but rms 0.154; the pitch above its first
    // ring read -0.92 (seed 2040 frame 70). On right far reads of the fresh seeds
    // 2028-2040 that pitch reads a median of +0.11 (the one below the last ring +0.59),
    // and under -0.8 on 0.2 % of them, none within 4 m outside the bar. With both rules,
    // on those 13 seeds (33,000 frames): 33 more marks read within 5 m, 13 of them within
    // 4 m; 6 lost, one within 4 m (3.68 m); no wrong ID (2 before).
    if (!far_tight) {
      double up[MarkSpec::kRings], dn[MarkSpec::kRings];
      const bool up_ok = read_rings(-1.0, 1.0, up, 0, ncol) > 0, dn_ok = read_rings(1.0, 1.0, dn, 0, ncol) > 0;
      if (debug_) std::fprintf(stderr, "guards: %.2f above, %.2f below\n", up_ok ? up[0] : 0.0, dn_ok ? dn[MarkSpec::kRings - 1] : 0.0);
      if ((up_ok && up[0] < kGuardDark) || (dn_ok && dn[MarkSpec::kRings - 1] < kGuardDark)) return far_reject();
    }
    // The registration, and the margin the later checks use, stay the leak model's: the
    // far model's best registration is loosely held by long runs of one colour (a 2.7 m
    // mark 213 folded to it read 3.7 % near and 130 deg off in azimuth).
  } else if (id < 0 || margin < cfg.min_id_margin || rms > cfg.max_id_rms) {
    return reject(10);
  }
  // The code's white rings must read white, as white as the guards the samples were
  // normalised with (+1): a striped poster fits a codeword's shape with all its rings
  // dark (white rings near 0, black near -0.8); a mark's whites read 0.5-1 even at 4 m.
  // White minus black >= 0.9: 0.8 gained 12 reads in 3,000 cached rooms (single rings
  // of ID 254 at 3 m read +-0.45 under blur) but let a wrong ID through in the 10,000
  // frames: a 4.0 m mark 177 registered a ring off read as 157 (margin 0.16, rms 0.196,
  // white 0.41, black -0.42, its black start ring at +0.80).
  {
    const auto c = mark_rings(id);
    double w = 0, k = 0;
    int nw = 0, nk = 0;
    for (int i = 0; i < MarkSpec::kRings; ++i) {
      if (c[i]) { k += v[i]; ++nk; }
      else { w += v[i]; ++nw; }
    }
    w /= std::max(1, nw);
    k /= std::max(1, nk);
    // Or, under blur that takes single rings down (the leak model fitted alpha 0.2-0.3):
    // the whites >= 0.2 and white minus black >= 0.6 and >= 0.9 of what the codeword's
    // model predicts at its fitted leak, with both frame rings (black in every codeword)
    // reading dark (<= 0), which a read registered a ring off does not (the wrong 157
    // above had its start ring at +0.80; the 153 posters reach 0.6 of their model's
    // contrast). On 3,000 cached rooms: 3,297 marks read within 4 m instead of 3,282.
    const Model& mm = models_[id * kAlphas + face_alpha];
    double pw = 0, pk = 0;
    for (int i = 0; i < MarkSpec::kRings; ++i) (c[i] ? pk : pw) += mm.pred[i];
    pw /= std::max(1, nw);
    pk /= std::max(1, nk);
    const bool blurred_ok = w >= 0.2 && w - k >= 0.6 && w - k >= 0.9 * (pw - pk) && v[0] <= 0 && v[MarkSpec::kRings - 1] <= 0;
    if (debug_) std::fprintf(stderr, "levels white %.2f black %.2f (model %.2f %.2f)\n", w, k, pw, pk);
    // Or, on a far mark, the phase-aware model explains the read tightly (rms <= 0.1)
    // and clearly (margin >= 0.2): where the leak model's registration is half a ring off
    // (its frame rings then read white), the samples say little about the levels, and 24
    // of 120 missed marks at 3.5-4 m were right reads stopped here. The misread this test
    // was made for fits poorly (the 4 m '157' above; a 4.3 m mark read as 197 with the far
    // model's margin 0.25 had its rms 0.18). On the 20,000 cached frames of seeds 2025 and
    // 2026: 50 more marks within 4 m, no wrong ID (none either at margin 0.12, rms 0.14).
    // The bar is that of a far read registered short of the margin (0.15, 0.12; it was
    // 0.2, 0.1): 11 more on those frames.
    if ((w < 0.3 || w - k < 0.9) && !blurred_ok && !far_tight) return reject(25);
    // And neutral: the print's white rings are grey under any light, while a striped box
    // or poster has coloured 'white' stripes (a blue box with black stripes read as ID
    // 153, whose rings are a period of four). Per white ring, the column mean of the
    // chroma (max - min of B, G, R) over the luma; the median of those is 0.08 on marks
    // (max 0.22 in 2,000 reads with +-10 % white balance, far ones with JPEG's chroma
    // bleeding in) and 0.64-0.90 on the blue-striped posters read as 153 in the 10,000
    // frames. Over 0.45: not the print (it assumes a white-balanced camera).
    bool white[MarkSpec::kRings];
    for (int i = 0; i < MarkSpec::kRings; ++i) white[i] = !c[i];
    const double wc = white_chroma(white);
    if (debug_) std::fprintf(stderr, "white chroma %.3f\n", wc);
    if (wc > kMaxWhiteChroma) return reject(29);
  }
  // Both halves of the face must agree on their own.
  {
    double vh[MarkSpec::kRings], mh, rh2;
    if (read_rings(0.0, 1.0, vh, 0, ncol / 2) > 0 && decode(vh, &mh, &rh2) != id) return reject(11);
    if (read_rings(0.0, 1.0, vh, ncol / 2, ncol) > 0 && decode(vh, &mh, &rh2) != id) return reject(12);
  }
  if (!far_folded) {
    // The ID is decided; now the geometry. The largest contrast is not the best
    // registration for a codeword with long runs of one colour: a 2.96 m mark 213 (rings
    // 1011111111111) compressed by 3.6 % and moved 0.4 ring fitted at rms 0.10 and read
    // 92 deg off in azimuth, where the unmoved samples fit it at 0.075 and give the
    // azimuth to 0.2 deg. So the decoded codeword picks the registration of the grid it
    // fits best (maximum likelihood, given the ID), if the face decodes to the same ID
    // there. Only the geometry uses it: deciding the ID there too read 18 more of 4,452
    // marks, but one 4.7 m mark as another ID (the search buys the wrong codeword a fit).
    int g_ml = g_best;
    double r_ml = code_rms(grid_v[g_best], id);
    for (int g = 0; g < ng; ++g) {
      if (g == g_best) continue;
      const double rg = code_rms(grid_v[g], id);
      if (rg < r_ml - 1e-9) {
        r_ml = rg;
        g_ml = g;
      }
    }
    double m2 = 0, rms2 = 0;
    int alpha2 = 0;
    if (g_ml != g_best && decode(grid_v[g_ml], &m2, &rms2, &alpha2) == id) {
      face_alpha = alpha2;
      // Relative to the registration folded in: scale sc2 / sc1, shift (sh2 - sh1) / sc1.
      fold_registration((grid_sh[g_ml] - best_shift) / best_scale, grid_sc[g_ml] / best_scale);
      best_shift = grid_sh[g_ml];
      best_scale = grid_sc[g_ml];
      std::copy(grid_v[g_ml], grid_v[g_ml] + MarkSpec::kRings, v);
    }
  }
  const auto rings = mark_rings(id);
  // Per-column levels from the decoded codeword's model: the threshold halfway between
  // the modelled white and black, not between the extremes of the (blurred) samples.
  {
    const Model& mdl = models_[id * kAlphas + face_alpha];
    for (int c = 0; c < ncol; ++c) {
      Column& col = cols[c];
      if (!col.valid) continue;
      const double half = 0.5 * (col.hi - col.lo);
      double vv[MarkSpec::kRings], sv = 0, svp = 0;
      bool ok = true;
      for (int k = 0; k < MarkSpec::kRings && ok; ++k) {
        const double L = lum_at(col, r0 + (k + 0.5) * rh);
        ok = !std::isnan(L);
        vv[k] = (L - col.thr) / half;
        sv += vv[k];
        svp += vv[k] * mdl.pred[k];
      }
      if (!ok) continue;
      const double n = MarkSpec::kRings;
      const double g = (n * svp - mdl.sp * sv) * mdl.inv_den;
      const double o = (sv - g * mdl.sp) / n;
      if (!(g > 0.2)) continue;
      double e2 = 0;
      for (int k = 0; k < MarkSpec::kRings; ++k) e2 += (vv[k] - g * mdl.pred[k] - o) * (vv[k] - g * mdl.pred[k] - o);
      col.fit_rms = std::sqrt(e2 / n) / g;
      col.thr += half * o;
      col.hi = col.thr + half * g;
      col.lo = col.thr - half * g;
    }
  }

  // A second pass with trusted limbs: the outer columns on both sides must show this
  // codeword too, or the limb (and the bearing) is not sound.
  // Without colour limbs the columns lie about the seed's centre, which a zone fading at
  // the limbs (dim light, one side shaded) moves by a few pixels: the outer columns on one
  // side then fall off the mark (a 3.3 m mark, seed 4 px right of its axis: 4 of 5 fit
  // on the left, 0 of 5 on the right). Such a candidate is not rejected here but measured
  // again on its luma limbs, if both agree with the rings' distance (below); so is a
  // second pass whose trusted limb was off.
  // Per side, the outer columns (|psi| >= 0.6 psi_max) and how many show the codeword.
  int outer_n[2] = {0, 0}, outer_good[2] = {0, 0};
  for (int c = 0; c < ncol; ++c) {
    const Column& col = cols[c];
    const int side = col.psi <= -0.6 * psi_max ? 0 : col.psi >= 0.6 * psi_max ? 1 : -1;
    if (side < 0) continue;
    ++outer_n[side];
    outer_good[side] += col.valid && col.fit_rms < 0.3;
  }
  auto outer_missed = [&](int side) { return outer_n[side] == 0 || outer_good[side] * 4 < outer_n[side] * 3; };
  if (debug_)
    std::fprintf(stderr, "outer columns fit: %d/%d left, %d/%d right\n", outer_good[0], outer_n[0], outer_good[1], outer_n[1]);
  bool outer_unsound = false;
  if ((forced && !limbs_verified) || no_limbs) outer_unsound = outer_missed(0) || outer_missed(1);  // decided on the luma limbs (below)

  // --- Refined vertical mapping from the ring edges (section 6). ---
  // Known luminance transitions: guard->start, between rings of different colour, stop->guard.
  double edgesY[MarkSpec::kRings + 1];
  int edgesSign[MarkSpec::kRings + 1];  // +1: dark below (light -> dark going down)
  int ne = 0;
  edgesY[ne] = r0;
  edgesSign[ne++] = +1;
  for (int k = 0; k + 1 < MarkSpec::kRings; ++k)
    if (rings[k] != rings[k + 1]) {
      edgesY[ne] = r0 + (k + 1) * rh;
      edgesSign[ne++] = rings[k + 1] ? +1 : -1;
    }
  edgesY[ne] = r1;
  edgesSign[ne++] = -1;
  for (int c = 0; c < ncol; ++c) {
    Column& col = cols[c];
    if (!col.valid) continue;
    double sY = 0, sy = 0, sYY = 0, sYy = 0;
    int n = 0;
    for (int e = 0; e < ne; ++e) {
      const double pred = (col.a + col.b * edgesY[e] - col.y0) / col.dy;
      const double w = 0.5 * rh * col.b / col.dy;
      const int i0 = std::max(1, static_cast<int>(pred - w)), i1 = std::min(col.n - 1, static_cast<int>(pred + w) + 1);
      double best = 1e9, pos = -1;
      for (int i = i0; i <= i1; ++i) {
        const double l0 = col.lum[i - 1] - col.thr, l1 = col.lum[i] - col.thr;
        const bool cross = edgesSign[e] > 0 ? (l0 >= 0 && l1 < 0) : (l0 < 0 && l1 >= 0);
        if (!cross) continue;
        const double p = i - 1 + l0 / (l0 - l1);
        if (std::abs(p - pred) < best) {
          best = std::abs(p - pred);
          pos = p;
        }
      }
      if (pos < 0) continue;
      const double y = col.y0 + pos * col.dy;
      sY += edgesY[e];
      sy += y;
      sYY += edgesY[e] * edgesY[e];
      sYy += edgesY[e] * y;
      ++n;
    }
    if (n < 3) {
      col.valid = false;
      continue;
    }
    const double den = n * sYY - sY * sY;
    if (den < 1e-12) {
      col.valid = false;
      continue;
    }
    col.b = (n * sYy - sY * sy) / den;
    col.a = (sy - col.b * sY) / n;
    if (!(col.b > 0)) {
      col.valid = false;
      continue;
    }
    col.zone_px = col.b * cam.fy;
    // Depth of this line, then the horizontal range to its surface point.
    col.rho = Hm / col.b * std::sqrt(1.0 + col.x_n * col.x_n);
  }
  // The distance to the axis for axis direction g: per column within 40 deg of the facing
  // point, the triangle camera-P-A; the trimmed mean (middle half). 0: under 3 columns.
  int nd = 0;
  auto axis_distance = [&](double g) {
    double dsum[kMaxColumns];
    nd = 0;
    for (int c = 0; c < ncol; ++c) {
      const Column& col = cols[c];
      if (!col.valid || std::abs(col.psi) > 0.7) continue;
      const double phi = col.theta - g;
      const double disc = r * r - col.rho * col.rho * std::sin(phi) * std::sin(phi);
      if (disc >= 0) dsum[nd++] = col.rho * std::cos(phi) + std::sqrt(disc);
    }
    if (nd < 3) return 0.0;
    std::sort(dsum, dsum + nd);
    double acc = 0;
    for (int i = nd / 4; i < nd - nd / 4; ++i) acc += dsum[i];
    return acc / (nd - 2 * (nd / 4));
  };
  d = axis_distance(gamma);
  if (nd < 3) return reject(13);

  // --- Limbs in luma (section 6): the silhouette above came from the colour zones, whose
  // edges JPEG's half-resolution chroma shifts and a background of the same colour hides.
  // With the ID and the distance known, the limbs are where the decoded ring pattern
  // ends: along vertical lines stepped outwards across each expected limb, the pattern's
  // gain (least squares against the codeword model) falls from its plateau to zero; its
  // half crossing is the limb, in full-resolution luma and whatever the background. ---
  double gam = gamma;
  double d_w_luma = -1;  // the width distance from the luma limbs, when both were found
  // The luma limbs (NaN where not found); the second pass below trusts them too.
  double luma_limb[2] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
  if (d > 1.02 * r) {
    const double dd = std::asin(r / d);
    const Model& mdl = models_[id * kAlphas + face_alpha];
    // y_n = a + b Y on every line, with a / b the same for all (camera height over Hm).
    double q[kMaxColumns];
    int nq = 0;
    for (int c = 0; c < ncol; ++c)
      if (cols[c].valid && cols[c].b > 0) q[nq++] = cols[c].a / cols[c].b;
    double contrast[kMaxColumns];
    int nc = 0;
    for (int c = 0; c < ncol; ++c)
      if (cols[c].valid && std::abs(cols[c].psi) < 0.7) contrast[nc++] = 0.5 * (cols[c].hi - cols[c].lo);
    if (nq >= 3 && nc >= 3) {
      const double qa = median(q, nq), g_mid = median(contrast, nc);
      const double width_px = 2.0 * std::tan(dd) * cam.fx;
      const double step = 0.25 / cam.fx;  // [rad] about a quarter pixel
      const int nstep = std::clamp(static_cast<int>((3.0 + 0.25 * width_px) / 0.25), 8, 120);
      double* limb = luma_limb;
      double notch[2] = {0, 0};  // the notch of each limb's profile (below), 0 without one
      // A step to a flat level inside each limb (NaN: none), the limb if the pair says so.
      double alt_limb[2];
      // The scan's lines take their depth (and so their ring rows) from an axis: near a
      // limb the rows move fast with the surface depth, so an axis a few pixels off (a
      // colour zone merged with its background) bends the predicted rows away from the
      // rings and the pattern's gain fades before the limb (11 px off put one limb 2 px
      // inside: 0.15-0.19 deg of bearing). So when the limbs move the axis by more than
      // a pixel, scan again about the moved axis.
      auto scan_limbs = [&](double g_axis) {
        limb[0] = limb[1] = std::numeric_limits<double>::quiet_NaN();
        notch[0] = notch[1] = 0;
        alt_limb[0] = alt_limb[1] = std::numeric_limits<double>::quiet_NaN();
        for (int k = 0; k < 2; ++k) {
          const double out_sign = k == 0 ? -1.0 : 1.0;
          const double th0 = g_axis + out_sign * dd;
          double gain[2 * 120 + 1];
          // Lines step outwards; the profile ends at the first line that leaves the image
          // (a limb near the border still has the samples past it that the test below needs).
          int ns = 2 * nstep + 1;
          for (int j = 0; j < ns; ++j) {
            bool ok = true;
            const double th = th0 + out_sign * (j - nstep) * step;
            const double xn = std::tan(th);
            // Depth of the line: where the ray meets the cylinder (inside the limb), or
            // its closest approach to the axis (outside; the background is not modelled).
            const double proj = d * std::cos(th - g_axis);
            const double disc = r * r - (d * d - proj * proj);
            const double t_hit = disc > 0 ? proj - std::sqrt(disc) : proj;
            const double bl = Hm / (t_hit * std::cos(th)), al = qa * bl;
            double sv = 0, svp = 0;
            for (int kk = 0; kk < MarkSpec::kRings && ok; ++kk) {
              double u, v;
              cam.project_normalized(xn, al + bl * (r0 + (kk + 0.5) * rh), &u, &v);
              float L = 0;
              ok = sample_luma(u, v, &L);
              sv += L;
              svp += L * mdl.pred[kk];
            }
            if (!ok) {
              ns = j;
              break;
            }
            gain[j] = (MarkSpec::kRings * svp - mdl.sp * sv) * mdl.inv_den;
          }
          if (debug_) {
            std::fprintf(stderr, "limb %d g_mid %.1f:", k, g_mid);
            for (int j = 0; j < ns; j += 2) std::fprintf(stderr, " %.0f", gain[j]);
            std::fprintf(stderr, "\n");
          }
          // The pattern's level before a drop at line j: the mean gain 0.75-1.75 px before it.
          auto level_before = [&](int j) {
            double lv = 0;
            for (int i = j - 7; i <= j - 3; ++i) lv += gain[i] / 5;
            return lv;
          };
          // The limb is the sharp drop (about a pixel wide: blur and pixel coverage) from the
          // pattern to the background; shading towards the limb only makes a slow slope.
          // The steepest 1-px drop with the pattern before it and next to nothing after.
          double best_drop = 0, echo_drop = 0;
          int bj = -1, bj_echo = -1;
          for (int j = 8; j + 10 < ns; ++j) {
            const double drop = gain[j - 2] - gain[j + 2];
            if (drop <= best_drop && drop <= echo_drop) continue;
            const double before = level_before(j);
            double after = 0;
            for (int i = j + 3; i <= j + 10; ++i) after = std::max(after, std::abs(gain[i]));
            if (drop > best_drop && before > 0.3 * g_mid && after < 0.4 * before && drop > 0.3 * before) {
              best_drop = drop;
              bj = j;
            }
            // The same from the face's level (0.6 of its median gain) down to an echo of up
            // to 0.65 of it, with a looser slope (below).
            if (drop > echo_drop && before > 0.6 * g_mid && after < 0.65 * before && drop > 0.2 * before) {
              echo_drop = drop;
              bj_echo = j;
            }
          }
          // A wider step down to a flat non-zero level, with its steepest 1-px drop in
          // lines [j_lo, j_hi): the plateau 1.25-2.25 px before, the level 1.5-3.5 px
          // after, flat to 15 % of the step from 2 px on, the step over half the plateau
          // and its steepest drop over a quarter of it. Its line, or -1.
          auto step_to_floor = [&](int j_lo, int j_hi, double* lv, double* fl) {
            double best = 0;
            int jb = -1;
            for (int j = std::max(j_lo, 10); j < j_hi && j + 14 < ns; ++j) {
              const double drop = gain[j - 2] - gain[j + 2];
              if (drop <= best) continue;
              double before = 0, after = 0, dev = 0;
              for (int i = j - 9; i <= j - 5; ++i) before += gain[i] / 5;
              for (int i = j + 6; i <= j + 14; ++i) after += gain[i] / 9;
              for (int i = j + 8; i <= j + 14; ++i) dev = std::max(dev, std::abs(gain[i] - after));
              const double stp = before - after;
              if (before > 0.3 * g_mid && stp > 0.5 * before && dev < 0.15 * stp && drop > 0.25 * stp) {
                best = drop;
                jb = j;
                *lv = before;
                *fl = after;
              }
            }
            return jb;
          };
          // The half crossing of level hf in lines [from, to], as a limb angle (NaN: none);
          // its line to *jc if given.
          auto crossing = [&](int from, int to, double hf, int* jc = nullptr) {
            for (int j = std::max(from, 1); j <= to && j < ns; ++j)
              if (gain[j] < hf) {
                const double f = (gain[j - 1] - hf) / (gain[j - 1] - gain[j]);
                if (jc) *jc = j;
                return th0 + out_sign * (j - 1 + f - nstep) * step;
              }
            return std::numeric_limits<double>::quiet_NaN();
          };
          // Then the half crossing of the local level before the drop (unbiased for a
          // blurred step, as the steepest point is not under JPEG and noise).
          double level = 0, floor_level = 0;
          int from = bj - 3, to = bj + 6;
          if (bj < 0) {
            // None: the background may echo the pattern. A wall above the floor line and the
            // floor below correlate with a code of white upper rings (a 2.2 m mark 171 fell
            // from 117 to a flat 37 over 2.5 px; both colour limbs lay 2-3 px inside, the
            // bearing 0.18 deg off). Then the limb is a wider step down to a flat non-zero
            // level (step_to_floor); the limb is its half crossing.
            bj = step_to_floor(10, ns, &level, &floor_level);
            if (bj < 0) continue;
            from = bj - 6;
            to = bj + 8;
          } else {
            level = level_before(bj);
            // The same step 2.5 px or more inside the drop: the limb may be there, with
            // a background a few pixels wide beyond it that echoes the pattern before the
            // drop (a 1.82 m mark: 57 down to a flat 22, 5 px on to 0). The luma pair
            // decides (pick_limbs).
            double lv = 0, fl = 0;
            const int ja = step_to_floor(10, bj - 4, &lv, &fl);
            if (ja >= 0) alt_limb[k] = crossing(ja - 6, ja + 8, 0.5 * (lv + fl));
          }
          const double half = 0.5 * (level + floor_level);
          int j = 0;
          limb[k] = crossing(from, to, half, &j);
          // A drop from the face's level to an echo of it, and the drop found above 3 px or
          // more further out, from under half the face's level: the rings of another mark
          // behind, showing past this limb, echo the pattern. When the drop found lies over
          // 3 px outside the colour limb and the inner one within 1.5 px of it, the inner
          // one is the limb (a 0.73 m mark 15 beside a 1.84 m mark 54 that showed 3.6 px
          // past its limb: the limb 4.2 px out, the bearing 0.19 deg off; 0.02 now, seed
          // 2036 frames 1060-1063). On the nine fresh seeds 2028-2036: 39 bearings within
          // 3 m moved, all but those four by at most 0.018 deg; the max within 3 m 0.191 ->
          // 0.070 deg; one more read, none lost.
          if (!std::isnan(limb[k]) && !forced && !no_limbs && missing_side != k && level < 0.5 * g_mid && bj_echo >= 0 && bj_echo <= bj - 12) {
            const double out_px = out_sign * (limb[k] - th_side[k]) * cam.fx;
            const double lv = level_before(bj_echo);
            double fl = 0;
            for (int i = bj_echo + 3; i <= bj_echo + 6; ++i) fl += gain[i] / 4;
            int je = 0;
            const double le = crossing(bj_echo - 3, bj_echo + 6, 0.5 * (lv + fl), &je);
            const double in_px = out_sign * (le - th_side[k]) * cam.fx;
            if (debug_) std::fprintf(stderr, "limb %d: echo? out %.2f px, inner drop %.2f px (level %.1f echo %.1f)\n", k, out_px, in_px, lv, fl);
            if (out_px > 3.0 && std::abs(in_px) < 1.5) {
              limb[k] = le;
              j = je;
              level = lv;
              floor_level = fl;
            }
          }
          // (A step within 2.5 px of the limb is its own shading or part of its drop: taken
          // for the limb, one 1.3 px inside moved a 2.35 m mark's bearing by 0.09 deg.)
          if (!(std::abs(alt_limb[k] - limb[k]) >= 10 * step)) alt_limb[k] = std::numeric_limits<double>::quiet_NaN();
          if (!std::isnan(limb[k])) {
            // The notch: how far the gain comes back, within 2 px, from its lowest
            // point in the 1.5 px past the crossing (or from the background's level
            // 2.5-4.5 px past it, if that is lower), over the step. A blurred limb
            // falls and stays down. The scan's own ring rows make a notch when its axis
            // is off: each line's depth comes from the ray's hit on the cylinder about
            // that axis, which changes like a square root near the predicted tangent, so
            // with the axis a pixel or two away from this limb the predicted rows jump
            // off the rings inside the true limb (a 0.70 m mark, axis 1.6 px off: 45,
            // 38, 7, 15, 24, 29, then a flat 20), and the crossing lands there, 2 px
            // inside. About the true axis that profile reads 50, 44, 28, 22, 21, 21.
            if (j + 18 < ns) {
              int jm = j;
              for (int i = j + 1; i <= j + 6; ++i)
                if (gain[i] < gain[jm]) jm = i;
              double back = gain[jm], floor_after = 0;
              for (int i = jm + 1; i <= jm + 8 && i < ns; ++i) back = std::max(back, gain[i]);
              for (int i = j + 10; i <= j + 18; ++i) floor_after += gain[i] / 9;
              notch[k] = (back - std::min(gain[jm], floor_after)) / std::max(level - floor_after, 1e-9);
              if (debug_) std::fprintf(stderr, "limb %d notch %.2f (low %.1f, back %.1f, floor %.1f, level %.1f)\n", k, notch[k], gain[jm], back, floor_after, level);
            }
          }
        }
      };
      // A luma pair's half width dl agrees with d: 0.5 px + 1 % of the width (the limbs
      // are good to 0.1-0.2 px, d to 0.5 %; 0.75 px + 2 % let a shaded limb 2.5 px out
      // through as agreeing: 0.14 deg of bearing, 4 deg of azimuth).
      auto pair_agrees = [&](double dl) { return std::abs(dl - dd) * cam.fx < 0.5 + 0.01 * width_px; };
      // A luma limb th on side k lies on its colour limb: within 3 px + 5 % of the width
      // inside it or 2 px + 2 % outside. JPEG's half-resolution chroma widens the colour
      // zones, so a good luma limb is on or inside its colour limb, and one well outside
      // is a background edge (4 px out at 1.9 and 2.3 m moved the axis by 0.4-0.8 deg and
      // the azimuth by 8-19 deg with one tolerance for both).
      auto on_colour_limb = [&](int k, double th) {
        const double out_px = (k == 0 ? th_side[0] - th : th - th_side[1]) * cam.fx;
        return out_px < 2.0 + 0.02 * width_px && -out_px < 3.0 + 0.05 * width_px;
      };
      // Which limbs to trust: sets gam (and d_w_luma when both agree with the width), or
      // returns the reject code.
      auto pick_limbs = [&]() -> int {
        bool hl = !std::isnan(limb[0]), hr = !std::isnan(limb[1]);
        // A first pass on colour limbs with no luma limb at all, and the outer columns of a
        // side missed the codeword (outer_missed): nothing verifies that side's colour limb, nor the axis and the
        // bearing, and no luma limb can lay a second pass on. A 2.73 m mark 154 whose red
        // zone merged with a red box behind it had both colour limbs 15 px left (all six
        // outer columns on the left on the background) and no luma limb: it read 1.5 deg
        // off in bearing, a detection matching no mark (seed 2040, frame 1760). Now
        // another candidate of the mark reads it 0.001 deg off. (With one luma limb the
        // verified second pass below takes over: a 0.80 m mark whose blue zone merged
        // with a blue wall, its right colour limb 30 px out, reads 0.02 deg off there.)
        // On the 13 fresh seeds 2028-2040 (33,000 frames): no false detection (1 before),
        // 2 reads lost within 4 m (a 3.06 m read 1.4 deg off in bearing, and a 2.98 m one
        // 0.025 deg off), 4 moved, by at most 0.11 deg of azimuth.
        if (!forced && !no_limbs && !hl && !hr && (outer_missed(0) || outer_missed(1))) {
          if (debug_) std::fprintf(stderr, "no luma limb, and outer columns that miss the code\n");
          return 27;
        }
        if (hl && hr) {
          // A pair that disagrees with d, but would agree with one side's inner step to a
          // flat level (scan_limbs): that side's drop was a background echoing the pattern
          // for a few pixels beyond the limb, and the step is the limb. (A 1.82 m mark on
          // a fresh seed, 2031, read 0.154 deg off without it, on its colour axis.) On
          // 30,000 cached frames (seeds 2025-2027): 17 more marks read within 4 m (pairs
          // that contradicted d), no read lost, 31 bearings moved, 22 of them closer, the
          // others by at most 0.027 deg.
          if (!pair_agrees(0.5 * (limb[1] - limb[0])) && !forced && !no_limbs && !merged_seed_) {
            int ka = -1;
            double ea = 0;
            for (int k = 0; k < 2; ++k) {
              // On its colour limb, as a lone luma limb must be (below): a scan about an
              // axis far off makes steps of its own (a 2.0 m mark's inner step 7 px
              // inside its colour limb paired with a background edge 10 px out).
              if (std::isnan(alt_limb[k]) || missing_side == k || !on_colour_limb(k, alt_limb[k])) continue;
              const double dl_k = 0.5 * (k == 1 ? alt_limb[1] - limb[0] : limb[1] - alt_limb[0]);
              const double e = std::abs(dl_k - dd);
              if (pair_agrees(dl_k) && (ka < 0 || e < ea)) {
                ea = e;
                ka = k;
              }
            }
            if (ka >= 0) {
              if (debug_) std::fprintf(stderr, "limb %d: the inner step %.5f, not %.5f\n", ka, alt_limb[ka], limb[ka]);
              limb[ka] = alt_limb[ka];
            }
          }
          const double dl = 0.5 * (limb[1] - limb[0]);
          if (dl > 1e-3) d_w_luma = r / std::sin(dl);
          // Both ends of the ring pattern found, and its width says another distance: the
          // rings were registered with the wrong scale (then the ID is suspect too: a 3.6 m
          // mark read as another ID at 4.3 m had luma limbs 3.56 m apart), or the mark is
          // cut or occluded. Not sound either way, unless the colour silhouette confirms the
          // rings' distance closely: then one luma limb is on a background edge (10 px out
          // at 2.2 m beside a correct one) and is dropped below.
          const bool colour_sound = !forced && !no_limbs && !merged_seed_ && missing_side < 0 &&
                                    std::abs(d_width / d - 1.0) < 0.25 * cfg.max_width_mismatch;
          // A far mark whose luma limbs both lie over a pixel outside its colour limbs,
          // and 10 % or more wider than the rings' distance says: the chroma faded at
          // both limbs (JPEG's widens them otherwise), so the colour silhouette is narrow,
          // and so is the colour extent that registered the rings. The scale is then
          // suspect, and so is the ID: a 4.7 m mark 13 with both 12 % short read as 229
          // (the pair of section 4). On 30,000 cached frames it cost 5 reads.
          if (joint && d_w_luma > 0 && std::min(th_side[0] - limb[0], limb[1] - th_side[1]) * cam.fx > 1.0 &&
              std::abs(d_w_luma / d - 1.0) > 0.10) {
            if (debug_) std::fprintf(stderr, "luma pair outside both colour limbs, d_w %.3f d %.3f\n", d_w_luma, d);
            return 30;
          }
          if ((!(d_w_luma > 0) || std::abs(d_w_luma / d - 1.0) > cfg.max_width_mismatch) && !colour_sound) {
            if (debug_) std::fprintf(stderr, "luma limbs %.5f %.5f (colour %.5f %.5f) d_w %.3f d %.3f\n", limb[0], limb[1], th_l, th_r, d_w_luma, d);
            return 27;
          }
          // Both limbs agree with the distance (pair_agrees): the axis is their middle.
          if (d_w_luma > 0 && pair_agrees(dl)) {
            gam = 0.5 * (limb[0] + limb[1]);
          } else {
            // They disagree (a background edge next to one limb): keep the one closer to
            // its colour limb, as if it were the only one.
            d_w_luma = -1;
            const bool left = std::abs(limb[0] - th_side[0]) < std::abs(limb[1] - th_side[1]);
            hl = left;
            hr = !left;
            // In a second pass the trusted side and the width set both limbs: a luma pair
            // that contradicts them leaves no way to tell the occluded side (an occluder's
            // edge makes the colour and the luma limb agree there). Not sound.
            if (forced) return 28;
          }
        }
        if (hl != hr && missing_side < 0 && std::abs(d_width / d - 1.0) <= cfg.max_width_mismatch) {
          // One luma limb (the other side's background carries a pattern, or a dark
          // background hides a dark limb) on a sound colour silhouette: it and the width
          // d implies beat both colour limbs, if it agrees with its colour limb to a few
          // pixels (on_colour_limb). (An unsound silhouette goes to the verified second pass
          // below.)
          const int k = hl ? 0 : 1;
          if (on_colour_limb(k, limb[k])) gam = k == 0 ? limb[0] + dd : limb[1] - dd;
        }
        if (debug_) std::fprintf(stderr, "luma limbs %.5f %.5f (colour %.5f %.5f) gamma %.5f -> %.5f d_w %.3f\n", limb[0], limb[1], th_l, th_r, gamma, gam, d_w_luma);
        return 0;
      };
      // The result of a scan and pick, to keep while another is tried (its limbs' notches
      // too: the notch test below must see the limbs it acts on).
      struct Picked {
        double limb[2], gam, d_w_luma, notch[2];
      };
      auto picked = [&]() { return Picked{{limb[0], limb[1]}, gam, d_w_luma, {notch[0], notch[1]}}; };
      auto restore = [&](const Picked& p) {
        limb[0] = p.limb[0];
        limb[1] = p.limb[1];
        gam = p.gam;
        d_w_luma = p.d_w_luma;
        notch[0] = p.notch[0];
        notch[1] = p.notch[1];
      };
      // The limbs scanned about axis g, and which of them to trust (pick_limbs).
      auto scan_and_pick = [&](double g) {
        scan_limbs(g);
        gam = gamma;
        d_w_luma = -1;
        return pick_limbs();
      };
      int rc = scan_and_pick(gamma);
      if (rc == 27 && !std::isnan(limb[0]) && !std::isnan(limb[1])) {
        // The luma pair contradicts d and the colour silhouette cannot tell which limb is
        // off. The scan's axis may be: a zone merged with a neighbour's on one side moves
        // it by a few pixels, and the other side's scan then runs on a neighbour's or a
        // background's pattern (a 1.9 m mark whose right limb scan ran on into another
        // mark: pair 2.18 m). Scan again about each luma limb with the half width d
        // implies, and go on only if both limbs then agree with d closely. On 30,000
        // cached frames: 6 more marks read within 4 m, no other read changed.
        const double l0 = limb[0], l1 = limb[1];
        for (int k = 0; k < 2 && rc; ++k) {
          const double g_k = k == 0 ? l0 + dd : l1 - dd;
          if (debug_) std::fprintf(stderr, "scan about limb %d: %.5f\n", k, g_k);
          rc = scan_and_pick(g_k);
          if (rc == 0 && !(d_w_luma > 0)) rc = 27;
        }
      }
      if (rc) return reject(rc);
      if (std::abs(gam - gamma) * cam.fx > 1.0) {
        // The limbs moved the axis: scan again about it, and keep the first result unless
        // the second also refines the axis.
        const Picked first = picked();
        if (debug_) std::fprintf(stderr, "scan again about %.5f\n", gam);
        if (scan_and_pick(gam) != 0 || gam == gamma) restore(first);
      }
      if (d_w_luma > 0 && width_px >= kNotchWidthPx && (notch[0] > kNotch) != (notch[1] > kNotch)) {
        // One limb notched (above): the scan's axis lies away from that limb, and the
        // pair's middle cannot show it (scanned about an axis 1 px off, that 0.70 m mark's
        // limbs put their middle back on it: both move with the axis). Step the axis
        // towards the notched limb, half a pixel at a time up to 3 px, and take the first
        // scan whose limbs both agree with d without a notch; stop where the notch stops
        // shrinking (a background with a pattern of its own, not the axis), and keep
        // these limbs if no scan is clean. On 30,000 cached frames (seeds 2025-2027) it
        // moved 33 bearings within 3 m, 29 of them closer (0.137 -> 0.033 deg on that
        // mark; 0.044-0.078 -> 0.001-0.029 deg on 16 others within 1.6 m) and 4 by
        // 0.004-0.016 deg farther, for no measurable time.
        const Picked first = picked();
        const int k = notch[0] > kNotch ? 0 : 1;
        const double towards = k == 0 ? -1.0 : 1.0;
        double last = notch[k];
        bool clean = false;
        for (int s = 1; s <= 6 && !clean; ++s) {
          const double g_s = first.gam + towards * 0.5 * s / cam.fx;
          if (debug_) std::fprintf(stderr, "notched: scan about %.5f\n", g_s);
          const int rc_s = scan_and_pick(g_s);
          clean = rc_s == 0 && d_w_luma > 0 && notch[0] <= kNotch && notch[1] <= kNotch;
          if (notch[k] >= last) break;  // not the axis: the background's own structure
          last = notch[k];
        }
        if (!clean) restore(first);
      }
    }
  }
  // The seed's centre is no axis; a merged seed's zones are no silhouette.
  if ((no_limbs || merged_seed_) && d_w_luma < 0) return reject(23);
  // A pass on the luma limbs (a second one, verified by them: every test of a pass, the ID
  // included, runs again on its columns); into det when it holds.
  auto on_luma_limbs = [&]() {
    const double limbs[2] = {luma_limb[0], luma_limb[1]};
    Detection dk;
    if (debug_) std::fprintf(stderr, "again on the luma limbs %.5f %.5f\n", limbs[0], limbs[1]);
    if (!measure(T, B, dk, limbs, true)) return false;
    det = dk;
    return true;
  };
  if (outer_unsound) {
    // The columns (about the seed's centre, or a second pass's trusted limb) missed the
    // mark on one side. When both luma limbs agree with the rings' distance they are the
    // silhouette: measure again on them. On 30,000 cached frames (seeds 2025-2027): 98
    // more marks read within 4 m (7 of them from second passes), no wrong ID and no false
    // detection; every bad azimuth among them (3 beyond 3.9 m) is flagged by its
    // azimuth margin.
    return (d_w_luma > 0 && on_luma_limbs()) || reject(24);
  }
  if (gam != gamma) {
    // The distance again with the refined axis.
    const double d2 = axis_distance(gam);
    if (d2 > 0) d = d2;
  }
  const double mismatch = std::abs((d_w_luma > 0 && gam != gamma ? d_w_luma : d_width) / d - 1.0);
  if (!forced && d_w_luma > 0 && gam != gamma && std::abs(d_width / d - 1.0) > cfg.max_width_mismatch) {
    // Both luma limbs agree with the rings' distance, but the colour silhouette the
    // columns were laid on does not (a blue box against the bottom zone and a dark one
    // behind the top: colour limbs 6.6 m apart on a 2.6 m mark). The columns then cover
    // only the middle of the face, +-20 deg, where the azimuth pattern is ambiguous (one
    // read 143 deg off). Measure again on the luma limbs; keep this pass if that fails.
    std::copy(cols.begin(), cols.begin() + ncol, cols_first_.begin());
    if (on_luma_limbs()) return true;
    std::copy(cols_first_.begin(), cols_first_.begin() + ncol, cols.begin());
  }
  if (debug_) std::fprintf(stderr, "cand uc=%d d_width=%.3f d=%.3f gamma=%.4f nd=%d limbs=%d,%d forced=%d\n", uc, d_width, d, gamma, nd,
                          zn[0][0] + zn[1][0], zn[0][1] + zn[1][1], forced != nullptr);
  if (!forced && gam == gamma && (mismatch > 0.5 * cfg.max_width_mismatch || missing_side >= 0)) {
    // The silhouette disagrees with the height (or one limb is missing): one colour zone
    // merged with a background of its colour on one side, or the mark is cut or
    // occluded. The distance from the rings is sound; trust one limb at a time, with the
    // width that distance implies, and keep a pass only when every column decodes (the
    // outer ones sample the background if the trusted limb was the wrong one). Between
    // half the tolerance and the tolerance, the first measurement stands if neither
    // second pass does.
    const bool unsound = mismatch > cfg.max_width_mismatch || missing_side >= 0;
    if (!(d > 1.02 * r)) return reject(14);
    const double dd = std::asin(r / d);
    Detection best;
    bool ok = false;
    std::copy(cols.begin(), cols.begin() + ncol, cols_first_.begin());
    for (int k = 0; k < 2; ++k) {
      // The side's luma limb when it was found (the end of the ring pattern, whatever
      // the background), else its colour limb.
      const bool luma = !std::isnan(luma_limb[k]);
      if (k == missing_side && !luma) continue;
      const double lk = luma ? luma_limb[k] : th_side[k];
      const double g_k = k == 0 ? lk + dd : lk - dd;
      const double limbs[2] = {g_k - dd, g_k + dd};
      Detection dk;
      if (measure(T, B, dk, limbs) && (!ok || dk.quality > best.quality)) {
        best = dk;
        ok = true;
      }
    }
    if (ok) {
      det = best;
      return true;
    }
    if (unsound) return reject(14);
    std::copy(cols_first_.begin(), cols_first_.begin() + ncol, cols.begin());  // the first pass's
    // A suspect silhouette whose second passes failed keeps its first measurement only
    // on a clear read: a 3.6 m mark behind an occluder, squeezed by a registration at the
    // edge of the search, passed as another ID at 4.3 m with margin 0.122.
    if (margin < 1.5 * cfg.min_id_margin) return reject(14);
  }

  // --- Azimuth (section 7): edge fractions in both zones, robust 1-D fit over alpha. ---
  const double Ax2 = d * std::cos(gam), Ay2 = d * std::sin(gam);
  const double c0 = s.coarse_top(), c1 = c0 + s.coarse_zone, f0 = s.fine_top(), f1 = f0 + s.fine_zone;
  int nfit = 0;
  for (int c = 0; c < ncol; ++c) {
    Column& col = cols[c];
    col.f_coarse = col.f_fine = -1;
    if (!col.valid) continue;
    // Surface angle of this line for the refined distance: ray-circle intersection.
    {
      const double ux = std::cos(col.theta), uy = std::sin(col.theta);
      const double proj = ux * Ax2 + uy * Ay2;
      const double disc = r * r - (d * d - proj * proj);
      if (disc < 0) {
        col.valid = false;
        continue;
      }
      const double rho = proj - std::sqrt(disc);
      const double qx = rho * ux - Ax2, qy = rho * uy - Ay2;  // axis -> surface point
      const double vx = -std::cos(gam), vy = -std::sin(gam);  // axis -> camera
      const double rx = -std::sin(gam), ry = std::cos(gam);   // viewer's right
      col.psi = std::atan2(qx * rx + qy * ry, qx * vx + qy * vy);
    }
    auto idx = [&](double Y) { return (col.a + col.b * Y - col.y0) / col.dy; };
    // Coarse: dark hangs from the top colour; first dark -> light crossing going down.
    if (s.coarse_zone > 0) {
      const int i0 = std::max(1, static_cast<int>(idx(c0 + 0.3 * s.edge_margin * s.coarse_zone)));
      const int i1 = std::min(col.n - 1, static_cast<int>(idx(c1 + 0.6 * s.guard_top)));
      for (int i = i0; i <= i1; ++i) {
        const double l0 = col.lum[i - 1] - col.thr, l1 = col.lum[i] - col.thr;
        if (l0 < 0 && l1 >= 0) {
          const double y = col.y0 + (i - 1 + l0 / (l0 - l1)) * col.dy;
          col.f_coarse = ((y - col.a) / col.b - c0) / s.coarse_zone;
          break;
        }
      }
    }
    // Fine: dark stands on the bottom colour; first light -> dark crossing going up.
    {
      const int i1 = std::min(col.n - 1, static_cast<int>(idx(f1 - 0.3 * s.edge_margin * s.fine_zone)));
      const int i0 = std::max(1, static_cast<int>(idx(f0 - 0.6 * s.guard_bottom)));
      for (int i = i1; i > i0; --i) {
        const double l1 = col.lum[i] - col.thr, l0 = col.lum[i - 1] - col.thr;
        if (l1 < 0 && l0 >= 0) {
          const double y = col.y0 + (i - 1 + l0 / (l0 - l1)) * col.dy;
          col.f_fine = (f1 - (y - col.a) / col.b) / s.fine_zone;
          break;
        }
      }
    }
    if (col.f_coarse >= 0 || col.f_fine >= 0) ++nfit;
  }
  if (nfit < std::max(5, static_cast<int>(cfg.min_azimuth_inliers * ncol))) return reject(15);
  // Residuals in units of a cap: 1 px, or 5 % of the zone on near marks (where the
  // edges are many pixels long and a pixel is a small error); truncated at 1.
  // The grid below steps 2 deg, and the coded pattern's steepest slope (15 deg) moves the
  // edge by 5 % of the zone per degree: with the fit's cap a near mark's true azimuth,
  // up to 1 deg from the nearest grid point, has its columns at the truncation there, and
  // a wrong azimuth where a third of them fit by chance costs less (a 0.71 m mark at
  // 317 deg: the grid's best 75 deg off with 16 of 36 inliers, 0.2 of its cost at the
  // truth after refinement). The grid therefore scores with twice the cap, under which
  // every column within 1 deg of the truth costs at most a quarter.
  const double trunc2 = 1.0;
  constexpr double kFitCap = 0.05, kGridCap = 0.10;
  auto scaled = [](double frac_err, double zone_h_px, double cap) { return frac_err * zone_h_px / std::max(1.0, cap * zone_h_px); };
  auto cost = [&](double alpha, int* inl, double cap) {
    double acc = 0;
    int in = 0;
    for (int c = 0; c < ncol; ++c) {
      const Column& col = cols[c];
      if (!col.valid) continue;
      const double a = alpha + col.psi;
      if (col.f_coarse >= 0) {
        const double e = scaled(col.f_coarse - coarse_fraction(s, a), s.coarse_zone * col.zone_px, cap);
        const double e2 = std::min(e * e, trunc2);
        acc += e2;
        in += e2 < trunc2 ? 1 : 0;
      }
      if (col.f_fine >= 0) {
        const double e = scaled(col.f_fine - fine_at(a), s.fine_zone * col.zone_px, cap);
        const double e2 = std::min(e * e, trunc2);
        acc += e2;
        in += e2 < trunc2 ? 1 : 0;
      }
    }
    if (inl) *inl = in;
    return acc;
  };
  // Coarse grid (2 deg: well inside one zigzag tooth), then two local refinements.
  double grid_cost[180];
  for (int k = 0; k < 180; ++k) grid_cost[k] = cost(kTau * k / 180.0, nullptr, kGridCap);
  auto refine = [&](double* a_best, double* c_best) {
    for (double step : {0.25 * kPi / 180, 0.03 * kPi / 180}) {
      const double centre = *a_best;
      for (int k = -8; k <= 8; ++k) {
        const double a = centre + k * step;
        const double cst = cost(a, nullptr, kFitCap);
        if (cst < *c_best) {
          *c_best = cst;
          *a_best = a;
        }
      }
    }
  };
  const int k1 = static_cast<int>(std::min_element(grid_cost, grid_cost + 180) - grid_cost);
  double best_a = kTau * k1 / 180.0, best_c = cost(best_a, nullptr, kFitCap);  // the fit's cap from here on
  refine(&best_a, &best_c);
  // The azimuth's margin: how much worse the best fit 20 deg or more away is. Far marks'
  // fine zones are 3-4 px tall, where the coded pattern's smallest spread under a shift
  // (0.09 of the zone) is a third of a pixel, so another part of the pattern can fit as
  // well: reads more than 6 deg off had margins under 0.05 (18 of 25 in 3,000 cached
  // rooms, all beyond 3 m), reads within 6 deg a median of 0.25.
  double second_a = 0, second_c = 1e18;
  for (int k = 0; k < 180; ++k)
    if (std::abs(wrappi(kTau * k / 180.0 - best_a)) >= 20 * kPi / 180 && grid_cost[k] < second_c) {
      second_c = grid_cost[k];
      second_a = kTau * k / 180.0;
    }
  if (second_c < 1e17) {
    second_c = cost(second_a, nullptr, kFitCap);
    refine(&second_a, &second_c);
  }
  int inliers = 0;
  cost(best_a, &inliers, kFitCap);
  if (debug_) for (int c = 0; c < ncol; ++c) if (cols[c].valid) std::fprintf(stderr, "col %d psi=%.4f fc=%.4f ff=%.4f zpx=%.2f\n", c, cols[c].psi, cols[c].f_coarse, cols[c].f_fine, cols[c].zone_px);
  int nmeas = 0;
  for (int c = 0; c < ncol; ++c)
    if (cols[c].valid) nmeas += (cols[c].f_coarse >= 0) + (cols[c].f_fine >= 0);
  const double inlier_frac = nmeas ? static_cast<double>(inliers) / nmeas : 0.0;
  if (inlier_frac < cfg.min_azimuth_inliers) return reject(16);
  det.azimuth_margin = second_c < 1e17 && nmeas ? std::max(0.0, second_c - best_c) / nmeas : 0.0;

  if (debug_) std::fprintf(stderr, "final id=%d margin=%.3f rms=%.3f d=%.2f\n", id, margin, rms, d);
  det.id = id;
  det.distance = d;
  det.bearing = wrappi(-gam);
  det.azimuth = wrap2pi(best_a);
  // The image box of the cylinder as measured (axis, distance, extent), not of the seed's
  // blobs: a zone merged with clutter or with the next robot's zone would widen it, and
  // the box decides which overlapping candidates are one mark.
  {
    const double zf = (d - r) * std::cos(gam);  // depth of the front line, where yn_* were read
    const double Yt = yn_top * zf, Yb2 = yn_bot * zf;
    const double ax = d * std::sin(gam), az = d * std::cos(gam);
    const double pv = std::acos(std::min(1.0, r / d));
    double u0 = 1e9, u1 = -1e9, v0 = 1e9, v1 = -1e9;
    for (int i = 0; i <= 8; ++i) {
      const double p = gam + kPi + pv * (i / 4.0 - 1.0);  // surface angle seen from the axis
      const double px = ax + r * std::sin(p), pz = az + r * std::cos(p);
      if (!(pz > 1e-6)) continue;
      for (const double Y : {Yt, Yb2}) {
        double u, v;
        cam.project_normalized(px / pz, Y / pz, &u, &v);
        if (!std::isfinite(u) || !std::isfinite(v)) continue;
        u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
      }
    }
    if (!(u1 > u0 && v1 > v0)) return reject(26);
    const int bx0 = static_cast<int>(std::floor(u0)), by0 = static_cast<int>(std::floor(v0));
    det.box = cv::Rect(bx0, by0, static_cast<int>(std::ceil(u1)) - bx0, static_cast<int>(std::ceil(v1)) - by0) &
              cv::Rect(0, 0, img->cols, img->rows);
  }
  det.quality = std::clamp(margin / 0.6, 0.0, 1.0) * inlier_frac *
                std::clamp(1.0 - mismatch / cfg.max_width_mismatch, 0.0, 1.0);
  if (debug_) std::fprintf(stderr, "accept id %d distance %.3f m quality %.2f\n", det.id, det.distance, det.quality);
  return true;
}

void MarkDetector::Impl::detect(const cv::Mat& bgr, std::vector<Detection>& out) {
  out.clear();
  if (bgr.empty() || bgr.rows < 8 || bgr.cols < 8) return;
  img = &bgr;
  failed_extents_.clear();
  classify(bgr);
  find_blobs(mask_top, tops);
  find_blobs(mask_bottom, bottoms);
  if (debug_) {
    for (const Blob& b : tops) std::fprintf(stderr, "top blob [%d,%d]x[%d,%d] area %d\n", b.x0, b.x1, b.y0, b.y1, b.area);
    for (const Blob& b : bottoms) std::fprintf(stderr, "bottom blob [%d,%d]x[%d,%d] area %d\n", b.x0, b.x1, b.y0, b.y1, b.area);
  }
  cand.clear();
  const MarkSpec& s = spec;
  const double centre_gap = 1.0 - 0.5 * s.top_colour - 0.5 * s.bottom_colour;
  auto covered = [&](double x, double y) {
    for (const Detection& d : cand)
      if (x >= d.box.x && x <= d.box.x + d.box.width && y >= d.box.y && y <= d.box.y + d.box.height) return true;
    return false;
  };
  // The first colour run in column u (3 px averaged, at least the plateau chroma),
  // scanning rows from `from` to `to` (either way): *row is where it starts, or for red
  // (scanning up) the row below its lowest one, the zone's bottom edge.
  const float min_plateau = static_cast<float>(cfg.min_dominance * cfg.min_chroma);
  auto partner_run = [&](int u, int from, int to, bool red, int* row) {
    if (u < 1 || u > img->cols - 2) return false;
    from = std::clamp(from, 0, img->rows - 1);
    to = std::clamp(to, 0, img->rows - 1);
    const int step = to < from ? -1 : 1;
    for (int v = from; v != to + step; v += step) {
      const uint8_t* p = img->ptr<uint8_t>(v) + 3 * (u - 1);
      int c = 0;
      for (int k = 0; k < 3; ++k, p += 3) c += red ? red_chroma(p) : blue_chroma(p);
      if (c >= 3 * min_plateau) {
        *row = red ? v + 1 : v;
        return true;
      }
    }
    return false;
  };
  // Whether column u's luma between rows v0 and v1 alternates like rings: a contrast of 25
  // grey levels or more (as a column needs) and 4 or more crossings of its middle level
  // (guard -> start ring ... stop ring -> guard makes at least 4 for every codeword).
  auto rings_between = [&](int u, int v0, int v1) {
    float L[512];
    const int n = std::min(512, v1 - v0 + 1);
    if (n < 8 || u < 1 || u > img->cols - 2 || v0 < 0 || v0 + n > img->rows) return false;
    float lo = 1e9f, hi = -1e9f;
    for (int i = 0; i < n; ++i) {
      const uint8_t* p = img->ptr<uint8_t>(v0 + i) + 3 * (u - 1);
      float y = 0;
      for (int k = 0; k < 3; ++k, p += 3) y += luma_of(p);
      L[i] = y / 3;
      lo = std::min(lo, L[i]);
      hi = std::max(hi, L[i]);
    }
    if (hi - lo < 25) return false;
    const float mid = 0.5f * (lo + hi), hyst = 0.1f * (hi - lo);
    int crossings = 0, state = 0;
    for (int i = 0; i < n; ++i) {
      const int now = L[i] > mid + hyst ? 1 : L[i] < mid - hyst ? -1 : state;
      if (state != 0 && now != state) ++crossings;
      state = now;
    }
    return crossings >= 4;
  };
  const double h_per_w = s.height_m / (2.0 * s.radius_m) * 1.06;  // limbs read a bit narrow
  // A lone zone Z (the top one, or the bottom one) whose expected partner height h comes
  // from its width: the other zone where a colour run in Z's central column starts (blue,
  // below a top zone) or ends (red, above a bottom zone), if that makes the mark
  // kLoneNarrow-kLoneTaller times as tall as h says, the run spans a quarter width either
  // side and the rows between alternate like rings. True when that candidate measured.
  auto partner_from_run = [&](const Blob& Z, bool top_zone, double h) {
    const int dir = top_zone ? 1 : -1;  // from Z towards its partner, in rows
    const int u = static_cast<int>(std::lround(Z.cx));
    const int from = top_zone ? Z.y1 + 1 : Z.y0 - 1;
    const int to = top_zone ? static_cast<int>(Z.y0 + kLoneTaller * h) + 1 : static_cast<int>(Z.y1 - kLoneTaller * h) - 1;
    int e = -1;
    if (!partner_run(u, from, to, !top_zone, &e)) return false;
    const double h2 = top_zone ? (e - Z.y1) / (1.0 - s.top_colour - s.bottom_colour) : (Z.y1 - e) / (1.0 - s.top_colour);
    if (!(h2 >= kLoneNarrow * h && h2 <= kLoneTaller * h)) return false;
    const int q = static_cast<int>(0.25 * h2 / h_per_w);
    for (const int uq : {u - q, u + q}) {
      int eq = -1;
      if (!partner_run(uq, e - 2 * dir, e + 3 * dir, !top_zone, &eq) || std::abs(eq - e) > 2) return false;
    }
    if (!(top_zone ? rings_between(u, Z.y1, e) : rings_between(u, e, Z.y0))) return false;
    Blob P = Z;
    if (top_zone) {
      P.y0 = e;
      P.y1 = static_cast<int>(e + s.bottom_colour * h2) + 1;
    } else {
      P.y1 = e;
      P.y0 = static_cast<int>(e - s.top_colour * h2);
    }
    P.cy = 0.5 * (P.y0 + P.y1);
    if (debug_) std::fprintf(stderr, "lone %s: partner run at %d, %.2f times the width's height\n", top_zone ? "top" : "bottom", e, h2 / h);
    if (top_zone ? P.y1 > img->rows : P.y0 < 0) return false;
    Detection det;
    if (!(top_zone ? measure_candidate(Z, P, det) : measure_candidate(P, Z, det))) return false;
    cand.push_back(det);
    return true;
  };
  used_bottom.assign(bottoms.size(), 0);
  pair_measured.assign(tops.size() * bottoms.size(), 0);
  for (size_t ti = 0; ti < tops.size(); ++ti) {
    const Blob& T = tops[ti];
    const int tw = T.x1 - T.x0;
    bool paired = false;
    for (size_t j = 0; j < bottoms.size(); ++j) {
      const Blob& B = bottoms[j];
      if (B.cy <= T.cy) continue;
      const int bw = B.x1 - B.x0;
      const double h_est = (B.cy - T.cy) / centre_gap;  // [px] mark height
      if (h_est < cfg.min_height_px) continue;
      if (std::abs(B.cx - T.cx) > 0.35 * std::max(tw, bw)) continue;
      if (tw > 1.6 * bw + 4 || bw > 1.6 * tw + 4) continue;
      const double th = T.y1 - T.y0, bh = B.y1 - B.y0;
      if (th > 2.0 * s.top_colour * h_est + 3 || bh > 2.0 * s.bottom_colour * h_est + 3) continue;
      // Width vs height: 2r/H times the height, loosely (perspective, limb shading).
      const double w_exp = h_est * 2.0 * s.radius_m / s.height_m;
      const double w = 0.5 * (tw + bw);
      if (w < 0.45 * w_exp - 3 || w > 1.6 * w_exp + 4) continue;
      // A pairing that fails leaves both zones free for the lone-zone seeds below: a zone
      // whose partner merged with the background often pairs with clutter first.
      Detection det;
      pair_measured[ti * bottoms.size() + j] = 1;
      if (measure_candidate(T, B, det)) {
        cand.push_back(det);
        paired = true;
        used_bottom[j] = 1;
      }
    }
    // A lone top zone (its bottom zone merged with a background of the same colour, or
    // too dim for the blobs): a bottom zone where a blue run in the central column puts
    // it (if that makes the mark taller than its blob's width says), else where the width
    // says it should be.
    if (!paired && tw >= 8 && (T.y1 - T.y0) * 3 <= tw && !covered(T.cx, T.cy)) {
      const double h = tw * h_per_w;
      if (partner_from_run(T, true, h)) continue;
      Blob B = T;
      B.y1 = static_cast<int>(T.y0 + h);
      B.y0 = static_cast<int>(B.y1 - s.bottom_colour * h);
      B.cy = 0.5 * (B.y0 + B.y1);
      Detection det;
      if (measure_candidate(T, B, det)) cand.push_back(det);
    }
  }
  for (size_t j = 0; j < bottoms.size(); ++j) {
    const Blob& B = bottoms[j];
    const int bw = B.x1 - B.x0;
    if (used_bottom[j] || bw < 8 || (B.y1 - B.y0) * 3 > bw || covered(B.cx, B.cy)) continue;
    const double h = bw * h_per_w;
    if (partner_from_run(B, false, h)) continue;  // as for a lone top zone
    Blob T = B;
    T.y0 = static_cast<int>(B.y1 - h);
    T.y1 = static_cast<int>(T.y0 + s.top_colour * h) + 1;
    T.cy = 0.5 * (T.y0 + T.y1);
    if (T.y0 < 0) continue;
    Detection det;
    if (measure_candidate(T, B, det)) cand.push_back(det);
  }
  // Zones merged on both sides (the red zone with a red box behind, the blue one with a
  // blue floor; or with the zones of the next robot in the image): the blobs' shapes
  // pass no test above, but the mark is where a top and a bottom blob overlap in x. Each
  // stretch of such an overlap that no detection covers yet is a seed, its height the
  // one its width implies, at each of the lowest red-run ends in its central column.
  {
    constexpr int kMergedSeeds = 6;  // measure() calls for merged seeds per frame (12 read no more)
    constexpr int kRestSeeds = 2;    // and for what a mark found in a stretch leaves free
    merged_seed_ = true;
    // Seeds already tried: the same top blob over several bottom blobs (a striped box
    // is one blue blob per stripe) gives the same overlap and red-run end again.
    int tried[kMergedSeeds + kRestSeeds][3], ntried = 0, nrest = 0;
    auto seeds_left = [&]() { return ntried - nrest < kMergedSeeds; };
    // Red-run ends (red -> not red going down) in column u over T's rows, lowest first,
    // up to 3. A run counts when it has a sample as saturated as print (kPrintSaturation):
    // white print under coloured light reaches the plateau chroma, and each white ring
    // ended a run (a 1.52 m mark on an orange wall had its red zone's edge sixth, past the
    // three tried).
    auto red_run_ends = [&](const Blob& T, int u, int* ends) {
      int ne = 0;
      const int ya = std::max(1, T.y0), yb = std::min(img->rows - 2, T.y1 + 1);
      int run_end = -1;
      bool run_print = false;
      for (int v = yb; v >= ya - 1 && ne < 3; --v) {
        const uint8_t* px = img->ptr<uint8_t>(v) + 3 * u;
        const int c = v >= ya ? red_chroma(px) : 0;
        if (c >= min_plateau) {
          if (run_end < 0) run_end = v + 1, run_print = false;
          run_print = run_print || c >= kPrintSaturation * luma_of(px);
          continue;
        }
        if (run_end >= 0 && run_print) ends[ne++] = run_end;
        run_end = -1;
      }
      return ne;
    };
    // One seed: the stretch [x0, x1] of blobs T and B, its red zone ending at row `end`,
    // height h. kSeedFound: measured and kept; kSeedStop: a detection already covers it,
    // or no seeds are left; kSeedNext: outside the image, tried before, or failed. A rest
    // seed (what a mark found in the stretch leaves free) draws on its own budget: a rest
    // that held no mark once took the last seed of a 2.47 m mark merged with a wall.
    enum { kSeedNext, kSeedFound, kSeedStop };
    auto merged_seed = [&](const Blob& T, const Blob& B, int x0, int x1, int end, double h, bool rest) {
      if (rest ? nrest >= kRestSeeds : !seeds_left()) return kSeedStop;
      Blob Tm = T, Bm = B;
      Tm.x0 = Bm.x0 = x0;
      Tm.x1 = Bm.x1 = x1;
      Tm.cx = Bm.cx = 0.5 * (x0 + x1);
      Tm.y1 = end;
      Tm.y0 = static_cast<int>(end - s.top_colour * h);
      Bm.y1 = static_cast<int>(Tm.y0 + h);
      Bm.y0 = static_cast<int>(Bm.y1 - s.bottom_colour * h);
      if (Tm.y0 < 0 || Bm.y1 > img->rows) return kSeedNext;
      Tm.cy = 0.5 * (Tm.y0 + Tm.y1);
      Bm.cy = 0.5 * (Bm.y0 + Bm.y1);
      if (covered(Tm.cx, 0.5 * (Tm.cy + Bm.cy))) return kSeedStop;
      for (int q = 0; q < ntried; ++q)
        if (std::abs(tried[q][0] - x0) <= 2 && std::abs(tried[q][1] - x1) <= 2 && std::abs(tried[q][2] - end) <= 2) return kSeedNext;
      tried[ntried][0] = x0, tried[ntried][1] = x1, tried[ntried][2] = end;
      ++ntried;
      nrest += rest;
      Detection det;
      if (!measure(Tm, Bm, det)) return kSeedNext;
      cand.push_back(det);
      return kSeedFound;
    };
    // Seeds the part of the stretch of blobs T and B that existing detections leave free
    // (trimmed on either side; [*x0, *x1]) at its central column's red-run ends, with the
    // height its width implies. kSeedStop too when that part is too narrow or too low.
    auto seed_stretch = [&](const Blob& T, const Blob& B, bool rest, int* x0, int* x1) -> int {
      *x0 = std::max(T.x0, B.x0), *x1 = std::min(T.x1, B.x1);
      for (const Detection& d : cand) {
        const int d0 = d.box.x, d1 = d.box.x + d.box.width;
        if (d1 <= *x0 || d0 >= *x1) continue;
        if (d0 - *x0 >= *x1 - d1) *x1 = std::min(*x1, d0);
        else *x0 = std::max(*x0, d1);
      }
      const int uc = (*x0 + *x1) / 2;
      const double h = (*x1 - *x0) * h_per_w;
      if (*x1 - *x0 < 8 || h < cfg.min_height_px || uc < 2 || uc > img->cols - 3) return kSeedStop;
      int ends[3];
      const int ne = red_run_ends(T, uc, ends);
      int got = kSeedNext;
      for (int e = 0; e < ne && got == kSeedNext; ++e) got = merged_seed(T, B, *x0, *x1, ends[e], h, rest);
      return got;
    };
    for (size_t ti = 0; ti < tops.size(); ++ti) {
      const Blob& T = tops[ti];
      for (size_t j = 0; j < bottoms.size(); ++j) {
        const Blob& B = bottoms[j];
        if (!seeds_left()) break;
        if (pair_measured[ti * bottoms.size() + j]) continue;  // a regular pair, measured above
        if (std::min(T.x1, B.x1) - std::max(T.x0, B.x0) < 8 || B.y1 <= T.y0 + 8) continue;
        int x0, x1;
        const int got = seed_stretch(T, B, false, &x0, &x1);
        if (got == kSeedFound) {
          // Two robots side by side make one stretch (their zones merged, and with a red
          // box behind both), whose seed finds one of them (a 2.06 m mark beside a 1.52 m
          // one, four frames of one scene): what that mark leaves free seeds once more.
          seed_stretch(T, B, true, &x0, &x1);
          continue;
        }
        if (got == kSeedStop || !seeds_left()) continue;
        const int w = x1 - x0;
        // A zone merged sideways with a box of its colour as well (a 1.67 m mark's blue
        // zone with a blue stripe of the box beside it): the stretch is both, and the
        // height its width implies is the two together. The blue blob's top row jumps
        // where the mark ends (8 px there), so each piece of the stretch between jumps
        // of over 2 px, 8 px wide or more, seeds once more: at the first red-run end of
        // its central column that lies, from the piece's top row, the height its width
        // implies to 20 %, with that height.
        std::vector<int> top_row(w + 1, -1);
        for (int u = x0; u <= x1; ++u)
          for (int v = std::max(0, B.y0); v <= std::min(img->rows - 1, B.y1); ++v)
            if (blue_chroma(img->ptr<uint8_t>(v) + 3 * u) >= min_plateau) {
              top_row[u - x0] = v;
              break;
            }
        for (int p0 = 0; p0 <= w && seeds_left();) {
          int p1 = p0;
          if (top_row[p0] >= 0)
            while (p1 < w && top_row[p1 + 1] >= 0 && std::abs(top_row[p1 + 1] - top_row[p1]) <= 2) ++p1;
          const int pw = p1 - p0, q0 = p0;
          p0 = p1 + 1;
          if (top_row[q0] < 0 || pw < 8 || pw >= w - 4) continue;  // no blue, too narrow, or the whole stretch
          const int pu = x0 + (q0 + p1) / 2, t_row = top_row[(q0 + p1) / 2];
          const double hw = pw * h_per_w;
          int pends[3];
          const int pne = red_run_ends(T, pu, pends);
          for (int e = 0; e < pne; ++e) {
            const double hv = (t_row - pends[e]) / (1.0 - s.top_colour - s.bottom_colour);
            if (!(hv >= 0.8 * hw && hv <= 1.25 * hw) || hv < cfg.min_height_px) continue;
            merged_seed(T, B, x0 + q0, x0 + p1, pends[e], hv, false);
            break;
          }
        }
      }
    }
    merged_seed_ = false;
  }
  // One detection per mark: keep the best of overlapping ones.
  std::sort(cand.begin(), cand.end(), [](const Detection& a, const Detection& b) { return a.quality > b.quality; });
  for (const Detection& d : cand) {
    bool dup = false;
    for (const Detection& o : out) {
      const double inter = (d.box & o.box).area();
      if (inter > 0.3 * std::min(d.box.area(), o.box.area())) dup = true;
    }
    if (!dup) out.push_back(d);
  }
  img = nullptr;
}

void DetectorConfig::validate() const {
  auto bad = [](const char* field, const std::string& what) {
    throw Error(std::string("DetectorConfig: ") + field + ": " + what);
  };
  if (min_chroma < 0 || min_chroma > 255) bad("min_chroma", "expected 0-255 grey levels, got " + std::to_string(min_chroma));
  auto in = [&](const char* field, double v, double lo, double hi, bool lo_open) {
    if (!std::isfinite(v) || v < lo || (lo_open && v == lo) || v > hi) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "expected %s%g, %g], got %g", lo_open ? "(" : "[", lo, hi, v);
      bad(field, buf);
    }
  };
  constexpr double kInf = std::numeric_limits<double>::max();
  in("min_dominance", min_dominance, 0.0, 1.0, false);
  in("min_height_px", min_height_px, 0.0, kInf, true);
  in("min_id_margin", min_id_margin, 0.0, kInf, false);
  in("max_id_rms", max_id_rms, 0.0, kInf, true);
  in("min_ring_px", min_ring_px, 0.0, kInf, true);
  in("max_width_mismatch", max_width_mismatch, 0.0, kInf, true);
  in("min_azimuth_inliers", min_azimuth_inliers, 0.0, 1.0, false);
}

MarkDetector::MarkDetector(const Camera& camera, const MarkSpec& spec, const DetectorConfig& config) {
  camera.validate();
  spec.validate();
  config.validate();
  impl_ = std::make_unique<Impl>(camera, spec, config);
}
MarkDetector::~MarkDetector() = default;
MarkDetector::MarkDetector(MarkDetector&&) noexcept = default;
MarkDetector& MarkDetector::operator=(MarkDetector&&) noexcept = default;

void MarkDetector::detect(const cv::Mat& bgr, std::vector<Detection>& out) {
  if (!bgr.empty() && bgr.type() != CV_8UC3)
    throw Error("image: expected 8-bit BGR (CV_8UC3), got type " + std::to_string(bgr.type()));
  const auto t0 = std::chrono::steady_clock::now();
  impl_->detect(bgr, out);
  impl_->last_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::vector<Detection> MarkDetector::detect(const cv::Mat& bgr) {
  std::vector<Detection> out;
  detect(bgr, out);
  return out;
}

const Camera& MarkDetector::camera() const noexcept { return impl_->cam; }
const MarkSpec& MarkDetector::spec() const noexcept { return impl_->spec; }
const DetectorConfig& MarkDetector::config() const noexcept { return impl_->cfg; }
double MarkDetector::last_time() const noexcept { return impl_->last_time; }
const std::array<int, 32>& MarkDetector::reject_counts() const noexcept { return impl_->rejects; }

}  // namespace formation
