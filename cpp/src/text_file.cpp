// Bounded reads of users' text files (see text_file.hpp for why).
#include "formation/text_file.hpp"

#include <cerrno>
#include <cstring>
#include <string>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "formation/types.hpp"

namespace formation {

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw Error(path + ": " + what);
}

const char* kind_of(mode_t m) {
  if (S_ISDIR(m)) return "a directory";
  if (S_ISCHR(m)) return "a character device";
  if (S_ISBLK(m)) return "a block device";
  if (S_ISFIFO(m)) return "a FIFO";
  if (S_ISSOCK(m)) return "a socket";
  return "not a regular file";
}

std::string too_big(std::size_t max_bytes) {
  return "larger than " + std::to_string(max_bytes) + " bytes (the limit for this file)";
}

}  // namespace

std::string read_text_file(const std::string& path, std::size_t max_bytes) {
  if (path.empty()) fail("(empty path)", "no file named");
  struct stat st {};
  // stat before open: opening a device can have effects of its own (a serial port's DTR).
  if (::stat(path.c_str(), &st) != 0) fail(path, std::string("cannot open: ") + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) fail(path, std::string("is ") + kind_of(st.st_mode) + ", not a regular file");
  if (static_cast<unsigned long long>(st.st_size) > max_bytes) fail(path, too_big(max_bytes));
  // O_NONBLOCK: should the path have been swapped for a FIFO since the stat, open() does
  // not wait for a writer; fstat then refuses it.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) fail(path, std::string("cannot open: ") + std::strerror(errno));
  std::string text;
  try {
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))
      fail(path, std::string("is ") + kind_of(st.st_mode) + ", not a regular file");
    text.resize(max_bytes + 1);  // one more byte tells a file that grew past the limit
    std::size_t got = 0;
    while (got < text.size()) {
      const ssize_t n = ::read(fd, &text[got], text.size() - got);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) fail(path, std::string("cannot read: ") + std::strerror(errno));
      if (n == 0) break;
      got += static_cast<std::size_t>(n);
    }
    if (got > max_bytes) fail(path, too_big(max_bytes));
    text.resize(got);
  } catch (...) {
    ::close(fd);
    throw;
  }
  ::close(fd);
  return text;
}

void check_nesting(const std::string& text, const std::string& path, bool yaml_blocks,
                   int max_depth) {
  std::size_t brackets = 0, line = 1;
  int depth = 0;
  int line_block = 0;      // indentation + indicators seen so far on this line
  bool in_indent = true;   // still in the line's leading spaces
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    const char next = i + 1 < text.size() ? text[i + 1] : '\n';
    if (c == '\n') {
      ++line;
      line_block = 0;
      in_indent = true;
      continue;
    }
    if (c == '[' || c == '{') {
      ++brackets;
      // Quotes are not skipped: a quote that the check took for one and the parser did
      // not would hide levels. Closing brackets in quoted text can only lower `depth`,
      // which the bracket count bounds anyway.
      if (++depth > max_depth)
        fail(path, "nested more than " + std::to_string(max_depth) + " levels deep (line " +
                       std::to_string(line) + ")");
      if (brackets > kMaxBrackets)
        fail(path, "more than " + std::to_string(kMaxBrackets) + " '[' and '{' (line " +
                       std::to_string(line) + ")");
    } else if (c == ']' || c == '}') {
      if (depth > 0) --depth;
    }
    if (!yaml_blocks) continue;
    if (in_indent && (c == ' ' || c == '\t')) {
      ++line_block;
    } else {
      in_indent = false;
      const bool sep = next == ' ' || next == '\t' || next == '\n' || next == '\r';
      if ((c == '-' || c == '?' || c == ':') && sep) ++line_block;
    }
    if (line_block > max_depth)
      fail(path, "nested more than " + std::to_string(max_depth) +
                     " levels deep (line " + std::to_string(line) +
                     ": its indentation and '- ', '? ', ': ' indicators)");
  }
}

}  // namespace formation
