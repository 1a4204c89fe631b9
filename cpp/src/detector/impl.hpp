#pragma once
// Internal: the mark detector's state (MarkDetector::Impl) shared by its stage files:
// detector.cpp (the orchestrator: detect() and the passes of a candidate) and
// detector/{zones, seeds, extent, silhouette, columns, ring_code, far_model, range,
// luma_limbs, azimuth, suppress}.cpp. docs/mark.md describes the stages.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "colour_blobs.hpp"
#include "detector/constants.hpp"
#include "detector/pass.hpp"
#include "detector/ring_decoder.hpp"
#include "formation/detector.hpp"

namespace formation {
namespace det {

// Red and blue chroma of a BGR pixel: the channel's lead over the larger of the others.
inline int red_chroma(const uint8_t* p) { return std::max(0, p[2] - std::max(p[0], p[1])); }
inline int blue_chroma(const uint8_t* p) { return std::max(0, p[0] - std::max(p[1], p[2])); }
// Luma (0.299 R + 0.587 G + 0.114 B) of a BGR pixel.
inline float luma_of(const uint8_t* p) { return 0.114f * p[0] + 0.587f * p[1] + 0.299f * p[2]; }

inline double wrap2pi(double a) {
  a = std::fmod(a, kTau);
  if (a < 0) a += kTau;
  if (a >= kTau) a -= kTau;
  return a;
}

inline double wrappi(double a) {
  a = wrap2pi(a);
  return a > kPi ? a - kTau : a;
}

// The median of v[0, n) (reorders v).
inline double median_of(double* v, int n) {
  std::nth_element(v, v + n / 2, v + n);
  return v[n / 2];
}

// A codeword fit at one registration: the best ID (-1: none), its RMS misfit r1 and the
// second best's r2, at shift sh [rings] and scale sc.
struct RegFit {
  int id;
  double r1, r2, sh, sc;
};
// The best of regs (its index, or -1) and its margin to the best *other* codeword at any
// of them, so a search over registrations cannot buy a weaker margin.
inline int best_fit(const RegFit* regs, int nr, double* margin) {
  int bi = -1;
  for (int i = 0; i < nr; ++i)
    if (regs[i].id >= 0 && (bi < 0 || regs[i].r1 < regs[bi].r1)) bi = i;
  if (bi < 0) return -1;
  double second = 1e9;
  for (int i = 0; i < nr; ++i) second = std::min(second, regs[i].id != regs[bi].id ? regs[i].r1 : regs[i].r2);
  *margin = second - regs[bi].r1;
  return bi;
}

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

}  // namespace det
using namespace det;

struct MarkDetector::Impl {
  Camera cam;
  MarkSpec spec;
  DetectorParameters cfg;
  double last_time = 0;
  cv::Mat mask_top, mask_bottom;
  detail::BlobLabeller labeller_;
  std::vector<detail::BlobStats> blob_stats_;
  cv::Mat planes_[3];  // classify(): the image's B, G and R planes
  std::vector<Blob> tops, bottoms;
  std::vector<char> used_bottom;
  std::vector<char> pair_measured;  // [top * bottoms + bottom]: measured as a regular pair
  // A far read of some pass of the candidate failed on the joint mapping: measure it on
  // the columns' own edges too (measure_candidate).
  bool far_retry_ = false;
  bool merged_seed_ = false;  // the seeds being measured are stretches of merged zones (seeds.cpp)
  bool ring_seed_ = false;    // ... are ring regions (ring_seeds.cpp): their extent is fitted
  std::vector<float> ring_luma_, ring_energy_, ring_sum_e_, ring_sum_l_;  // ring_seeds.cpp scratch
  cv::Mat ring_mask_;
  std::vector<Blob> ring_blobs_;
  // Extents that failed in this frame. A mark's red and blue blobs seed up to three
  // candidates (the pair, and each blob alone with its partner placed), and the extent
  // along the central column is the same for all whose centres round to one column:
  // everything a pass does after the extent depends on that column, the two colour
  // edges and the pass (merged seed, mapping), so such a candidate fails again.
  struct FailedExtent {
    int uc;
    double v_rb, v_bt;
    bool merged, joint_off, far_retry;
  };
  std::vector<FailedExtent> failed_extents_;
  std::vector<Column> cols;
  // cols of a first pass, kept while a second pass (which lays its own columns) is tried:
  // the first pass goes on with them if the second fails.
  std::vector<Column> cols_first_;
  std::vector<Detection> cand;
  const cv::Mat* img = nullptr;
  RejectionCounts rejects;  // per reason, since construction (a tuning aid)
  // The debug sink (set_debug; FORMATION_MARK_DEBUG=1 sets one on stderr) and its frame count.
  std::shared_ptr<DetectorDebug> sink_;
  bool debug_ = false;
  long frame_ = 0;
  int debug_passes_ = 0;  // passes drawn in this frame (debug_columns)
  // Per-stage clock: the stage running now, since when, and each stage's time this frame.
  Stage stage_ = Stage::kCount;
  std::chrono::steady_clock::time_point t_stage_;
  std::array<double, kStageCount> stage_times_{};
  // Charges the time since the last switch to the current stage and switches to `next`
  // (Stage::kCount: none).
  void enter(Stage next) {
    const auto now = std::chrono::steady_clock::now();
    if (stage_ != Stage::kCount) stage_times_[static_cast<int>(stage_)] += std::chrono::duration<double>(now - t_stage_).count();
    stage_ = next;
    t_stage_ = now;
  }
  // Enters a stage for a scope (a measure() call, nested in a second pass or in the
  // seeds) and returns to the caller's stage at its end.
  struct StageScope {
    Impl& impl;
    Stage saved;
    StageScope(Impl& i, Stage s) : impl(i), saved(i.stage_) { impl.enter(s); }
    ~StageScope() { impl.enter(saved); }
    StageScope(const StageScope&) = delete;
    StageScope& operator=(const StageScope&) = delete;
  };
  static std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2))) {
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    return buf;
  }
  // One line of debug text of the current stage (the callers test debug_ first).
  void say_line(const std::string& line) const {
    if (sink_) sink_->text(stage_ == Stage::kCount ? Stage::Suppression : stage_, line);
  }
  void say(const char* fmt, ...) const __attribute__((format(printf, 2, 3))) {
    if (!debug_) return;
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    say_line(buf);
  }

  det::RingDecoder dec_;  // the codebook's near (leak) model
  // The far-mark ring model (docs/mark.md, ring code): a pixel row's response to the
  // print above an image row y is edge_cdf(row - y), a 1 px box blurred by a Gaussian.
  // The coded fine zone's fraction, tabulated at its knots (fine_at, inline: the azimuth
  // fit evaluates it ~10^4 times per mark).
  bool fine_table_ = false;
  double fine_knot_[kFineKnots + 1] = {};
  double fine_at(double a) const {
    if (!fine_table_) return fine_fraction(spec, a);
    double x = a * (kFineKnots / kTau);
    x -= kFineKnots * std::floor(x / kFineKnots);
    const int i = std::min(static_cast<int>(x), kFineKnots - 1);
    return fine_knot_[i] + (x - i) * (fine_knot_[i + 1] - fine_knot_[i]);
  }
  std::vector<double> edge_cdf_[kSigmas];
  double edge_cdf(int si, double x) const {
    if (x <= -kEdgeHalf) return 0.0;
    if (x >= kEdgeHalf) return 1.0;
    const double t = (x + kEdgeHalf) * kEdgeSteps;
    const int i = static_cast<int>(t);
    const double* e = edge_cdf_[si].data();
    return e[i] + (t - i) * (e[i + 1] - e[i]);
  }

  Impl(const Camera& c, const MarkSpec& s, const DetectorParameters& k) : cam(c), spec(s), cfg(k) {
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

  // Colour zones and blobs (detector/zones.cpp).
  void classify(const cv::Mat& bgr);
  void find_blobs(const cv::Mat& mask, std::vector<Blob>& out);
  double row_edge(int v, double u_from, double u_to, int sign, bool use_red, bool smooth = false) const;

  // Extent (detector/extent.cpp): the colour zones' inner edges along the seed's central
  // column [image rows], or why there are none.
  struct ZoneEdges {
    int uc = 0;          // the column
    double v_rb = 0;     // top zone -> guard
    double v_bt = 0;     // guard -> bottom zone
    // The zones' chroma over the rows between them [grey levels], where the extent was
    // fitted (zone_edges_fit); 0: not measured.
    double contrast_top = 0, contrast_bottom = 0;
  };
  std::optional<Rejection> zone_edges(const Blob& T, const Blob& B, ZoneEdges& e) const;
  std::optional<Rejection> zone_edges_fit(const Blob& T, const Blob& B, ZoneEdges& e) const;

  // Seeds (detector/seeds.cpp): the passes over the blobs, in this order.
  enum class SeedPass { Pairs, LoneBottoms, MergedZones, Rings };
  static constexpr SeedPass kSeedPasses[] = {SeedPass::Pairs, SeedPass::LoneBottoms, SeedPass::MergedZones, SeedPass::Rings};
  static const char* pass_name(SeedPass p) {
    return p == SeedPass::Pairs ? "pairs" : p == SeedPass::LoneBottoms ? "lone bottoms" : p == SeedPass::MergedZones ? "merged zones" : "rings";
  }
  void seed_pairs();
  void seed_lone_bottoms();
  void seed_merged_zones();
  void seed_rings();  // ring_seeds.cpp
  bool covered(double x, double y) const;  // inside a candidate's box
  bool partner_run(int u, int from, int to, bool red, int* row) const;
  bool rings_between(int u, int v0, int v1) const;
  bool partner_from_run(const Blob& Z, bool top_zone, double h);
  // A colour plateau's chroma at least: the dominance share of the minimum chroma.
  float plateau_chroma() const { return static_cast<float>(cfg.min_dominance * cfg.min_chroma); }
  // A mark's height per width of its zones' blobs (the limbs read a bit narrow).
  double height_per_width() const { return spec.height_m / (2.0 * spec.radius_m) * 1.06; }

  // The passes of one candidate (detector.cpp; docs/mark.md, "Passes"): the first on the
  // colour limbs, then those it asks for (FollowUp), each a leaf or one level deep.
  bool measure(const Blob& T, const Blob& B, Detection& det, Mapping mapping = Mapping::Joint);
  // Both mappings of far marks in turn: the joint one, then the columns' own colour edges
  // when a far read failed on the code with the joint one (far_retry_).
  bool measure_candidate(const Blob& T, const Blob& B, Detection& det) {
    far_retry_ = false;
    for (const Mapping m : {Mapping::Joint, Mapping::OwnEdges}) {
      if (m == Mapping::OwnEdges && !far_retry_) return false;
      if (measure(T, B, det, m)) return true;
    }
    return false;
  }
  std::optional<Rejection> geometry(Pass& p);   // the stages of a pass up to its follow-up
  std::optional<Rejection> follow_up(Pass& p);  // ... and what it needs next (p.next)
  bool finish(Pass& p, Detection& det);         // the azimuth and the detection
  bool luma_pair_pass(const Pass& from, Detection& det);
  bool side_pass(const Pass& from, const double* limbs, Detection& det);
  bool each_side_passes(const Pass& from, Detection& det);
  bool reject(const Pass& p, Rejection why);    // counts it; false

  // Extent (detector/extent.cpp).
  std::optional<Rejection> vertical_extent(Pass& p);
  // Silhouette (detector/silhouette.cpp).
  void limb_rows(const Pass& p, double va, double vb, int zone, double zs[2][2][256], int zn[2][2]) const;
  std::optional<Rejection> silhouette(Pass& p);
  // Columns (detector/columns.cpp).
  bool sample_column(const Pass& p, Column& col, double zr, int i_in0, int i_in1, double* er, double* eb) const;
  std::optional<Rejection> lay_columns(Pass& p);
  void debug_columns(const Pass& p);  // the columns drawn on the seed's neighbourhood
  // Ring code (detector/ring_code.cpp, detector/far_model.cpp).
  static double lum_at(const Column& col, double Y);
  int read_rings(double shift, double scale, double* v, int c_from, int c_to) const;
  double white_chroma(const Pass& p, const bool* white) const;
  void fold_registration(const Pass& p, double shift, double scale);
  Rejection far_reject(const Pass& p);
  std::optional<Rejection> ring_levels(Pass& p);
  std::optional<Rejection> register_rings(Pass& p);
  std::optional<Rejection> far_registration(Pass& p);
  std::optional<Rejection> check_far_read(Pass& p);
  std::optional<Rejection> check_levels(Pass& p);
  void codeword_registration(Pass& p);
  void column_levels(Pass& p);
  std::optional<Rejection> ring_code(Pass& p);
  int far_coverage(const Pass& p, double sh, double W[kSigmas][MarkSpec::kRings][MarkSpec::kRings + 1]) const;
  void far_fit(const double* vv, double W[kSigmas][MarkSpec::kRings][MarkSpec::kRings + 1], int nw, double* id_best) const;
  void decode_far(const Pass& p, int* out_id, double* out_margin, double* out_rms) const;
  // Range (detector/range.cpp).
  bool refit_column(Column& col, const double* edgesY, const int* edgesSign, int ne) const;
  std::optional<Rejection> range(Pass& p);
  double axis_distance(Pass& p, double g) const;
  // Luma limbs (detector/luma_limbs.cpp).
  struct GainProfile;
  struct LimbScan;
  void limb_profile(const Pass& p, const LimbScan& ls, int k, double g_axis, GainProfile& gp) const;
  void scan_limbs(Pass& p, LimbScan& ls, double g_axis) const;
  bool pair_agrees(const LimbScan& ls, double dl) const;
  bool on_colour_limb(const Pass& p, const LimbScan& ls, int k, double th) const;
  std::optional<Rejection> pick_limbs(Pass& p, LimbScan& ls) const;
  std::optional<Rejection> scan_and_pick(Pass& p, LimbScan& ls, double g) const;
  void rescan_moved_axis(Pass& p, LimbScan& ls) const;
  std::optional<Rejection> luma_limbs(Pass& p);
  // Azimuth (detector/azimuth.cpp).
  bool edge_fractions(const Pass& p, Column& col) const;
  double azimuth_cost(const Pass& p, double alpha, int* inl, double cap) const;
  void refine_azimuth(const Pass& p, double* a_best, double* c_best) const;
  bool image_box(const Pass& p, cv::Rect& box) const;
  std::optional<Rejection> azimuth(Pass& p, Detection& det);
  void detect(const cv::Mat& bgr, std::vector<Detection>& out);
};

}  // namespace formation
