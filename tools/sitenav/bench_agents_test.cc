#include "tools/sitenav/bench_agents.h"

#include <string>

#include "gtest/gtest.h"

namespace sitenav::cli {
namespace {

TEST(ParseBenchAgentsTest, KindsNamesAndDetectorRates) {
  const absl::StatusOr<std::vector<v1::AgentSpec>> agents =
      ParseBenchAgents("expert,P1:frontier:miss=0.6:fp=0.004,P3:value_map:fp=0.0005:miss=0.1,vlm");
  ASSERT_TRUE(agents.ok()) << agents.status();
  ASSERT_EQ(agents->size(), 4u);
  EXPECT_EQ((*agents)[0].name(), "expert");
  EXPECT_EQ((*agents)[0].kind(), v1::AGENT_KIND_EXPERT);
  EXPECT_FALSE((*agents)[0].has_detector());

  const v1::AgentSpec& p1 = (*agents)[1];
  EXPECT_EQ(p1.name(), "P1");
  EXPECT_EQ(p1.kind(), v1::AGENT_KIND_FRONTIER);
  EXPECT_EQ(p1.detector().kind(), v1::DETECTOR_KIND_SIMULATED);
  EXPECT_DOUBLE_EQ(p1.detector().rates().miss_rate(), 0.6);
  EXPECT_DOUBLE_EQ(p1.detector().rates().false_positive_rate(), 0.004);

  const v1::AgentSpec& p3 = (*agents)[2];
  EXPECT_EQ(p3.name(), "P3");
  EXPECT_EQ(p3.kind(), v1::AGENT_KIND_VALUE_MAP);
  EXPECT_DOUBLE_EQ(p3.detector().rates().miss_rate(), 0.1);
  EXPECT_DOUBLE_EQ(p3.detector().rates().false_positive_rate(), 0.0005);

  EXPECT_EQ((*agents)[3].kind(), v1::AGENT_KIND_VLM);
  EXPECT_EQ((*agents)[3].name(), "vlm");
}

TEST(ParseBenchAgentsTest, OneRateLeavesTheOtherZeroAndKindAloneTakesSettings) {
  const absl::StatusOr<std::vector<v1::AgentSpec>> agents = ParseBenchAgents("value_map:miss=1");
  ASSERT_TRUE(agents.ok()) << agents.status();
  ASSERT_EQ(agents->size(), 1u);
  EXPECT_EQ((*agents)[0].name(), "value_map");
  EXPECT_DOUBLE_EQ((*agents)[0].detector().rates().miss_rate(), 1.0);
  EXPECT_DOUBLE_EQ((*agents)[0].detector().rates().false_positive_rate(), 0.0);
}

// Each bad item is refused naming --agents, the item and what is wrong with it.
TEST(ParseBenchAgentsTest, BadItemsNameTheFlagTheItemAndTheProblem) {
  const struct {
    const char* text;
    const char* item;
    const char* what;
  } cases[] = {
      {"expert,P2:value_map:miss=1.5", "'P2:value_map:miss=1.5'", "not a probability"},
      {"P2:value_map:miss=-0.1", "'P2:value_map:miss=-0.1'", "not a probability"},
      {"P2:value_map:fp=abc", "'P2:value_map:fp=abc'", "fp='abc'"},
      {"P2:value_map:fp=nan", "'P2:value_map:fp=nan'", "not a probability"},
      {"P2:value_map:fp=", "'P2:value_map:fp='", "not a probability"},
      {"P2:value_map:recall=0.5", "'P2:value_map:recall=0.5'", "unknown setting 'recall'"},
      {"P2:value_map:miss=0.1:miss=0.2", "'P2:value_map:miss=0.1:miss=0.2'", "given twice"},
      {"P2:value_map:miss=0.1:x", "'P2:value_map:miss=0.1:x'", "after the detector settings"},
      {"expert:miss=0.1", "'expert:miss=0.1'", "frontier and value_map only"},
      {"P4:vlm:fp=0.1", "'P4:vlm:fp=0.1'", "frontier and value_map only"},
      {"P2:robot", "'P2:robot'", "'robot' is not expert"},
      {"a:b:value_map", "'a:b:value_map'", "expected KIND or NAME:KIND"},
      {":value_map", "':value_map'", "expected KIND or NAME:KIND"},
      {"P2:", "'P2:'", "expected KIND or NAME:KIND"},
  };
  for (const auto& c : cases) {
    const absl::StatusOr<std::vector<v1::AgentSpec>> agents = ParseBenchAgents(c.text);
    ASSERT_FALSE(agents.ok()) << c.text;
    EXPECT_EQ(agents.status().code(), absl::StatusCode::kInvalidArgument) << c.text;
    const std::string message(agents.status().message());
    EXPECT_EQ(message.rfind("--agents: ", 0), 0u) << message;
    EXPECT_NE(message.find(c.item), std::string::npos) << message;
    EXPECT_NE(message.find(c.what), std::string::npos) << message;
  }
  EXPECT_NE(ParseBenchAgents(",,").status().message().find("--agents: at least one agent"), std::string::npos);
}

}  // namespace
}  // namespace sitenav::cli
