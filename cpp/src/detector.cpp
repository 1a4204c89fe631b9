// Identity-mark detector (paper section IV, Fig. 5): the orchestrator. detect() runs the
// frame's stages (colour zones, blobs, seeds, suppression); each seed is measured by
// passes (measure()), each pass by the candidate's stages (geometry(), finish()). Each
// stage lives in its own file under cpp/src/detector/; docs/mark.md describes them.
#include "formation/detector.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <string>

#include "detector/impl.hpp"
#include "detector/suppress.hpp"
#include "formation/types.hpp"

namespace formation {

bool MarkDetector::Impl::reject(const Pass& p, Rejection why) {
  ++rejects[why];
  if (p.extent_kept && why != Rejection::RepeatedExtent)
    failed_extents_.push_back({p.uc, p.v_rb, p.v_bt, p.merged, p.mapping == Mapping::OwnEdges, far_retry_});
  if (debug_)
    say("reject %s: top [%d,%d]x[%d,%d] bottom [%d,%d]x[%d,%d]%s", to_string(why), p.T.x0, p.T.x1, p.T.y0, p.T.y1,
        p.B.x0, p.B.x1, p.B.y0, p.B.y1, p.forced ? " (second pass)" : "");
  return false;
}

// STEP 1-6 of a pass: extent, silhouette, columns, ring code, range, luma limbs; then
// what it needs next.
std::optional<Rejection> MarkDetector::Impl::geometry(Pass& p) {
  if (auto why = vertical_extent(p)) return why;
  enter(Stage::Silhouette);
  if (auto why = silhouette(p)) return why;
  enter(Stage::Columns);
  const std::optional<Rejection> columns = lay_columns(p);
  if (debug_ && p.ncol > 0) debug_columns(p);
  if (columns) return columns;
  enter(Stage::RingCode);
  if (auto why = ring_code(p)) return why;
  enter(Stage::Range);
  if (auto why = range(p)) return why;
  enter(Stage::LumaLimbs);
  if (auto why = luma_limbs(p)) return why;
  return follow_up(p);
}

// Whether the pass's limbs hold, or which pass must decide (docs/mark.md, "Passes").
std::optional<Rejection> MarkDetector::Impl::follow_up(Pass& p) {
  // The seed's centre is no axis; a merged seed's zones are no silhouette.
  if ((p.no_limbs || p.merged) && p.d_w_luma < 0) return Rejection::NoSilhouette;
  if (p.outer_unsound) {
    // The columns (about the seed's centre, or a second pass's trusted limb) missed the
    // mark on one side: when both luma limbs agree with the rings' distance they are
    // the silhouette.
    if (!(p.d_w_luma > 0)) return Rejection::OuterColumnsMissed;
    p.next = FollowUp::LumaPair;
    return std::nullopt;
  }
  enter(Stage::Range);
  if (p.gam != p.gamma) {  // the distance again with the refined axis
    const double d2 = axis_distance(p, p.gam);
    if (d2 > 0) p.d = d2;
  }
  const double max_mm = cfg.max_width_mismatch;
  p.mismatch = std::abs((p.d_w_luma > 0 && p.gam != p.gamma ? p.d_w_luma : p.d_width) / p.d - 1.0);
  if (!p.forced && p.d_w_luma > 0 && p.gam != p.gamma && std::abs(p.d_width / p.d - 1.0) > max_mm) {
    // The luma limbs agree with the rings' distance, the colour silhouette the columns
    // were laid on does not: the columns cover only the middle of the face.
    p.next = FollowUp::LumaOrKeep;
    return std::nullopt;
  }
  if (debug_)
    say("cand uc=%d d_width=%.3f d=%.3f gamma=%.4f nd=%d limbs=%d,%d forced=%d", p.uc, p.d_width, p.d, p.gamma, p.nd,
        p.zn[0][0] + p.zn[1][0], p.zn[0][1] + p.zn[1][1], p.forced);
  if (!p.forced && p.gam == p.gamma && (p.mismatch > 0.5 * max_mm || p.missing_side >= 0)) {
    // The silhouette disagrees with the height (or one limb is missing): a colour zone
    // merged with a background of its colour on one side, or the mark is cut or
    // occluded. The rings' distance is sound: trust one limb at a time.
    if (!(p.d > 1.02 * spec.radius_m)) return Rejection::RangeUnsound;
    p.next = FollowUp::EachSide;
  }
  return std::nullopt;
}

// STEP 7: the azimuth, the box and the quality.
bool MarkDetector::Impl::finish(Pass& p, Detection& det) {
  enter(Stage::Azimuth);
  if (auto why = azimuth(p, det)) return reject(p, *why);
  return true;
}

// A verified pass on `from`'s luma pair: every test of a pass, the ID included, runs
// again on its columns. A leaf: a verified pass asks for no other.
bool MarkDetector::Impl::luma_pair_pass(const Pass& from, Detection& det) {
  const StageScope scope(*this, Stage::Extent);
  if (debug_) say("again on the luma limbs %.5f %.5f", from.luma_limb[0], from.luma_limb[1]);
  Pass q(from.T, from.B, from.mapping, from.merged, from.luma_limb, true);
  if (auto why = geometry(q)) return reject(q, *why);
  return finish(q, det);
}

// A pass on one side's limb with the width the rings' distance implies; when its outer
// columns miss the codeword, its luma pair decides.
bool MarkDetector::Impl::side_pass(const Pass& from, const double* limbs, Detection& det) {
  const StageScope scope(*this, Stage::Extent);
  Pass q(from.T, from.B, from.mapping, from.merged, limbs, false);
  if (auto why = geometry(q)) return reject(q, *why);
  if (q.next == FollowUp::LumaPair) return luma_pair_pass(q, det) || reject(q, Rejection::OuterColumnsMissed);
  return finish(q, det);
}

// Each side's limb in turn (its luma limb when found: the end of the ring pattern, else
// its colour limb); the pass of the better quality into det.
bool MarkDetector::Impl::each_side_passes(const Pass& from, Detection& det) {
  const double dd = std::asin(spec.radius_m / from.d);
  bool ok = false;
  for (int k = 0; k < 2; ++k) {
    const bool luma = !std::isnan(from.luma_limb[k]);
    if (k == from.missing_side && !luma) continue;
    const double lk = luma ? from.luma_limb[k] : from.th_side[k];
    const double g_k = k == 0 ? lk + dd : lk - dd;
    const double limbs[2] = {g_k - dd, g_k + dd};
    Detection dk;
    if (side_pass(from, limbs, dk) && (!ok || dk.quality > det.quality)) {
      det = dk;
      ok = true;
    }
  }
  return ok;
}

// The passes of one candidate: the first on its colour limbs, then the one it asks for.
bool MarkDetector::Impl::measure(const Blob& T, const Blob& B, Detection& det, Mapping mapping) {
  const StageScope scope(*this, Stage::Extent);
  Pass p(T, B, mapping, merged_seed_);
  if (auto why = geometry(p)) return reject(p, *why);
  const int n = p.ncol;
  switch (p.next) {
    case FollowUp::None:
      break;
    case FollowUp::LumaPair:
      return luma_pair_pass(p, det) || reject(p, Rejection::OuterColumnsMissed);
    case FollowUp::LumaOrKeep:
      std::copy(cols.begin(), cols.begin() + n, cols_first_.begin());
      if (luma_pair_pass(p, det)) return true;
      std::copy(cols_first_.begin(), cols_first_.begin() + n, cols.begin());
      break;
    case FollowUp::EachSide: {
      std::copy(cols.begin(), cols.begin() + n, cols_first_.begin());
      Detection best;
      if (each_side_passes(p, best)) {
        det = best;
        return true;
      }
      if (p.mismatch > cfg.max_width_mismatch || p.missing_side >= 0) return reject(p, Rejection::RangeUnsound);
      std::copy(cols_first_.begin(), cols_first_.begin() + n, cols.begin());
      // Between half the tolerance and the tolerance, the first measurement stands when
      // neither second pass does, on a clear read only.
      if (p.margin < 1.5 * cfg.min_id_margin) return reject(p, Rejection::RangeUnsound);
      break;
    }
  }
  return finish(p, det);
}

void MarkDetector::Impl::detect(const cv::Mat& bgr, std::vector<Detection>& out) {
  out.clear();
  if (bgr.empty() || bgr.rows < 8 || bgr.cols < 8) return;
  img = &bgr;
  failed_extents_.clear();
  debug_passes_ = 0;
  enter(Stage::ColourZones);
  classify(bgr);
  if (debug_) {
    sink_->image(Stage::ColourZones, "top", mask_top);
    sink_->image(Stage::ColourZones, "bottom", mask_bottom);
  }
  enter(Stage::Blobs);
  find_blobs(mask_top, tops);
  find_blobs(mask_bottom, bottoms);
  if (debug_) {
    for (const Blob& b : tops) say("top blob [%d,%d]x[%d,%d] area %d", b.x0, b.x1, b.y0, b.y1, b.area);
    for (const Blob& b : bottoms) say("bottom blob [%d,%d]x[%d,%d] area %d", b.x0, b.x1, b.y0, b.y1, b.area);
  }
  enter(Stage::Seeds);
  cand.clear();
  for (const SeedPass pass : kSeedPasses) {
    say("seed pass %s", pass_name(pass));
    switch (pass) {
      case SeedPass::Pairs: seed_pairs(); break;
      case SeedPass::LoneBottoms: seed_lone_bottoms(); break;
      case SeedPass::MergedZones: seed_merged_zones(); break;
      case SeedPass::Rings: seed_rings(); break;
    }
  }
  enter(Stage::Suppression);
  det::suppress(cand, out);
  for (const Detection& d : out) say("detection id %d distance %.4f m bearing %.5f azimuth %.4f", d.id, d.distance, d.bearing, d.azimuth);
  enter(Stage::kCount);
  img = nullptr;
}

MarkDetector::MarkDetector(const Camera& camera, const MarkSpec& spec, const DetectorParameters& parameters) {
  camera.validate();
  spec.validate();
  parameters.validate();
  impl_ = std::make_unique<Impl>(camera, spec, parameters);
  if (std::getenv("FORMATION_MARK_DEBUG") != nullptr) set_debug(debug_to_stderr());
}
MarkDetector::~MarkDetector() = default;
MarkDetector::MarkDetector(MarkDetector&&) noexcept = default;
MarkDetector& MarkDetector::operator=(MarkDetector&&) noexcept = default;

void MarkDetector::detect(const cv::Mat& bgr, std::vector<Detection>& out) {
  if (!bgr.empty() && bgr.type() != CV_8UC3)
    throw Error("image: expected 8-bit BGR (CV_8UC3), got type " + std::to_string(bgr.type()));
  const auto t0 = std::chrono::steady_clock::now();
  impl_->stage_times_.fill(0.0);
  if (impl_->sink_) impl_->sink_->begin_frame(impl_->frame_);
  ++impl_->frame_;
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
const DetectorParameters& MarkDetector::parameters() const noexcept { return impl_->cfg; }
double MarkDetector::last_time() const noexcept { return impl_->last_time; }
const std::array<double, kStageCount>& MarkDetector::last_stage_times() const noexcept { return impl_->stage_times_; }
const RejectionCounts& MarkDetector::reject_counts() const noexcept { return impl_->rejects; }
void MarkDetector::set_debug(std::shared_ptr<DetectorDebug> sink) {
  impl_->sink_ = std::move(sink);
  impl_->debug_ = impl_->sink_ != nullptr;
}

}  // namespace formation
