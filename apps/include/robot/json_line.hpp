#pragma once
//! @file json_line.hpp
//! A tiny JSON-lines writer for the per-period log: appends into one buffer reserved
//! once, numbers with %.6g, non-finite numbers as null (JSON has no NaN).

#include <cmath>
#include <cstdio>
#include <string>

namespace robot {

class JsonLine {
 public:
  JsonLine() { buf_.reserve(2048); }
  void begin() {
    buf_.clear();
    buf_ += '{';
    first_ = true;
  }
  void end() { buf_ += "}\n"; }
  void key(const char* k) {
    if (!first_) buf_ += ',';
    first_ = false;
    buf_ += '"';
    buf_ += k;
    buf_ += "\":";
  }
  void num(const char* k, double v) {
    key(k);
    raw_num(v);
  }
  void integer(const char* k, long long v) {
    key(k);
    buf_ += std::to_string(v);
  }
  void boolean(const char* k, bool v) {
    key(k);
    buf_ += v ? "true" : "false";
  }
  void str(const char* k, const std::string& v) {
    key(k);
    raw_str(v);
  }
  //! The buffer, for a writer that appends a JSON value itself after key().
  std::string& buffer() noexcept { return buf_; }
  void open_object(const char* k) {
    key(k);
    buf_ += '{';
    first_ = true;
  }
  void open_object() {  // inside an array
    if (!first_) buf_ += ',';
    buf_ += '{';
    first_ = true;
  }
  void close_object() {
    buf_ += '}';
    first_ = false;
  }
  void open_array(const char* k) {
    key(k);
    buf_ += '[';
    first_ = true;
  }
  void close_array() {
    buf_ += ']';
    first_ = false;
  }
  void array_num(double v) {
    if (!first_) buf_ += ',';
    first_ = false;
    raw_num(v);
  }
  const std::string& text() const noexcept { return buf_; }

 private:
  void raw_num(double v) {
    if (!std::isfinite(v)) {
      buf_ += "null";
      return;
    }
    char b[32];
    std::snprintf(b, sizeof b, "%.6g", v);
    buf_ += b;
  }
  void raw_str(const std::string& s) {
    buf_ += '"';
    for (char c : s) {
      if (c == '"' || c == '\\') {
        buf_ += '\\';
        buf_ += c;
      } else if (static_cast<unsigned char>(c) < 0x20) {
        char b[8];
        std::snprintf(b, sizeof b, "\\u%04x", c);
        buf_ += b;
      } else {
        buf_ += c;
      }
    }
    buf_ += '"';
  }
  std::string buf_;
  bool first_ = true;
};

}  // namespace robot
