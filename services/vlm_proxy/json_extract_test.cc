#include "services/vlm_proxy/json_extract.h"

#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sitenav::vlm {
namespace {

using ::testing::HasSubstr;
using nlohmann::json;

// A reply as a model might write it, and what extraction must make of it.
struct ReplyCase {
  const char* name;
  std::string reply;
  // Expected object (JSON text), or empty when extraction must fail.
  std::string expected;
  std::vector<std::string> fixes;
  bool truncated = false;
  // For failures: a part of the error message.
  std::string error = "";
};

const std::string kAnswer = R"({"actions": ["move_forward", "turn_left"], "done": false, "rationale": "door ahead on the left"})";

// Replies modelled on what Qwen2.5/3-VL, DeepSeek-R1 distills, llama.cpp and Ollama models return.
std::vector<ReplyCase> Corpus() {
  return {
      {"clean", kAnswer, kAnswer, {}},
      {"fenced_json", "```json\n" + kAnswer + "\n```", kAnswer, {"code_fence"}},
      {"fenced_bare", "```\n" + kAnswer + "\n```\n", kAnswer, {"code_fence"}},
      {"fenced_one_line", "```json" + kAnswer + "```", kAnswer, {"code_fence"}},
      {"fence_inside_prose",
       "Here is my decision:\n```json\n" + kAnswer + "\n```\nLet me know if you need anything else.", kAnswer,
       {"code_fence", "surrounding_text"}},
      {"qwen3_think",
       "<think>\nThe doorway is to the left of frame 20, so {turn left} first.\n</think>\n\n" + kAnswer, kAnswer,
       {"think_block"}},
      {"r1_open_tag_in_prompt",
       "Okay, the user wants me to reach the door. Frame 18 shows it on the left.\n</think>\n\n" + kAnswer, kAnswer,
       {"think_block"}},
      {"think_then_fence", "<think>short</think>```json\n" + kAnswer + "\n```", kAnswer,
       {"think_block", "code_fence"}},
      {"unclosed_think_then_answer", "<think>I see a door on the left.\n" + kAnswer, kAnswer,
       {"unclosed_think", "surrounding_text"}},
      {"unclosed_think_cut_while_reasoning", "<think>\nLet me look at frame 1. The corridor", "", {}, false,
       "unclosed <think>"},
      {"only_think", "<think>hmm</think>\n", "", {}, false, "only <think> reasoning"},
      {"prose_around", "Based on the frames, the best next step is:\n" + kAnswer + "\nThis keeps the robot safe.",
       kAnswer, {"surrounding_text"}},
      {"braces_in_prose_before", "The format {action list} is clear. Answer: " + kAnswer, kAnswer,
       {"surrounding_text"}},
      {"format_example_then_answer",
       "The format is {\"actions\": [\"stop\"], \"done\": true, \"rationale\": \"...\"}.\nMy answer: " + kAnswer,
       kAnswer, {"surrounding_text"}},
      {"python_dict", "{'actions': ['turn_left'], 'done': False, 'rationale': 'door on the left'}",
       R"({"actions": ["turn_left"], "done": false, "rationale": "door on the left"})",
       {"single_quotes", "python_literals"}},
      {"python_escaped_quote", R"({'rationale': 'it\'s the door', "note": None})",
       R"({"rationale": "it's the door", "note": null})", {"single_quotes", "python_literals"}},
      {"double_quote_in_single_quoted", R"({'rationale': 'the "EXIT" sign'})", R"({"rationale": "the \"EXIT\" sign"})",
       {"single_quotes"}},
      {"trailing_commas", R"({"actions": ["move_forward", "turn_left",], "done": false, "rationale": "x",})",
       R"({"actions": ["move_forward", "turn_left"], "done": false, "rationale": "x"})", {"trailing_commas"}},
      {"unquoted_keys", R"({actions: ["stop"], done: true, rationale: "at the door"})",
       R"({"actions": ["stop"], "done": true, "rationale": "at the door"})", {"unquoted_keys"}},
      {"raw_newline_in_string", "{\"rationale\": \"line one\nline two\", \"done\": true}",
       R"({"rationale": "line one\nline two", "done": true})", {"string_escapes"}},
      {"nested_objects_and_braces_in_strings",
       R"({"route": {"index": 2, "via": {"door": "D1.02"}}, "reason": "shortest {path} \"A}\""})",
       R"({"route": {"index": 2, "via": {"door": "D1.02"}}, "reason": "shortest {path} \"A}\""})", {}},
      {"unicode", R"({"rationale": "Tür links – 左转 🚪", "done": false, "actions": []})",
       R"({"rationale": "Tür links – 左转 🚪", "done": false, "actions": []})", {}},
      {"unicode_escapes", R"({"rationale": "caf\u00e9 \ud83d\udeaa"})", R"({"rationale": "café 🚪"})", {}},
      {"numbers_as_strings", R"({"votes": [{"frame": "0", "class": "soft", "confidence": "0.9"}]})",
       R"({"votes": [{"frame": "0", "class": "soft", "confidence": "0.9"}]})", {}},
      // Truncated at max_tokens.
      {"cut_in_string", R"({"actions": ["move_forward"], "done": false, "rationale": "The corridor continues to)",
       R"({"actions": ["move_forward"], "done": false, "rationale": "The corridor continues to"})", {"truncated"},
       true},
      {"cut_after_key", R"({"actions": ["turn_left"], "done": false, "rationale":)",
       R"({"actions": ["turn_left"], "done": false})", {"truncated"}, true},
      {"cut_in_key", R"({"actions": ["turn_left"], "done": false, "ratio)", R"({"actions": ["turn_left"], "done": false})",
       {"truncated"}, true},
      {"cut_in_array", R"({"actions": ["move_forward", "turn_le)", R"({"actions": ["move_forward", "turn_le"]})",
       {"truncated"}, true},
      {"cut_after_comma", R"({"actions": ["move_forward",)", R"({"actions": ["move_forward"]})", {"truncated"}, true},
      {"cut_in_number", R"({"votes": [{"frame": 0, "class": "soft", "confidence": 0.8)",
       R"({"votes": [{"frame": 0, "class": "soft"}]})", {"truncated"}, true},
      {"cut_in_literal", "<think>ok</think>\n```json\n{\"actions\": [\"stop\"], \"done\": tr",
       R"({"actions": ["stop"]})", {"think_block", "code_fence", "truncated"}, true},
      {"cut_inside_utf8", "{\"rationale\": \"\xe5\xb7\xa6\xe8\xbd", R"({"rationale": "左"})", {"truncated"}, true},
      {"cut_in_escape", R"({"rationale": "a\)", R"({"rationale": "a"})", {"truncated"}, true},
      // Beyond repair.
      {"empty", "", "", {}, false, "empty"},
      {"whitespace", " \n\t ", "", {}, false, "empty"},
      {"refusal", "I'm sorry, but I can't help with navigating this building.", "", {}, false, "no JSON object"},
      {"top_level_array", R"(["move_forward", "turn_left"])", "", {}, false, "no JSON object"},
      {"bare_words", R"({"actions": [move forward], "done": false})", "", {}, false, "'move' is not a JSON value"},
      {"unescaped_quotes", R"({"rationale": "the sign says "EXIT" here", "done": true})", "", {}, false,
       "expected ',' or '}'"},
      {"nan", R"({"confidence": NaN})", "", {}, false, "'NaN' is not a JSON value"},
      {"missing_colon", R"({"actions" ["stop"]})", "", {}, false, "expected ':'"},
      {"too_deep", std::string(100, '[').insert(0, "{\"a\": ") + std::string(100, ']') + "}", "", {}, false,
       "deeper than 64"},
  };
}

