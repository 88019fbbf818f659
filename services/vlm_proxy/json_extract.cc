#include "services/vlm_proxy/json_extract.h"

#include <algorithm>
#include <bitset>
#include <cmath>
#include <cstring>
#include <optional>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace sitenav::vlm {
namespace {

using nlohmann::json;

enum Fix {
  kThinkBlock,
  kUnclosedThink,
  kCodeFence,
  kSurroundingText,
  kSingleQuotes,
  kUnquotedKeys,
  kTrailingCommas,
  kPythonLiterals,
  kStringEscapes,
  kTruncated,
  kFixCount
};
constexpr std::string_view kFixNames[kFixCount] = {
    kFixThinkBlock,   kFixUnclosedThink, kFixCodeFence,      kFixSurroundingText, kFixSingleQuotes,
    kFixUnquotedKeys, kFixTrailingCommas, kFixPythonLiterals, kFixStringEscapes,   kFixTruncated};
using Fixes = std::bitset<kFixCount>;

constexpr std::string_view kThinkOpen = "<think>";
constexpr std::string_view kThinkClose = "</think>";

// Removes reasoning blocks. An unmatched </think> means the chat template opened the block in the prompt
// (DeepSeek-R1): everything before it is reasoning. An unclosed <think> loses only its tag, because some
// servers never close it and the answer follows inside.
std::string StripThinking(std::string_view reply, Fixes* fixes) {
  std::string text(reply);
  size_t close = text.find(kThinkClose);
  size_t open = text.find(kThinkOpen);
  if (close != std::string::npos && (open == std::string::npos || open > close)) {
    text.erase(0, close + kThinkClose.size());
    fixes->set(kThinkBlock);
  }
  while ((open = text.find(kThinkOpen)) != std::string::npos) {
    close = text.find(kThinkClose, open);
    if (close == std::string::npos) {
      text.erase(open, kThinkOpen.size());
      fixes->set(kUnclosedThink);
      break;
    }
    text.erase(open, close + kThinkClose.size() - open);
    fixes->set(kThinkBlock);
  }
  return text;
}

// Removes ``` fence markers and the language word glued to them (```json), wherever they are: a fence
// may open on the same line as the object.
std::string StripFences(std::string text, Fixes* fixes) {
  size_t at;
  while ((at = text.find("```")) != std::string::npos) {
    size_t end = at + 3;
    while (end < text.size() && (absl::ascii_isalnum(text[end]) || text[end] == '_' || text[end] == '-')) ++end;
    text.erase(at, end - at);
    fixes->set(kCodeFence);
  }
  return text;
}

bool IsJsonNumber(std::string_view s) {
  size_t i = 0;
  auto digits = [&] {
    size_t from = i;
    while (i < s.size() && absl::ascii_isdigit(s[i])) ++i;
    return i > from;
  };
  if (i < s.size() && s[i] == '-') ++i;
  if (i < s.size() && s[i] == '0') {
    ++i;
  } else if (!digits()) {
    return false;
  }
  if (i < s.size() && s[i] == '.') {
    ++i;
    if (!digits()) return false;
  }
  if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
    ++i;
    if (i < s.size() && (s[i] == '+' || s[i] == '-')) ++i;
    if (!digits()) return false;
  }
  return i == s.size();
}

// Drops a UTF-8 sequence cut short at the end of `s` (a reply truncated inside a character).
void TrimIncompleteUtf8(std::string* s) {
  size_t i = s->size();
  size_t back = 0;
  while (i > 0 && back < 4 && (static_cast<unsigned char>((*s)[i - 1]) & 0xC0) == 0x80) {
    --i;
    ++back;
  }
  if (i == 0) return;
  unsigned char lead = static_cast<unsigned char>((*s)[i - 1]);
  size_t need = lead >= 0xF0 ? 3 : lead >= 0xE0 ? 2 : lead >= 0xC0 ? 1 : 0;
  if (lead >= 0xC0 && back < need) s->resize(i - 1);
}

