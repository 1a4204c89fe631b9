#include "file_storage.hpp"

#include <set>

#include "formation/text_file.hpp"
#include "formation/types.hpp"

namespace formation::detail {

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw Error(path + ": " + what);
}

// Recursion is bounded: check_nesting() let at most kMaxNestingDepth levels through.
void check_unique_keys(const cv::FileNode& node, const std::string& path, const std::string& where) {
  if (node.isMap()) {
    std::set<std::string> seen;
    for (auto it = node.begin(); it != node.end(); ++it) {
      const std::string name = (*it).name();
      const std::string key = where.empty() ? name : where + "." + name;
      if (!seen.insert(name).second) fail(path, key + ": given twice (a file says each key once)");
      check_unique_keys(*it, path, key);
    }
  } else if (node.isSeq()) {
    int i = 0;
    for (auto it = node.begin(); it != node.end(); ++it, ++i)
      check_unique_keys(*it, path, where + "[" + std::to_string(i) + "]");
  }
}

}  // namespace

cv::FileStorage open_file_storage(const std::string& path, StorageFormat format) {
  std::string text = read_text_file(path);
  const bool yaml = format == StorageFormat::Yaml;
  check_nesting(text, path, yaml);
  // ROS camera_info files have no %YAML directive; OpenCV's parser wants one.
  if (yaml && text.rfind("%YAML", 0) != 0) text = "%YAML:1.0\n---\n" + text;
  cv::FileStorage fs;
  const int flags = cv::FileStorage::READ | cv::FileStorage::MEMORY |
                    (yaml ? cv::FileStorage::FORMAT_YAML : cv::FileStorage::FORMAT_JSON);
  try {
    fs.open(text, flags);
  } catch (const cv::Exception& e) {
    fail(path, std::string(yaml ? "not a readable YAML file: " : "not a JSON file: ") + e.err);
  } catch (const std::exception& e) {
    // OpenCV 4.6's parser also throws plain standard exceptions: a key such as
    // "  :aatd [1]" in a YAML mapping gave std::length_error from basic_string::_M_create
    // (fuzz/corpus/camera_info/regress_colon_key.yaml).
    fail(path, std::string(yaml ? "not a readable YAML file: " : "not a JSON file: ") + e.what());
  }
  if (!fs.isOpened()) fail(path, yaml ? "not a readable YAML file" : "not a JSON file");
  // Every reader looks keys up at the top level, and FileNode::operator[] asserts (throws
  // cv::Exception) on anything but a mapping: a list or a scalar there is the file's
  // mistake (fuzz/corpus/camera_info/regress_top_level_not_a_map.yaml).
  if (!fs.root().isMap()) fail(path, "expected key: value pairs at the top level");
  check_unique_keys(fs.root(), path, "");
  return fs;
}

}  // namespace formation::detail
