#include "common/log.h"

#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace sitenav::log {
namespace {

TEST(LogTest, LineIsOneJsonObjectWithTheStandardKeysAndFields) {
  InitLogging("bim");
  std::string line = FormatLine(Level::kWarning, "slow parse", {{"line", 1234}, {"ratio", 0.5}, {"ok", false},
                                                                 {"path", std::string("/data/a.ifc")}});
  ASSERT_EQ(line.back(), '\n');
  EXPECT_EQ(line.find('\n'), line.size() - 1);
  nlohmann::json json = nlohmann::json::parse(line);
  EXPECT_EQ(json["level"], "warning");
  EXPECT_EQ(json["service"], "bim");
  EXPECT_EQ(json["message"], "slow parse");
  EXPECT_EQ(json["line"], 1234);
  EXPECT_DOUBLE_EQ(json["ratio"].get<double>(), 0.5);
  EXPECT_EQ(json["ok"], false);
  EXPECT_EQ(json["path"], "/data/a.ifc");
  // RFC 3339 UTC with microseconds, e.g. 2026-12-13T05:16:52.123456Z.
  std::string time = json["time"];
  EXPECT_EQ(time.size(), 27u) << time;
  EXPECT_EQ(time.back(), 'Z');
}

TEST(LogTest, QuotesNewlinesAndBadUtf8StayOnOneValidLine) {
  std::string line = FormatLine(Level::kError, "bad \"name\"\nsecond line", {{"raw", std::string("K\xFF\xFE" "che")}});
  EXPECT_EQ(line.find('\n'), line.size() - 1);
  nlohmann::json json = nlohmann::json::parse(line);
  EXPECT_EQ(json["message"], "bad \"name\"\nsecond line");
  EXPECT_EQ(json["raw"].get<std::string>().substr(0, 1), "K");
}

TEST(LogTest, ParseLevel) {
  Level level = Level::kInfo;
  EXPECT_TRUE(ParseLevel("debug", &level));
  EXPECT_EQ(level, Level::kDebug);
  EXPECT_TRUE(ParseLevel("error", &level));
  EXPECT_EQ(level, Level::kError);
  EXPECT_FALSE(ParseLevel("verbose", &level));
  EXPECT_EQ(level, Level::kError);
}

}  // namespace
}  // namespace sitenav::log