// A recursive-descent reader of one object that accepts the sloppy JSON models write and writes strict
// JSON to `out`. At the end of the text it closes whatever is open, dropping a member whose value had not
// started (or was a number or word that may have been cut: "0.8" of "0.85").
class ObjectRepairer {
 public:
  enum class End { kComplete, kTruncated, kError };

  ObjectRepairer(std::string_view text, size_t start) : text_(text), pos_(start) {}

  End Run() { return ParseObject(0); }

  const std::string& out() const { return out_; }
  size_t pos() const { return pos_; }
  const std::string& error() const { return error_; }
  const Fixes& fixes() const { return fixes_; }

 private:
  static constexpr int kMaxDepth = 64;

  bool Eof() const { return pos_ >= text_.size(); }
  void SkipSpace() {
    while (!Eof() && absl::ascii_isspace(text_[pos_])) ++pos_;
  }
  End Error(std::string message) {
    error_ = std::move(message);
    return End::kError;
  }
  End Truncate(char closer) {
    fixes_.set(kTruncated);
    out_ += closer;
    return End::kTruncated;
  }
  static bool IsWordChar(char c) {
    return absl::ascii_isalnum(c) || c == '_' || c == '-' || c == '+' || c == '.';
  }

  // Moves to the next member or element of a container closed by `closer`: past the comma (none before
  // the first) and returns nullopt, or returns how the container ended (closed, text ended, error).
  std::optional<End> NextItem(char closer, bool first, const char* item) {
    SkipSpace();
    if (!Eof() && !first && text_[pos_] == ',') {
      ++pos_;
      SkipSpace();
      if (!Eof() && text_[pos_] == closer) fixes_.set(kTrailingCommas);
    } else if (!Eof() && !first && text_[pos_] != closer) {
      return Error(absl::StrCat("expected ',' or '", std::string(1, closer), "' after ", item));
    }
    if (Eof()) return Truncate(closer);
    if (text_[pos_] != closer) return std::nullopt;
    ++pos_;
    out_ += closer;
    return End::kComplete;
  }

  End ParseObject(int depth) {
    if (depth > kMaxDepth) return Error("nests deeper than 64 levels");
    out_ += '{';
    ++pos_;
    for (bool first = true;; first = false) {
      if (std::optional<End> end = NextItem('}', first, "a member")) return *end;
      const size_t member_start = out_.size();
      if (!first) out_ += ',';
      End end;
      char c = text_[pos_];
      if (c == '"' || c == '\'') {
        end = ParseString();
      } else if (absl::ascii_isalpha(c) || c == '_') {
        end = ParseBareKey();
      } else {
        return Error(absl::StrCat("expected a key, found '", std::string(1, c), "'"));
      }
      if (end == End::kError) return end;
      SkipSpace();
      if (end == End::kTruncated || Eof()) {
        out_.resize(member_start);
        return Truncate('}');
      }
      if (text_[pos_] != ':') return Error("expected ':' after a key");
      ++pos_;
      out_ += ':';
      SkipSpace();
      const size_t value_start = out_.size();
      end = Eof() ? End::kTruncated : ParseValue(depth);
      if (end == End::kError) return end;
      if (end == End::kTruncated) {
        if (out_.size() == value_start) out_.resize(member_start);
        return Truncate('}');
      }
    }
  }

  End ParseArray(int depth) {
    if (depth > kMaxDepth) return Error("nests deeper than 64 levels");
    out_ += '[';
    ++pos_;
    for (bool first = true;; first = false) {
      if (std::optional<End> end = NextItem(']', first, "an array element")) return *end;
      const size_t element_start = out_.size();
      if (!first) out_ += ',';
      const size_t value_start = out_.size();
      End end = ParseValue(depth);
      if (end == End::kError) return end;
      if (end == End::kTruncated) {
        if (out_.size() == value_start) out_.resize(element_start);
        return Truncate(']');
      }
    }
  }

  End ParseValue(int depth) {
    switch (text_[pos_]) {
      case '{': return ParseObject(depth + 1);
      case '[': return ParseArray(depth + 1);
      case '"':
      case '\'': return ParseString();
      default: return ParseWord();
    }
  }

