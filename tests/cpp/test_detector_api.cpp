// The detector's inspection API (detector.hpp): parameters' YAML form and validation,
// named rejections, per-stage times and the debug sink, on a synthesised mark.
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "detector_scenes.hpp"
#include "formation/detector.hpp"
#include "formation/types.hpp"

using namespace formation;

namespace {

struct Collect final : DetectorDebug {
  std::vector<std::pair<Stage, std::string>> lines;
  std::set<std::string> images;
  long frames = 0;
  void begin_frame(long) override { ++frames; }
  void text(Stage s, const std::string& l) override { lines.emplace_back(s, l); }
  void image(Stage s, const std::string& n, const cv::Mat&) override { images.insert(std::string(to_string(s)) + "/" + n); }
};

}  // namespace

TEST(DetectorApi, ParametersRoundTripThroughYaml) {
  DetectorParameters p;
  p.min_chroma = 22;
  p.max_id_rms = 0.3;
  const DetectorParameters q = DetectorParameters::from_yaml(p.to_yaml());
  EXPECT_EQ(q.min_chroma, 22);
  EXPECT_EQ(q.max_id_rms, 0.3);
  EXPECT_EQ(q.to_yaml(), p.to_yaml());
  EXPECT_EQ(DetectorParameters::field_names().size(), 8u);
  EXPECT_EQ(DetectorParameters::from_yaml("%YAML:1.0\n---\n# nothing\n").to_yaml(), DetectorParameters().to_yaml());
}

TEST(DetectorApi, BadParametersNameTheField) {
  auto message = [](const std::string& yaml) {
    try {
      DetectorParameters::from_yaml(yaml);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message("min_chroma: 256\n"), "DetectorParameters: min_chroma: expected 0-255 grey levels, got 256");
  EXPECT_NE(message("min_dominance: -0.1\n").find("DetectorParameters: min_dominance: expected [0, 1]"), std::string::npos);
  EXPECT_NE(message("wrong_key: 1\n").find("wrong_key: unknown parameter"), std::string::npos);
  EXPECT_NE(message("max_id_rms: 0.2 px\n").find("max_id_rms: expected a number"), std::string::npos);
  DetectorParameters p;
  p.min_height_px = std::nan("");
  EXPECT_THROW(MarkDetector(Camera(), MarkSpec(), p), Error);
}

TEST(DetectorApi, NamesAreUniqueAndComplete) {
  std::set<std::string> names;
  for (int i = 0; i < kRejectionCount; ++i) names.insert(to_string(static_cast<Rejection>(i)));
  EXPECT_EQ(names.size(), static_cast<size_t>(kRejectionCount));
  EXPECT_EQ(names.count("?"), 0u);
  EXPECT_STREQ(to_string(Rejection::CodeUnread), "CodeUnread");
  std::set<std::string> stages;
  for (int i = 0; i < kStageCount; ++i) stages.insert(to_string(static_cast<Stage>(i)));
  EXPECT_EQ(stages.size(), static_cast<size_t>(kStageCount));
  EXPECT_STREQ(to_string(Stage::RingCode), "ring_code");
}

TEST(DetectorApi, StagesAreTimedAndReportedToTheSink) {
  Camera c;
  MarkSpec s;
  MarkDetector det(c, s);
  const cv::Mat img = test_scenes::straight_on(c, s, 77, 1.5);
  ASSERT_EQ(det.detect(img).size(), 1u);
  EXPECT_EQ(det.detect(img)[0].id, 77);
  double sum = 0;
  for (double t : det.last_stage_times()) {
    EXPECT_GE(t, 0.0);
    sum += t;
  }
  EXPECT_LE(sum, det.last_time());
  EXPECT_GT(det.last_stage_times()[static_cast<int>(Stage::RingCode)], 0.0);
  EXPECT_GT(det.last_stage_times()[static_cast<int>(Stage::Azimuth)], 0.0);

  auto sink = std::make_shared<Collect>();
  det.set_debug(sink);
  det.detect(img);
  EXPECT_EQ(sink->frames, 1);
  // The colour masks, and each pass's columns drawn on its seed (one pass here, as the
  // pair's seed reads the mark and covers its lone zones).
  EXPECT_EQ(sink->images, (std::set<std::string>{"colour_zones/top", "colour_zones/bottom", "columns/pass00"}));
  std::set<Stage> said;
  for (const auto& [stage, line] : sink->lines) said.insert(stage);
  for (Stage st : {Stage::Extent, Stage::RingCode, Stage::Azimuth, Stage::Suppression}) EXPECT_EQ(said.count(st), 1u) << to_string(st);
  det.set_debug(nullptr);
  det.detect(img);
  EXPECT_EQ(sink->frames, 1);  // off again
}

TEST(DetectorApi, RejectionsAreCountedByReason) {
  Camera c;
  MarkSpec s;
  DetectorParameters p;
  p.min_height_px = 400;  // every candidate is too small
  MarkDetector det(c, s, p);
  EXPECT_EQ(det.reject_counts().total(), 0);
  EXPECT_TRUE(det.detect(test_scenes::straight_on(c, s, 77, 1.5)).empty());
  EXPECT_GE(det.reject_counts()[Rejection::TooSmall], 1);
  EXPECT_EQ(det.reject_counts().total(), det.reject_counts()[Rejection::TooSmall] + det.reject_counts()[Rejection::RepeatedExtent]);
}
