// Names of the detector's rejections and stages, and its debug sinks (detector.hpp).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "formation/detector.hpp"
#include "formation/types.hpp"

namespace formation {

const char* to_string(Rejection r) {
  static const char* const names[kRejectionCount] = {
      "SeedAtBorder",     "SeedTooShort",         "NoTopZone",          "NoTopEdge",
      "NoBottomZone",     "NoBottomEdge",         "EdgesOutOfOrder",    "RepeatedExtent",
      "TooSmall",         "SilhouetteWidth",      "CutByBorder",        "NarrowFace",
      "FewColumns",       "LowContrast",          "NoRegistration",     "CodeUnread",
      "ColouredWhite",    "WhiteLevels",          "LeftHalfDisagrees",  "RightHalfDisagrees",
      "FewRangeColumns",  "LumaLimbsContradict",  "SecondPassContradicts", "FarLimbsWide",
      "NoSilhouette",     "OuterColumnsMissed",   "RangeUnsound",       "FewAzimuthColumns",
      "AzimuthInliers",   "EmptyBox"};
  static_assert(sizeof(names) / sizeof(names[0]) == kRejectionCount, "one name per Rejection");
  const int i = static_cast<int>(r);
  return i >= 0 && i < kRejectionCount ? names[i] : "?";
}

const char* to_string(Stage s) {
  static const char* const names[kStageCount] = {"colour_zones", "blobs",      "seeds",     "extent",
                                                 "silhouette",   "columns",    "ring_code", "range",
                                                 "luma_limbs",   "azimuth",    "suppression"};
  static_assert(sizeof(names) / sizeof(names[0]) == kStageCount, "one name per Stage");
  const int i = static_cast<int>(s);
  return i >= 0 && i < kStageCount ? names[i] : "?";
}

int RejectionCounts::total() const {
  int t = 0;
  for (int x : n) t += x;
  return t;
}

namespace {

class StderrDebug final : public DetectorDebug {
 public:
  void begin_frame(long frame) override { std::fprintf(stderr, "frame %ld\n", frame); }
  void text(Stage stage, const std::string& line) override { std::fprintf(stderr, "%s: %s\n", to_string(stage), line.c_str()); }
};

class DirectoryDebug final : public DetectorDebug {
 public:
  explicit DirectoryDebug(std::string dir) : dir_(std::move(dir)) {}
  void begin_frame(long frame) override {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%06ld", frame);
    stem_ = dir_ + "/" + name;
    text_.close();
    text_.open(stem_ + ".txt");
  }
  void text(Stage stage, const std::string& line) override {
    if (text_) text_ << to_string(stage) << ": " << line << "\n";
  }
  void image(Stage stage, const std::string& name, const cv::Mat& img) override {
    if (stem_.empty() || img.empty()) return;
    // Binary PGM / PPM (the core links opencv_core only); a file that cannot be written
    // costs the image, never the detection.
    if (img.type() != CV_8UC1 && img.type() != CV_8UC3) return;
    const bool grey = img.type() == CV_8UC1;
    std::ofstream f(stem_ + "_" + to_string(stage) + "_" + name + (grey ? ".pgm" : ".ppm"), std::ios::binary);
    f << (grey ? "P5\n" : "P6\n") << img.cols << " " << img.rows << "\n255\n";
    std::vector<uint8_t> row(static_cast<size_t>(img.cols) * img.channels());
    for (int y = 0; y < img.rows && f; ++y) {
      const uint8_t* p = img.ptr<uint8_t>(y);
      if (grey) {
        for (int x = 0; x < img.cols; ++x) row[x] = p[x] ? 255 : 0;  // masks: 0 / 1 -> black / white
      } else {
        for (int x = 0; x < img.cols; ++x) row[3 * x] = p[3 * x + 2], row[3 * x + 1] = p[3 * x + 1], row[3 * x + 2] = p[3 * x];
      }
      f.write(reinterpret_cast<const char*>(row.data()), static_cast<std::streamsize>(row.size()));
    }
  }

 private:
  std::string dir_, stem_;
  std::ofstream text_;
};

}  // namespace

std::shared_ptr<DetectorDebug> debug_to_stderr() { return std::make_shared<StderrDebug>(); }

std::shared_ptr<DetectorDebug> debug_to_directory(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir)) throw Error("debug_dir: " + dir + ": cannot create the directory");
  return std::make_shared<DirectoryDebug>(dir);
}

}  // namespace formation
