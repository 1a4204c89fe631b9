#pragma once
//! @file cdr.hpp
//! The bytes ROS 2 puts on the wire and in its bags for a message: OMG CDR (XCDR1),
//! little-endian, behind the 4-byte encapsulation header 00 01 00 00 (CDR_LE). Every
//! primitive is aligned to its own size, counted from the end of that header; a string
//! is a uint32 length that counts its terminating NUL, the bytes, then the NUL; a
//! sequence (T[]) is a uint32 element count, then the elements; a fixed array (T[36])
//! is the elements alone. The buffer is reserved once and reused (clear()).

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace robot {

class CdrWriter {
 public:
  explicit CdrWriter(std::size_t reserve = 512) { buf_.reserve(reserve); clear(); }
  //! Starts a new message: the encapsulation header only.
  void clear() {
    buf_.assign({0x00, 0x01, 0x00, 0x00});
  }
  void u8(uint8_t v) { buf_.push_back(v); }
  void boolean(bool v) { u8(v ? 1 : 0); }
  void u32(uint32_t v) { put(&v, 4); }
  void i32(int32_t v) { put(&v, 4); }
  void f64(double v) { put(&v, 8); }
  void string(const char* s) {
    const std::size_t n = s ? std::strlen(s) : 0;
    u32(static_cast<uint32_t>(n + 1));
    if (n) buf_.insert(buf_.end(), s, s + n);
    buf_.push_back(0);
  }
  //! A uint8[] sequence (CompressedImage.data).
  void bytes(const uint8_t* p, std::size_t n) {
    u32(static_cast<uint32_t>(n));
    buf_.insert(buf_.end(), p, p + n);
  }
  const std::vector<uint8_t>& data() const noexcept { return buf_; }
  std::size_t size() const noexcept { return buf_.size(); }

 private:
  //! Little-endian hosts only (x86-64, ARM64 Linux): the value's own bytes.
  void put(const void* v, std::size_t n) {
    const std::size_t pad = (n - (buf_.size() - kHeader) % n) % n;
    buf_.insert(buf_.end(), pad, 0);
    const auto* b = static_cast<const uint8_t*>(v);
    buf_.insert(buf_.end(), b, b + n);
  }
  static constexpr std::size_t kHeader = 4;
  std::vector<uint8_t> buf_;
};

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "CdrWriter writes host byte order as CDR_LE");

}  // namespace robot
