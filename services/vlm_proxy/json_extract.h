// Reading the JSON answer out of what a real model replied, and checking it against a task's schema.
//
// Models asked for "a JSON object" wrap it in code fences, prefix it with <think>...</think> reasoning
// (Qwen3, DeepSeek-R1), surround it with prose, write Python dicts (single quotes, True/None), leave
// trailing commas, or stop mid-object at max_tokens. ExtractJsonObject undoes those, says what it
// repaired, and refuses anything it would have to guess at; ValidateSchema is then strict.
//
//   SITENAV_ASSIGN_OR_RETURN(ExtractedJson answer, ExtractJsonObject(reply.text));
//   SITENAV_RETURN_IF_ERROR(ValidateSchema(answer.value, task_schema));
//
// Both functions are pure and thread-safe.
#ifndef SITENAV_SERVICES_VLM_PROXY_JSON_EXTRACT_H_
#define SITENAV_SERVICES_VLM_PROXY_JSON_EXTRACT_H_

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "nlohmann/json.hpp"

namespace sitenav::vlm {

// Names of the repairs ExtractJsonObject may apply; stable, so they can label metrics and traces.
inline constexpr std::string_view kFixThinkBlock = "think_block";          // <think>...</think> removed
inline constexpr std::string_view kFixUnclosedThink = "unclosed_think";    // <think> never closed
inline constexpr std::string_view kFixCodeFence = "code_fence";            // ```json ... ``` removed
inline constexpr std::string_view kFixSurroundingText = "surrounding_text";  // prose before/after
inline constexpr std::string_view kFixSingleQuotes = "single_quotes";      // 'key' / 'value'
inline constexpr std::string_view kFixUnquotedKeys = "unquoted_keys";      // {action: ...}
inline constexpr std::string_view kFixTrailingCommas = "trailing_commas";  // [1, 2,]
inline constexpr std::string_view kFixPythonLiterals = "python_literals";  // True / False / None
inline constexpr std::string_view kFixStringEscapes = "string_escapes";    // raw newlines, \' in "..."
inline constexpr std::string_view kFixTruncated = "truncated";             // closed what was left open

// The object found in a reply.
struct ExtractedJson {
  // The parsed object (always an object).
  nlohmann::json value;
  // Repairs applied, in the order of the kFix* list above, each at most once; empty for a clean reply.
  std::vector<std::string> fixes;
  // The reply ended inside the object (max_tokens): open strings and containers were closed and a
  // member cut before its value was dropped. The answer may lack what the model meant to write last.
  bool truncated = false;
};

// The JSON object in a model's `reply`. When the reply holds several complete objects, the last one
// wins (reasoning printed outside <think> tends to quote the format before the answer). Returns
// INVALID_ARGUMENT saying why when the reply is empty, holds no object, or its object is malformed
// beyond the repairs above.
absl::StatusOr<ExtractedJson> ExtractJsonObject(std::string_view reply);

// Checks `value` against `schema`, a strict subset of JSON Schema: type (object, array, string, number,
// integer, boolean, null, or a list of them), properties, required, additionalProperties (bool or
// schema), items, minItems, maxItems, enum, minimum, maximum, minLength, maxLength; description, title,
// default, examples and $schema are ignored. INVALID_ARGUMENT lists every violation (up to 10; members
// in key order) by JSON path, e.g. "actions[2]: 'fly_up' is not one of move_forward, turn_left,
// turn_right, stop", so the message can go back to the model in a repair re-ask. A schema using any
// other keyword is an INTERNAL error: templates must not silently rely on checks that are not made.
absl::Status ValidateSchema(const nlohmann::json& value, const nlohmann::json& schema);

}  // namespace sitenav::vlm

#endif  // SITENAV_SERVICES_VLM_PROXY_JSON_EXTRACT_H_
