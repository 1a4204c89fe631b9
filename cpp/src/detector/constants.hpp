#pragma once
// Every fixed constant of the mark detector that is not a DetectorParameters field, with
// the reason for its value in one line. The maths they belong to is in docs/mark.md
// (the section named in brackets); the history of their values in
// docs/mark_decisions.md.

#include <cstddef>

#include "formation/mark.hpp"

namespace formation::det {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTau = 2.0 * kPi;

// --- Buffers -------------------------------------------------------------------------
constexpr int kMaxColumns = 48;      // columns per candidate: 36 at most are laid (0.8 per px of width)
constexpr int kMaxSamples = 320;     // samples per column: 1.3 x the height of a 250 px mark
constexpr std::size_t kMaxBlobs = 64;  // blobs per zone and frame: the largest are kept, not the first

// --- Seeds [seeds] -------------------------------------------------------------------
// A lone zone's partner from a colour run: the mark it makes must be this many times as
// tall as the zone's width says (a dim zone's blob is narrower than its mark).
constexpr double kLoneNarrow = 1.2;
constexpr double kLoneTaller = 3.2;
constexpr int kMergedSeeds = 6;  // measure() calls for merged-zone seeds per frame (12 read no more)
constexpr int kRestSeeds = 2;    // ... and for what a mark found in a merged stretch leaves free
// Ring seeds: horizontal-edge energy over a window of kRingWinRows x kRingWinCols bins of
// 2 x 2 pixels, relative to the window's luma plus kRingLumaFloor, at least kRingEnergy;
// the region's height is about kRingShare of the mark's.
constexpr int kRingWinRows = 5;
constexpr int kRingWinCols = 5;
constexpr float kRingLumaFloor = 8.0f;
constexpr float kRingEnergy = 0.4f;
constexpr double kRingShare = 0.68;
constexpr int kRingSeeds = 8;  // measured per frame at most, the largest regions first

// --- Extent [extent] -----------------------------------------------------------------
// Chroma / luma of colour print at least: white print under coloured light reads
// 0.1-0.2, a colour zone 1 or more.
constexpr float kPrintSaturation = 0.5f;
constexpr int kExtentRows = 1024;          // rows of a seed's profile window
constexpr double kExtentColumnShare = 0.15;  // half-width of the profile, of the zones' width
constexpr double kExtentEdgeShare = 0.012;   // rows left out either side of an edge, of the height
constexpr double kExtentHeightLo = 0.55;     // heights tried, of the seed's
constexpr double kExtentHeightHi = 1.5;
constexpr double kExtentZ = 4.0;             // a zone's contrast in noise standard errors at least
constexpr double kExtentMinContrast = 2.0;   // [grey levels] and at least this

// --- Columns [columns] ---------------------------------------------------------------
// One vertical mapping for all columns of a far mark: rings under this many pixels, and
// the colour edges' mean within this many samples of their median.
constexpr double kJointRingPx = 2.5;
constexpr double kJointWindow = 1.5;

// --- Ring code [ring code] -----------------------------------------------------------
constexpr int kAlphas = 4;           // blur leak levels of the near model: 0, 0.1, 0.2, 0.3
constexpr double kAlphaStep = 0.1;   // ... a ring leaks alpha into each neighbour
constexpr int kLoRings = 7;          // decode tables split the code into rings 0-6 and 7-12
constexpr int kCodes = MarkSpec::kMaxId + 1;  // every ID is a codeword
// The far model: a pixel row's response to an edge is a 1 px box blurred by a Gaussian
// of one of these sigmas [px], tabulated over +-kEdgeHalf px in 1/kEdgeSteps px.
constexpr int kSigmas = 4;
constexpr double kSigmaPx[kSigmas] = {0.4, 0.55, 0.7, 0.85};
constexpr double kEdgeHalf = 4.5;
constexpr int kEdgeSteps = 64;
constexpr double kFarRingPx = 2.5;        // [px] rings under this: registration search and far model
constexpr double kLooseFarMargin = 0.15;  // a far read registered short of the margin needs this far margin
constexpr double kLooseFarRms = 0.12;     // ... and at most this far misfit
constexpr double kTightPitchPx = 1.2;     // [px] rings this small need kLooseFarMargin too
constexpr double kFrameWhite = 0.3;       // a frame ring (black in every codeword) this white: registration off
constexpr double kGuardDark = -0.8;       // a guard (white) this dark: the rings read a ring off
constexpr double kMaxWhiteChroma = 0.45;  // chroma / luma of the print's white rings: 0.08 typical, 0.22 max seen

// --- Luma limbs [luma limbs] ---------------------------------------------------------
// A limb's profile is notched when it comes back by more than kNotch of its step within
// 2 px: the scan's axis is off that side. Only on marks this wide (within about 3 m).
constexpr double kNotch = 0.2;
constexpr double kNotchWidthPx = 35.0;

// --- Azimuth [azimuth] ---------------------------------------------------------------
constexpr int kFineKnots = 48;  // the coded fine zone is exact between 7.5 deg knots
constexpr double kFitCap = 0.05;   // robust cost cap of the azimuth fit, of a zone's height
constexpr double kGridCap = 0.10;  // ... and of its coarse grid search

// --- Suppression [suppression] -------------------------------------------------------
constexpr double kSameMarkOverlap = 0.3;  // boxes sharing this much of the smaller one are one mark

}  // namespace formation::det