class ReplyCorpusTest : public ::testing::TestWithParam<ReplyCase> {};

TEST_P(ReplyCorpusTest, ExtractsWhatTheModelMeant) {
  const ReplyCase& c = GetParam();
  absl::StatusOr<ExtractedJson> got = ExtractJsonObject(c.reply);
  if (c.expected.empty()) {
    ASSERT_FALSE(got.ok()) << got->value.dump();
    EXPECT_EQ(got.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(got.status().message(), HasSubstr(c.error));
    return;
  }
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->value, json::parse(c.expected)) << got->value.dump();
  EXPECT_EQ(got->fixes, c.fixes);
  EXPECT_EQ(got->truncated, c.truncated);
}

INSTANTIATE_TEST_SUITE_P(Replies, ReplyCorpusTest, ::testing::ValuesIn(Corpus()),
                         [](const ::testing::TestParamInfo<ReplyCase>& info) { return info.param.name; });

// The decide-actions answer of seed 000 section 2.3 (L = 2).
const json kDecideActionsSchema = json::parse(R"({
  "type": "object",
  "required": ["actions", "done", "rationale"],
  "additionalProperties": false,
  "properties": {
    "actions": {"type": "array", "maxItems": 2,
                "items": {"type": "string", "enum": ["move_forward", "turn_left", "turn_right", "stop"]}},
    "done": {"type": "boolean"},
    "rationale": {"type": "string", "minLength": 1, "maxLength": 200}
  }
})");

// Seed 002 section IV-A: one vote per frame.
const json kTraversabilitySchema = json::parse(R"({
  "type": "object",
  "required": ["votes"],
  "properties": {
    "votes": {"type": "array", "minItems": 1, "maxItems": 3, "items": {
      "type": "object", "required": ["frame", "class", "confidence"], "additionalProperties": false,
      "properties": {
        "frame": {"type": "integer", "minimum": 0},
        "class": {"enum": ["soft", "rigid"]},
        "confidence": {"type": "number", "minimum": 0, "maximum": 1},
        "note": {"type": ["string", "null"]}
      }}}
  }
})");

std::string Message(const absl::Status& status) { return std::string(status.message()); }

