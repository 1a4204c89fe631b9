#pragma once
// Internal: the one way the core opens a user's camera_info YAML or mark sidecar JSON with
// OpenCV's FileStorage. The text is read and checked first (formation/text_file.hpp: a
// regular file, bounded size, bounded nesting: OpenCV's recursive parsers overflow the
// stack on deep nesting), then parsed from memory, and a key given twice in one mapping
// is refused: FileStorage keeps both and silently reads the first.

#include <string>

#include <opencv2/core.hpp>

namespace formation::detail {

enum class StorageFormat { Yaml, Json };

//! Throws formation::Error "path: problem".
cv::FileStorage open_file_storage(const std::string& path, StorageFormat format);

}  // namespace formation::detail
