#pragma once
//! @file text_file.hpp
//! Reading a user's text file (camera_info, mark sidecar, robot config) before a parser
//! sees it: only a regular file, of bounded size, and of bounded nesting.
//!
//! Why: a path naming /dev/zero, /dev/urandom or a FIFO made the readers hang or grow
//! without end; a 17 MB config took 18 s and 2.5 GB; OpenCV's FileStorage parsers
//! (YAML and JSON) recurse once per nesting level and overflow the stack on about 50,000
//! nested `[` (a crash, not an error). Each check throws formation::Error "path: problem".

#include <cstddef>
#include <string>

namespace formation {

//! [B] Largest file the readers accept: real camera_info, sidecar and robot files are a
//! few kB; 1 MiB leaves three orders of magnitude and parses in milliseconds.
constexpr std::size_t kMaxTextFileBytes = 1u << 20;

//! Deepest nesting accepted by check_nesting(): these files nest 3 or 4 levels; OpenCV's
//! parsers use about 170 B of stack per level (JSON crashed at 5 * 10^4 levels on an
//! 8 MiB stack, YAML at 4096 on a 256 KiB one), so 64 is far from both.
constexpr int kMaxNestingDepth = 64;

//! Most brackets (`[` plus `{`) check_nesting() accepts in one file. Counted everywhere,
//! quoted text included, so that no quoting trick hides a level from the count: a bound
//! on the brackets is a bound on the flow nesting (1024 levels need about 170 KiB of
//! stack, within even a small thread's). camera_info files have about 5.
constexpr std::size_t kMaxBrackets = 1024;

//! The whole of `path`, which must be a regular file (not a directory, device, FIFO or
//! socket: it is not even opened then) of at most `max_bytes`.
std::string read_text_file(const std::string& path, std::size_t max_bytes = kMaxTextFileBytes);

//! Throws unless `text` nests at most `max_depth` levels and has at most kMaxBrackets
//! brackets. Flow nesting is the depth of `[`/`{`; with `yaml_blocks`, a line's block
//! nesting is bounded by its indentation plus its `- `, `? ` and `: ` indicators, and that
//! bound must stay within `max_depth` too (YAML's block collections recurse as well).
void check_nesting(const std::string& text, const std::string& path, bool yaml_blocks,
                   int max_depth = kMaxNestingDepth);

}  // namespace formation
