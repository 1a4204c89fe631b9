#pragma once
//! @file fuzz_common.hpp
//! What the fuzz targets share. Each target is one LLVMFuzzerTestOneInput; it is linked
//! either with libFuzzer (tools/fuzz.sh, clang, FORMATION_BUILD_FUZZ=ON) or with
//! replay_main.cpp, which runs every file of the target's corpus once (ctest, label fuzz).
//! A target reports a defect by aborting (fuzz_fail), so both drivers see it the same way.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <sys/mman.h>
#include <unistd.h>

namespace fuzz {

//! A defect: the input made the code do what it must never do (an exception that is not
//! the parser's own error type, a result that breaks the parser's contract).
[[noreturn]] inline void fail(const char* target, const std::string& what) {
  std::fprintf(stderr, "fuzz %s: %s\n", target, what.c_str());
  std::fflush(stderr);
  std::abort();
}

//! The input as a file, for parsers whose entry point is a path (Camera::from_yaml,
//! MarkSpec::from_json): an anonymous in-memory file (memfd), reused between inputs and
//! rewritten for each, reached as /proc/self/fd/N. It is a regular file, so the readers'
//! own checks (size, file type) run exactly as on a file on disk.
class MemFile {
 public:
  explicit MemFile(const char* name) : fd_(::memfd_create(name, MFD_CLOEXEC)) {
    if (fd_ < 0) fail(name, "memfd_create failed");
    path_ = "/proc/self/fd/" + std::to_string(fd_);
  }
  ~MemFile() { ::close(fd_); }
  MemFile(const MemFile&) = delete;
  MemFile& operator=(const MemFile&) = delete;
  //! Replaces the file's contents with `data`; returns the path to open.
  const std::string& write(const uint8_t* data, std::size_t size) {
    if (::ftruncate(fd_, 0) != 0) fail("MemFile", "ftruncate failed");
    std::size_t done = 0;
    while (done < size) {
      const ssize_t n = ::pwrite(fd_, data + done, size - done, static_cast<off_t>(done));
      if (n <= 0) fail("MemFile", "pwrite failed");
      done += static_cast<std::size_t>(n);
    }
    return path_;
  }

 private:
  int fd_;
  std::string path_;
};

}  // namespace fuzz