  // A number or a literal. Writes nothing when the text ends inside it.
  End ParseWord() {
    size_t from = pos_;
    while (!Eof() && IsWordChar(text_[pos_])) ++pos_;
    if (Eof()) return End::kTruncated;
    std::string_view word = text_.substr(from, pos_ - from);
    if (word.empty()) return Error(absl::StrCat("unexpected character '", std::string(1, text_[pos_]), "'"));
    if (word == "true" || word == "false" || word == "null") {
      out_ += word;
    } else if (word == "True" || word == "False" || word == "None") {
      out_ += word == "True" ? "true" : word == "False" ? "false" : "null";
      fixes_.set(kPythonLiterals);
    } else if (IsJsonNumber(word)) {
      out_ += word;
    } else {
      pos_ = from;
      return Error(absl::StrCat("'", std::string(word), "' is not a JSON value"));
    }
    return End::kComplete;
  }

  End ParseBareKey() {
    size_t from = pos_;
    while (!Eof() && (absl::ascii_isalnum(text_[pos_]) || text_[pos_] == '_')) ++pos_;
    if (Eof()) return End::kTruncated;
    fixes_.set(kUnquotedKeys);
    absl::StrAppend(&out_, "\"", std::string(text_.substr(from, pos_ - from)), "\"");
    return End::kComplete;
  }

  void AppendEscaped(unsigned char c) {
    switch (c) {
      case '"': out_ += "\\\""; return;
      case '\\': out_ += "\\\\"; return;
      case '\n': out_ += "\\n"; return;
      case '\r': out_ += "\\r"; return;
      case '\t': out_ += "\\t"; return;
      default: break;
    }
    if (c < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\u%04x", c);
      out_ += buf;
    } else {
      out_ += static_cast<char>(c);
    }
  }

  // A string in double or single quotes, rewritten in double quotes.
  End ParseString() {
    const char quote = text_[pos_++];
    if (quote == '\'') fixes_.set(kSingleQuotes);
    out_ += '"';
    while (!Eof()) {
      unsigned char c = static_cast<unsigned char>(text_[pos_]);
      if (c == quote) {
        ++pos_;
        out_ += '"';
        return End::kComplete;
      }
      if (c == '\\') {
        if (pos_ + 1 >= text_.size()) break;
        char next = text_[pos_ + 1];
        if (next == 'u') {
          if (pos_ + 6 > text_.size()) break;
          std::string_view hex = text_.substr(pos_ + 2, 4);
          if (!std::all_of(hex.begin(), hex.end(), [](char h) { return absl::ascii_isxdigit(h); })) {
            return Error("bad \\u escape in a string");
          }
          out_ += text_.substr(pos_, 6);
          pos_ += 6;
          continue;
        }
        if (std::strchr("\"\\/bfnrt", next) != nullptr) {
          out_ += '\\';
          out_ += next;
        } else {
          // \' is how Python escapes a quote; other unknown escapes keep their character.
          if (!(next == '\'' && quote == '\'')) fixes_.set(kStringEscapes);
          AppendEscaped(static_cast<unsigned char>(next));
        }
        pos_ += 2;
        continue;
      }
      if (c < 0x20) fixes_.set(kStringEscapes);
      AppendEscaped(c);
      ++pos_;
    }
    // The text ended inside the string (a partial escape is dropped).
    pos_ = text_.size();
    TrimIncompleteUtf8(&out_);
    out_ += '"';
    return End::kTruncated;
  }

  std::string_view text_;
  size_t pos_;
  std::string out_;
  std::string error_;
  Fixes fixes_;
};

std::string Excerpt(std::string_view text) {
  constexpr size_t kMax = 80;
  std::string flat(text.substr(0, kMax));
  std::replace(flat.begin(), flat.end(), '\n', ' ');
  return absl::StrCat("\"", flat, text.size() > kMax ? "...\"" : "\"");
}

bool HasText(std::string_view s) {
  return std::any_of(s.begin(), s.end(), [](char c) { return !absl::ascii_isspace(c); });
}

}  // namespace

