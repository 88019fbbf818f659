// Instruction parsing on the sample building's places (codes like H101, R230; long names in English and
// German: "Lecture Hall", "Küche", "Flur Ost"; three storeys, floors 1-3 as the codes count them).
#include "services/route_planner/instruction_parser.h"

#include <algorithm>

#include "gtest/gtest.h"
#include "services/route_planner/sample_scene_graph.h"

namespace sitenav::planner {
namespace {

const SceneRouteGraph& Sample() { return SampleRouteGraph(); }

v1::ParseInstructionResponse Parse(const std::string& text, const std::string& default_start = "") {
  return ParseInstruction(Sample(), text, default_start);
}

std::vector<std::string> Codes(const google::protobuf::RepeatedPtrField<v1::PlaceMatch>& matches) {
  std::vector<std::string> codes;
  for (const v1::PlaceMatch& m : matches) codes.push_back(m.place().code());
  return codes;
}

bool Has(const std::vector<std::string>& codes, const std::string& code) {
  return std::find(codes.begin(), codes.end(), code) != codes.end();
}

TEST(InstructionParserTest, CodesInEitherOrder) {
  for (const std::string text : {"from H101 to R230", "Inspect R230 starting from H101.", "go to r230, start at h101"}) {
    v1::ParseInstructionResponse r = Parse(text);
    ASSERT_EQ(r.outcome(), v1::PARSE_OUTCOME_RESOLVED) << text << ": " << r.message();
    EXPECT_EQ(r.start().place().code(), "H101") << text;
    EXPECT_EQ(r.target().place().code(), "R230") << text;
    EXPECT_EQ(r.target().match_kind(), v1::PLACE_MATCH_KIND_CODE);
    EXPECT_EQ(r.target().score(), 1.0);
    EXPECT_EQ(r.target().place().long_name(), "Lecture Hall");
  }
}

TEST(InstructionParserTest, LongNamesAndSynonymsWithTheDefaultStart) {
  v1::ParseInstructionResponse kitchen = Parse("go to the kitchen", "H101");
  ASSERT_EQ(kitchen.outcome(), v1::PARSE_OUTCOME_RESOLVED) << kitchen.message();
  EXPECT_EQ(kitchen.target().place().long_name(), "Küche");
  EXPECT_EQ(kitchen.target().match_kind(), v1::PLACE_MATCH_KIND_LONG_NAME);
  EXPECT_LT(kitchen.target().score(), 1.0) << "through a synonym";
  EXPECT_EQ(kitchen.start().place().code(), "H101");

  v1::ParseInstructionResponse named = Parse("go from the lobby to the lecture hall");
  ASSERT_EQ(named.outcome(), v1::PARSE_OUTCOME_RESOLVED) << named.message();
  EXPECT_EQ(named.start().place().long_name(), "Lobby");
  EXPECT_EQ(named.target().place().code(), "R230");
  EXPECT_EQ(named.target().score(), 1.0);

  // The IFC Name ("230") of the lecture hall.
  v1::ParseInstructionResponse by_name = Parse("walk to room 230", "H101");
  ASSERT_EQ(by_name.outcome(), v1::PARSE_OUTCOME_RESOLVED) << by_name.message();
  EXPECT_EQ(by_name.target().place().code(), "R230");
  EXPECT_EQ(by_name.target().match_kind(), v1::PLACE_MATCH_KIND_NAME);

  // A window code means the room it is in.
  v1::ParseInstructionResponse window = Parse("inspect W105", "H102");
  ASSERT_EQ(window.outcome(), v1::PARSE_OUTCOME_RESOLVED) << window.message();
  EXPECT_EQ(window.target().place().code(), Sample().SpaceOfComponent("W105")->place().code());
}

TEST(InstructionParserTest, FloorsSelectAmongSameNames) {
  v1::ParseInstructionResponse any = Parse("go to the classroom", "H101");
  EXPECT_EQ(any.outcome(), v1::PARSE_OUTCOME_AMBIGUOUS) << any.message();
  std::vector<std::string> classrooms = Codes(any.target_candidates());
  EXPECT_GE(classrooms.size(), 3u);
  for (const v1::PlaceMatch& m : any.target_candidates()) {
    if (m.score() == any.target_candidates(0).score()) {
      EXPECT_EQ(m.place().long_name(), "Classroom");
    }
  }
  EXPECT_FALSE(any.has_target()) << "no guess";

  v1::ParseInstructionResponse third = Parse("go to the classroom on floor 3", "H101");
  ASSERT_EQ(third.outcome(), v1::PARSE_OUTCOME_RESOLVED) << third.message();
  EXPECT_EQ(third.target().place().storey_index(), 2);
  EXPECT_EQ(third.target().place().long_name(), "Classroom");

  v1::ParseInstructionResponse west = Parse("from the lobby on the ground floor to the corridor west on the second floor");
  ASSERT_EQ(west.outcome(), v1::PARSE_OUTCOME_RESOLVED) << west.message();
  EXPECT_EQ(west.start().place().code(), "H101");
  EXPECT_EQ(west.target().place().storey_index(), 1);
  EXPECT_EQ(west.target().place().long_name(), "Corridor West");

  // "Flur Ost" on floor 3 is the east corridor too (synonyms), but not on floor 2.
  v1::ParseInstructionResponse east = Parse("go to the east corridor on level 3", "H101");
  ASSERT_EQ(east.outcome(), v1::PARSE_OUTCOME_RESOLVED) << east.message();
  EXPECT_EQ(east.target().place().long_name(), "Flur Ost");

  v1::ParseInstructionResponse stairs = Parse("walk to the staircase on floor 2", "H201");
  EXPECT_EQ(stairs.outcome(), v1::PARSE_OUTCOME_AMBIGUOUS) << stairs.message();
  std::vector<std::string> s = Codes(stairs.target_candidates());
  ASSERT_GE(s.size(), 2u);
  EXPECT_EQ(stairs.target_candidates(0).score(), stairs.target_candidates(1).score());
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(stairs.target_candidates(i).place().storey_index(), 1);
    EXPECT_EQ(stairs.target_candidates(i).place().code()[0], 'S');
    EXPECT_EQ(stairs.target_candidates(i).match_kind(), v1::PLACE_MATCH_KIND_KIND_AND_FLOOR);
  }
}

TEST(InstructionParserTest, UnknownPlacesComeBackWithCandidates) {
  // The MEP room is on floor 3 (R312): on floor 2 it is unknown, with the floor-3 room as candidate.
  v1::ParseInstructionResponse mep = Parse("inspect the MEP room on floor 2", "H201");
  EXPECT_EQ(mep.outcome(), v1::PARSE_OUTCOME_UNKNOWN_PLACE) << mep.message();
  ASSERT_GT(mep.target_candidates_size(), 0);
  EXPECT_EQ(mep.target_candidates(0).place().long_name(), "MEP Room");
  EXPECT_FALSE(mep.has_target());
  v1::ParseInstructionResponse mep3 = Parse("inspect the MEP room on floor 3", "H201");
  ASSERT_EQ(mep3.outcome(), v1::PARSE_OUTCOME_RESOLVED) << mep3.message();
  EXPECT_EQ(mep3.target().place().long_name(), "MEP Room");

  // Seed 000's example codes: the sample building numbers its rooms so that they exist.
  v1::ParseInstructionResponse seed = Parse("from H105 to R230");
  ASSERT_EQ(seed.outcome(), v1::PARSE_OUTCOME_RESOLVED) << seed.message();
  EXPECT_EQ(seed.start().place().long_name(), "Corridor East");
  EXPECT_EQ(seed.target().place().long_name(), "Lecture Hall");
  // Codes that this building does not have: unknown, not guessed.
  v1::ParseInstructionResponse missing = Parse("from H109 to R299");
  EXPECT_EQ(missing.outcome(), v1::PARSE_OUTCOME_UNKNOWN_PLACE) << missing.message();
  std::vector<std::string> unknown(missing.unknown_mentions().begin(), missing.unknown_mentions().end());
  EXPECT_TRUE(Has(unknown, "H109"));
  EXPECT_TRUE(Has(unknown, "R299"));

  v1::ParseInstructionResponse gym = Parse("go to the gymnasium", "H101");
  EXPECT_EQ(gym.outcome(), v1::PARSE_OUTCOME_UNKNOWN_PLACE);
  ASSERT_EQ(gym.unknown_mentions_size(), 1);
  EXPECT_EQ(gym.unknown_mentions(0), "gymnasium");

  v1::ParseInstructionResponse typo = Parse("go to the kitchn", "H101");
  EXPECT_EQ(typo.outcome(), v1::PARSE_OUTCOME_UNKNOWN_PLACE);
  ASSERT_GT(typo.target_candidates_size(), 0);
  EXPECT_EQ(typo.target_candidates(0).place().long_name(), "Küche");
}

TEST(InstructionParserTest, MissingTargetOrStart) {
  EXPECT_EQ(Parse("start from H101").outcome(), v1::PARSE_OUTCOME_NO_TARGET);
  EXPECT_EQ(Parse("").outcome(), v1::PARSE_OUTCOME_NO_TARGET);
  v1::ParseInstructionResponse no_start = Parse("inspect R230");
  EXPECT_EQ(no_start.outcome(), v1::PARSE_OUTCOME_NO_START);
  EXPECT_EQ(no_start.target().place().code(), "R230");
}

}  // namespace
}  // namespace sitenav::planner