absl::Status Validate(std::string_view reply, const json& schema) {
  absl::StatusOr<ExtractedJson> got = ExtractJsonObject(reply);
  if (!got.ok()) return got.status();
  return ValidateSchema(got->value, schema);
}

TEST(ValidateSchemaTest, AcceptsValidAnswers) {
  EXPECT_TRUE(Validate(kAnswer, kDecideActionsSchema).ok());
  EXPECT_TRUE(Validate(R"({"actions": [], "done": true, "rationale": "arrived"})", kDecideActionsSchema).ok());
  EXPECT_TRUE(Validate(R"({"votes": [{"frame": 0, "class": "soft", "confidence": 0.9, "note": null},
                                    {"frame": 1.0, "class": "rigid", "confidence": 1}]})",
                       kTraversabilitySchema)
                  .ok());
}

TEST(ValidateSchemaTest, NamesTheActionOutsideTheAllowedSet) {
  absl::Status status = Validate(R"({"actions": ["move_forward", "fly_up"], "done": false, "rationale": "up"})",
                                 kDecideActionsSchema);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Message(status), "actions[1]: 'fly_up' is not one of move_forward, turn_left, turn_right, stop");
}

TEST(ValidateSchemaTest, ListsEveryViolationByPath) {
  absl::Status status = Validate(
      R"({"actions": ["stop", "stop", "stop"], "done": "no", "extra": 1})", kDecideActionsSchema);
  EXPECT_EQ(Message(status),
            "(root): missing required property 'rationale'; actions: has 3 items, more than the maximum 2; "
            "done: expected boolean, got string 'no'; (root): unexpected property 'extra'");
}

TEST(ValidateSchemaTest, RejectsNumbersWrittenAsStrings) {
  absl::Status status =
      Validate(R"({"votes": [{"frame": "0", "class": "soft", "confidence": "0.9"}]})", kTraversabilitySchema);
  EXPECT_EQ(Message(status),
            "votes[0].confidence: expected number, got string '0.9'; votes[0].frame: expected integer, got string '0'");
}

TEST(ValidateSchemaTest, ChecksBoundsAndLengths) {
  EXPECT_EQ(Message(Validate(R"({"votes": [{"frame": -1, "class": "soft", "confidence": 1.2}]})", kTraversabilitySchema)),
            "votes[0].confidence: 1.2 is above the maximum 1; votes[0].frame: -1 is below the minimum 0");
  EXPECT_EQ(Message(Validate(R"({"votes": [{"frame": 0.5, "class": "hard", "confidence": 0}]})", kTraversabilitySchema)),
            "votes[0].class: 'hard' is not one of soft, rigid; votes[0].frame: expected integer, got number 0.5");
  EXPECT_EQ(Message(Validate(R"({"votes": []})", kTraversabilitySchema)),
            "votes: has 0 items, fewer than the minimum 1");
  EXPECT_EQ(Message(Validate(R"({"actions": [], "done": true, "rationale": ""})", kDecideActionsSchema)),
            "rationale: is 0 characters long, shorter than the minimum 1");
}

TEST(ValidateSchemaTest, TruncatedAnswersFailOnWhatWasCut) {
  EXPECT_EQ(Message(Validate(R"({"actions": ["turn_left"], "done": false, "rationale":)", kDecideActionsSchema)),
            "(root): missing required property 'rationale'");
  EXPECT_EQ(Message(Validate(R"({"actions": ["move_forward", "turn_le)", kDecideActionsSchema)),
            "(root): missing required property 'done'; (root): missing required property 'rationale'; "
            "actions[1]: 'turn_le' is not one of move_forward, turn_left, turn_right, stop");
}

TEST(ValidateSchemaTest, QuotesOddKeysInPaths) {
  json schema = json::parse(R"({"type": "object", "additionalProperties": {"type": "number"}})");
  EXPECT_EQ(Message(ValidateSchema(json::parse(R"({"frame 1": "x"})"), schema)), "['frame 1']: expected number, got string 'x'");
}

TEST(ValidateSchemaTest, CapsTheNumberOfReportedErrors) {
  json schema = json::parse(R"({"type": "array", "items": {"type": "string"}})");
  absl::Status status = ValidateSchema(json::parse("[1,2,3,4,5,6,7,8,9,10,11,12]"), schema);
  EXPECT_THAT(status.message(), HasSubstr("[9]: expected string, got number 10; and 2 more"));
}

TEST(ValidateSchemaTest, RefusesSchemasWithUncheckedKeywords) {
  json schema = json::parse(R"({"type": "object", "properties": {"code": {"type": "string", "pattern": "^D"}}})");
  absl::Status status = ValidateSchema(json::parse(R"({"code": "D1"})"), schema);
  EXPECT_EQ(status.code(), absl::StatusCode::kInternal);
  EXPECT_EQ(Message(status), "schema at code: unsupported keyword 'pattern'");
  EXPECT_EQ(Message(ValidateSchema(json::object(), json::parse(R"({"type": "dict"})"))),
            "schema at (root): unknown type 'dict'");
}

}  // namespace
}  // namespace sitenav::vlm