absl::StatusOr<ExtractedJson> ExtractJsonObject(std::string_view reply) {
  if (!HasText(reply)) return absl::InvalidArgumentError("the reply is empty");
  Fixes fixes;
  std::string text = StripFences(StripThinking(reply, &fixes), &fixes);
  if (!HasText(text)) {
    return absl::InvalidArgumentError(
        "the reply holds only <think> reasoning, no answer (cut off at max_tokens while reasoning?)");
  }

  struct Candidate {
    size_t start = 0;
    size_t end = 0;
    std::string json;
    Fixes fixes;
    bool truncated = false;
  };
  std::optional<Candidate> chosen;
  std::optional<Candidate> cut_off;
  std::string last_error;
  for (size_t at = text.find('{'); at != std::string::npos; at = text.find('{', at)) {
    ObjectRepairer repairer(text, at);
    ObjectRepairer::End end = repairer.Run();
    if (end == ObjectRepairer::End::kError) {
      last_error = absl::StrCat("the object at character ", at, " ", repairer.error(), " (character ",
                                repairer.pos(), ")");
      // Members before the error parsed, so no object starts inside them.
      at = std::max(at + 1, repairer.pos());
      continue;
    }
    Candidate candidate{at, repairer.pos(), repairer.out(), repairer.fixes(), end == ObjectRepairer::End::kTruncated};
    if (candidate.truncated) {
      cut_off = std::move(candidate);
      break;
    }
    chosen = std::move(candidate);
    at = repairer.pos();
  }
  if (!chosen) chosen = std::move(cut_off);
  if (!chosen) {
    if (last_error.empty() && fixes.test(kUnclosedThink)) {
      return absl::InvalidArgumentError(
          "the reply is an unclosed <think> block without a JSON object (cut off at max_tokens while reasoning?)");
    }
    if (last_error.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("no JSON object in the reply (", reply.size(), " characters: ", Excerpt(text), ")"));
    }
    return absl::InvalidArgumentError(absl::StrCat("no usable JSON object in the reply: ", last_error));
  }

  ExtractedJson result;
  result.value = json::parse(chosen->json, nullptr, /*allow_exceptions=*/false);
  if (result.value.is_discarded()) {
    // What the repairer writes is JSON by construction, except for invalid UTF-8 from the model.
    return absl::InvalidArgumentError("the reply's JSON object is not valid UTF-8");
  }
  fixes |= chosen->fixes;
  if (HasText(std::string_view(text).substr(0, chosen->start)) ||
      HasText(std::string_view(text).substr(chosen->end))) {
    fixes.set(kSurroundingText);
  }
  for (int i = 0; i < kFixCount; ++i) {
    if (fixes.test(i)) result.fixes.emplace_back(kFixNames[i]);
  }
  result.truncated = chosen->truncated;
  return result;
}

// ---------------------------------------------------------------------------------------------------
// Schema validation
// ---------------------------------------------------------------------------------------------------

