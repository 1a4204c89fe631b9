#pragma once
// The ring decoder's near model (docs/mark.md, "Ring code"): maximum-likelihood decoding
// of a column-averaged ring profile over every codeword, with free gain and offset and a
// blur that leaks a fraction alpha of each ring into its neighbours.

#include <array>
#include <cstdint>
#include <vector>

#include "detector/constants.hpp"
#include "formation/mark.hpp"

namespace formation::det {

//! One codeword's predicted normalised ring samples at one leak level, and the sums its
//! least-squares fit needs.
struct LeakModel {
  double pred[MarkSpec::kRings];
  double sp, spp, inv_den;
};

//! The codebook's tables, built once per detector; decode() and code_rms() are const and
//! allocate nothing.
class RingDecoder {
 public:
  RingDecoder();
  //! The best codeword for ring samples v (kRings of them, normalised to about +-1: +1
  //! white), or -1. *margin: the second-best's RMS misfit minus the best's; *rms: the
  //! best's; *alpha_out (if given): the index of the best's leak level.
  int decode(const double* v, double* margin, double* rms, int* alpha_out = nullptr) const;
  //! Codeword cid's RMS misfit to v, over the leak levels.
  double code_rms(const double* v, int cid) const;
  const LeakModel& model(int cid, int alpha) const { return models_[cid * kAlphas + alpha]; }
  //! Bit k: ring k of codeword cid is black.
  uint16_t code_mask(int cid) const { return code_mask_[cid]; }

 private:
  double leak_residual(int cid, int ai, double svp, double sv, double svv) const;
  std::vector<std::array<uint8_t, MarkSpec::kRings>> codebook_;
  std::vector<uint16_t> code_mask_;
  std::vector<LeakModel> models_;
  // The same sums per leak level over all codewords (kernel::CodeFitArgs), and the leak's
  // coefficients 2 (1 - 2 alpha) and 2 alpha.
  std::vector<double> fit_sp_, fit_spp_, fit_inv_den_;
  double fit_cb_[kAlphas], fit_cn_[kAlphas];
};

}  // namespace formation::det