namespace {

constexpr size_t kMaxReportedErrors = 10;

std::string Describe(const json& v) {
  std::string text = v.is_string() ? absl::StrCat("'", v.get<std::string>(), "'")
                                   : v.dump(-1, ' ', false, json::error_handler_t::replace);
  if (text.size() > 60) text = absl::StrCat(text.substr(0, 57), "...");
  return text;
}

const char* KindName(const json& v) {
  switch (v.type()) {
    case json::value_t::object: return "object";
    case json::value_t::array: return "array";
    case json::value_t::string: return "string";
    case json::value_t::boolean: return "boolean";
    case json::value_t::null: return "null";
    default: return "number";
  }
}

bool HasType(const json& v, std::string_view type) {
  if (type == "object") return v.is_object();
  if (type == "array") return v.is_array();
  if (type == "string") return v.is_string();
  if (type == "boolean") return v.is_boolean();
  if (type == "null") return v.is_null();
  if (type == "number") return v.is_number();
  if (type == "integer") {
    if (v.is_number_integer()) return true;
    if (!v.is_number_float()) return false;
    double d = v.get<double>();
    return std::isfinite(d) && d == std::floor(d);
  }
  return false;
}

bool IsIdentifier(std::string_view key) {
  return !key.empty() && !absl::ascii_isdigit(key[0]) &&
         std::all_of(key.begin(), key.end(), [](char c) { return absl::ascii_isalnum(c) || c == '_'; });
}

size_t CodePoints(const std::string& s) {
  return std::count_if(s.begin(), s.end(), [](char c) { return (static_cast<unsigned char>(c) & 0xC0) != 0x80; });
}

class SchemaChecker {
 public:
  void Check(const json& v, const json& schema, const std::string& path) {
    if (!schema_error_.ok()) return;
    if (schema.is_boolean()) {
      if (!schema.get<bool>()) Report(path, "is not allowed");
      return;
    }
    if (!schema.is_object()) return SchemaError(path, "a schema must be an object or a boolean");
    for (const auto& [keyword, unused] : schema.items()) {
      static constexpr std::string_view kKnown[] = {
          "type",     "properties", "required",  "additionalProperties", "items",     "minItems",
          "maxItems", "enum",       "minimum",   "maximum",              "minLength", "maxLength",
          "description", "title",   "default",   "examples",             "$schema"};
      if (std::find(std::begin(kKnown), std::end(kKnown), keyword) == std::end(kKnown)) {
        return SchemaError(path, absl::StrCat("unsupported keyword '", keyword, "'"));
      }
    }
    if (!CheckType(v, schema, path)) return;
    if (auto it = schema.find("enum"); it != schema.end()) {
      if (!it->is_array()) return SchemaError(path, "'enum' must be an array");
      if (std::find(it->begin(), it->end(), v) == it->end()) {
        std::vector<std::string> allowed;
        for (const json& option : *it) allowed.push_back(option.is_string() ? option.get<std::string>() : option.dump());
        Report(path, absl::StrCat(Describe(v), " is not one of ", absl::StrJoin(allowed, ", ")));
      }
    }
    if (v.is_number()) CheckNumber(v, schema, path);
    if (v.is_string()) CheckLength(v.get<std::string>(), schema, path);
    if (v.is_array()) CheckArray(v, schema, path);
    if (v.is_object()) CheckObject(v, schema, path);
  }

  absl::Status Result() const {
    if (!schema_error_.ok()) return schema_error_;
    if (errors_.empty()) return absl::OkStatus();
    std::string message = absl::StrJoin(errors_, "; ");
    if (dropped_ > 0) absl::StrAppend(&message, "; and ", dropped_, " more");
    return absl::InvalidArgumentError(message);
  }

 private:
  static std::string Shown(const std::string& path) { return path.empty() ? "(root)" : path; }
  static std::string Member(const std::string& path, const std::string& key) {
    if (!IsIdentifier(key)) return absl::StrCat(path, "['", key, "']");
    return path.empty() ? key : absl::StrCat(path, ".", key);
  }

  void Report(const std::string& path, const std::string& what) {
    if (errors_.size() == kMaxReportedErrors) {
      ++dropped_;
      return;
    }
    errors_.push_back(absl::StrCat(Shown(path), ": ", what));
  }
  void SchemaError(const std::string& path, const std::string& what) {
    if (schema_error_.ok()) schema_error_ = absl::InternalError(absl::StrCat("schema at ", Shown(path), ": ", what));
  }

  // Size limits must be non-negative integers.
  std::optional<size_t> Limit(const json& schema, const char* keyword, const std::string& path) {
    auto it = schema.find(keyword);
    if (it == schema.end()) return std::nullopt;
    if (!it->is_number_unsigned()) {
      SchemaError(path, absl::StrCat("'", keyword, "' must be a non-negative integer"));
      return std::nullopt;
    }
    return it->get<size_t>();
  }

  bool CheckType(const json& v, const json& schema, const std::string& path) {
    auto it = schema.find("type");
    if (it == schema.end()) return true;
    std::vector<std::string> types;
    if (it->is_string()) {
      types.push_back(it->get<std::string>());
    } else if (it->is_array() && std::all_of(it->begin(), it->end(), [](const json& t) { return t.is_string(); })) {
      for (const json& t : *it) types.push_back(t.get<std::string>());
    } else {
      SchemaError(path, "'type' must be a string or a list of strings");
      return false;
    }
    for (const std::string& type : types) {
      static constexpr std::string_view kTypes[] = {"object", "array",   "string", "number",
                                                    "integer", "boolean", "null"};
      if (std::find(std::begin(kTypes), std::end(kTypes), type) == std::end(kTypes)) {
        SchemaError(path, absl::StrCat("unknown type '", type, "'"));
        return false;
      }
    }
    if (std::any_of(types.begin(), types.end(), [&](const std::string& t) { return HasType(v, t); })) return true;
    Report(path, absl::StrCat("expected ", absl::StrJoin(types, " or "), ", got ", KindName(v), " ", Describe(v)));
    return false;
  }

  void CheckNumber(const json& v, const json& schema, const std::string& path) {
    const double d = v.get<double>();
    for (const char* keyword : {"minimum", "maximum"}) {
      auto it = schema.find(keyword);
      if (it == schema.end()) continue;
      if (!it->is_number()) return SchemaError(path, absl::StrCat("'", keyword, "' must be a number"));
      bool is_min = std::strcmp(keyword, "minimum") == 0;
      double bound = it->get<double>();
      if (is_min ? d < bound : d > bound) {
        Report(path, absl::StrCat(v.dump(), " is ", is_min ? "below the minimum " : "above the maximum ",
                                  it->dump()));
      }
    }
  }

  void CheckLength(const std::string& s, const json& schema, const std::string& path) {
    size_t length = CodePoints(s);
    if (auto min = Limit(schema, "minLength", path); min && length < *min) {
      Report(path, absl::StrCat("is ", length, " characters long, shorter than the minimum ", *min));
    }
    if (auto max = Limit(schema, "maxLength", path); max && length > *max) {
      Report(path, absl::StrCat("is ", length, " characters long, longer than the maximum ", *max));
    }
  }

  void CheckArray(const json& v, const json& schema, const std::string& path) {
    if (auto min = Limit(schema, "minItems", path); min && v.size() < *min) {
      Report(path, absl::StrCat("has ", v.size(), " items, fewer than the minimum ", *min));
    }
    if (auto max = Limit(schema, "maxItems", path); max && v.size() > *max) {
      Report(path, absl::StrCat("has ", v.size(), " items, more than the maximum ", *max));
    }
    if (auto items = schema.find("items"); items != schema.end()) {
      for (size_t i = 0; i < v.size(); ++i) Check(v[i], *items, absl::StrCat(path, "[", i, "]"));
    }
  }

  void CheckObject(const json& v, const json& schema, const std::string& path) {
    if (auto required = schema.find("required"); required != schema.end()) {
      if (!required->is_array()) return SchemaError(path, "'required' must be a list of names");
      for (const json& name : *required) {
        if (!name.is_string()) return SchemaError(path, "'required' must be a list of names");
        if (!v.contains(name.get<std::string>())) {
          Report(path, absl::StrCat("missing required property '", name.get<std::string>(), "'"));
        }
      }
    }
    static const json kNoProperties = json::object();
    const json* properties = &kNoProperties;
    if (auto it = schema.find("properties"); it != schema.end()) {
      if (!it->is_object()) return SchemaError(path, "'properties' must be an object");
      properties = &*it;
    }
    auto additional = schema.find("additionalProperties");
    for (const auto& [key, member] : v.items()) {
      if (auto p = properties->find(key); p != properties->end()) {
        Check(member, *p, Member(path, key));
      } else if (additional != schema.end()) {
        if (additional->is_boolean() && !additional->get<bool>()) {
          Report(path, absl::StrCat("unexpected property '", key, "'"));
        } else {
          Check(member, *additional, Member(path, key));
        }
      }
    }
  }

  std::vector<std::string> errors_;
  size_t dropped_ = 0;
  absl::Status schema_error_;
};

}  // namespace

absl::Status ValidateSchema(const nlohmann::json& value, const nlohmann::json& schema) {
  SchemaChecker checker;
  checker.Check(value, schema, "");
  return checker.Result();
}

}  // namespace sitenav::vlm
