#include "services/vlm_proxy/prompts.h"

#include <regex>
#include <system_error>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/file.h"
#include "common/sha256.h"
#include "common/status.h"
#include "services/vlm_proxy/json_extract.h"

namespace sitenav::vlm {

using nlohmann::json;

struct PromptTemplate::Node {
  enum class Kind { kText, kVariable, kSection, kInverted };
  Kind kind = Kind::kText;
  // Text for kText, the name otherwise.
  std::string value;
  // 1-based line of the tag in the file, for error messages.
  int line = 0;
  std::vector<Node> children;
};

namespace {

using Node = PromptTemplate::Node;

constexpr absl::string_view kUserSeparator = "--- user ---";
constexpr absl::string_view kComponentsPrefix = "components:";
// Templates and schemas are a few KiB; anything near this is not a prompt.
constexpr uint64_t kMaxFileBytes = 1 << 20;

// A tag or a run of text, before sections are nested.
struct Token {
  char sigil = 0;  // 0 text, 'v' variable, '#', '^', '/', '!'
  std::string value;
  int line = 0;
};

bool IsBlank(absl::string_view s) {
  return std::all_of(s.begin(), s.end(), [](char c) { return c == ' ' || c == '\t' || c == '\r'; });
}

absl::Status ParseError(absl::string_view id, int line, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat("template ", id, " line ", line, ": ", what));
}

// Splits `text` into text and tags. Section and comment tags alone on their line swallow the line
// (Mustache's "standalone" rule), so that loops do not leave blank lines behind.
absl::StatusOr<std::vector<Token>> Tokenize(absl::string_view id, absl::string_view text, int first_line,
                                            std::vector<std::string>* components) {
  std::vector<Token> tokens;
  std::string pending;
  int line = first_line;
  int pending_line = line;
  size_t pos = 0;
  auto flush = [&] {
    if (!pending.empty()) tokens.push_back({0, std::move(pending), pending_line});
    pending.clear();
  };
  while (pos < text.size()) {
    size_t open = text.find("{{", pos);
    absl::string_view before = text.substr(pos, open == absl::string_view::npos ? absl::string_view::npos : open - pos);
    if (pending.empty()) pending_line = line;
    pending.append(before.data(), before.size());
    line += static_cast<int>(std::count(before.begin(), before.end(), '\n'));
    if (open == absl::string_view::npos) break;
    size_t close = text.find("}}", open + 2);
    if (close == absl::string_view::npos) return ParseError(id, line, "'{{' without '}}'");
    absl::string_view inner = absl::StripAsciiWhitespace(text.substr(open + 2, close - open - 2));
    if (inner.empty()) return ParseError(id, line, "empty tag '{{}}'");
    Token token;
    token.line = line;
    if (absl::string_view("#^/!").find(inner[0]) != absl::string_view::npos) {
      token.sigil = inner[0];
      token.value = std::string(absl::StripAsciiWhitespace(inner.substr(1)));
    } else {
      token.sigil = 'v';
      token.value = std::string(inner);
    }
    if (token.sigil != '!' && token.value.empty()) return ParseError(id, line, "tag without a name");
    if (token.sigil == '!' && absl::StartsWith(token.value, kComponentsPrefix)) {
      for (absl::string_view c : absl::StrSplit(token.value.substr(kComponentsPrefix.size()), ',', absl::SkipWhitespace())) {
        components->push_back(std::string(absl::StripAsciiWhitespace(c)));
      }
    }
    line += static_cast<int>(std::count(inner.begin(), inner.end(), '\n'));
    pos = close + 2;
    if (token.sigil != 'v') {
      size_t line_start = open == 0 ? absl::string_view::npos : text.rfind('\n', open - 1);
      line_start = line_start == absl::string_view::npos ? 0 : line_start + 1;
      size_t line_end = text.find('\n', pos);
      absl::string_view rest = text.substr(pos, line_end == absl::string_view::npos ? absl::string_view::npos : line_end - pos);
      if (IsBlank(text.substr(line_start, open - line_start)) && IsBlank(rest)) {
        pending.resize(pending.size() - (open - line_start));
        pos = line_end == absl::string_view::npos ? text.size() : line_end + 1;
        if (line_end != absl::string_view::npos) ++line;
      }
    }
    flush();
    if (token.sigil != '!') tokens.push_back(std::move(token));
  }
  flush();
  return tokens;
}

// Nests tokens[*next...] until the closing tag of `open` (or the end, when `open` is null).
absl::StatusOr<std::vector<Node>> Nest(absl::string_view id, const std::vector<Token>& tokens, size_t* next,
                                       const Token* open) {
  std::vector<Node> nodes;
  while (*next < tokens.size()) {
    const Token& token = tokens[(*next)++];
    switch (token.sigil) {
      case 0: nodes.push_back({Node::Kind::kText, token.value, token.line, {}}); break;
      case 'v': nodes.push_back({Node::Kind::kVariable, token.value, token.line, {}}); break;
      case '#':
      case '^': {
        Node section{token.sigil == '#' ? Node::Kind::kSection : Node::Kind::kInverted, token.value, token.line, {}};
        SITENAV_ASSIGN_OR_RETURN(section.children, Nest(id, tokens, next, &token));
        nodes.push_back(std::move(section));
        break;
      }
      case '/':
        if (open == nullptr) return ParseError(id, token.line, absl::StrCat("'{{/", token.value, "}}' closes nothing"));
        if (token.value != open->value) {
          return ParseError(id, token.line, absl::StrCat("'{{/", token.value, "}}' closes '{{", std::string(1, open->sigil),
                                                         open->value, "}}' of line ", open->line));
        }
        return nodes;
    }
  }
  if (open != nullptr) {
    return ParseError(id, open->line, absl::StrCat("'{{", std::string(1, open->sigil), open->value, "}}' is never closed"));
  }
  return nodes;
}

absl::StatusOr<std::shared_ptr<const std::vector<Node>>> ParsePart(absl::string_view id, absl::string_view text,
                                                                   int first_line, std::vector<std::string>* components) {
  SITENAV_ASSIGN_OR_RETURN(std::vector<Token> tokens, Tokenize(id, text, first_line, components));
  size_t next = 0;
  SITENAV_ASSIGN_OR_RETURN(std::vector<Node> nodes, Nest(id, tokens, &next, nullptr));
  return std::make_shared<const std::vector<Node>>(std::move(nodes));
}

class Renderer {
 public:
  Renderer(absl::string_view id, const json& context) : id_(id) { stack_.push_back(&context); }

  absl::Status Render(const std::vector<Node>& nodes, std::string* out) {
    for (const Node& node : nodes) {
      if (node.kind == Node::Kind::kText) {
        out->append(node.value);
        continue;
      }
      const json* value = Lookup(node.value);
      if (value == nullptr) return ParseError(id_, node.line, absl::StrCat("no value for '", node.value, "'"));
      if (node.kind == Node::Kind::kVariable) {
        if (value->is_string()) {
          out->append(value->get_ref<const std::string&>());
        } else if (value->is_number() || value->is_boolean()) {
          out->append(value->dump());
        } else {
          return ParseError(id_, node.line, absl::StrCat("'", node.value, "' is ", value->type_name(), ", not printable"));
        }
        continue;
      }
      bool truthy = !(value->is_null() || (value->is_boolean() && !value->get<bool>()) ||
                      (value->is_string() && value->get_ref<const std::string&>().empty()) ||
                      (value->is_array() && value->empty()));
      if (node.kind == Node::Kind::kInverted) {
        if (!truthy) SITENAV_RETURN_IF_ERROR(Render(node.children, out));
        continue;
      }
      if (!truthy) continue;
      if (value->is_array()) {
        for (const json& item : *value) SITENAV_RETURN_IF_ERROR(RenderWith(item, node.children, out));
      } else {
        SITENAV_RETURN_IF_ERROR(RenderWith(*value, node.children, out));
      }
    }
    return absl::OkStatus();
  }

 private:
  absl::Status RenderWith(const json& item, const std::vector<Node>& nodes, std::string* out) {
    stack_.push_back(&item);
    absl::Status status = Render(nodes, out);
    stack_.pop_back();
    return status;
  }

  // Mustache resolution: the first segment from the innermost object that has it, the rest inside it.
  const json* Lookup(const std::string& name) const {
    if (name == ".") return stack_.back();
    std::vector<std::string> parts = absl::StrSplit(name, '.');
    const json* found = nullptr;
    for (auto it = stack_.rbegin(); it != stack_.rend() && found == nullptr; ++it) {
      if ((*it)->is_object()) {
        auto member = (*it)->find(parts[0]);
        if (member != (*it)->end()) found = &*member;
      }
    }
    for (size_t i = 1; i < parts.size() && found != nullptr; ++i) {
      if (!found->is_object()) return nullptr;
      auto member = found->find(parts[i]);
      found = member == found->end() ? nullptr : &*member;
    }
    return found;
  }

  std::string id_;
  std::vector<const json*> stack_;
};

}  // namespace

absl::StatusOr<PromptTemplate> PromptTemplate::Parse(std::string id, std::string version, std::string_view file_text) {
  // Debian's Abseil has its own string_view; the internals use it.
  absl::string_view text(file_text.data(), file_text.size());
  PromptTemplate result;
  result.id_ = std::move(id);
  result.version_ = std::move(version);
  result.text_ = std::string(file_text);
  result.sha256_hex_ = Sha256Hex(file_text);
  // The separator must be a line of its own; its line number keeps user-part errors pointing at the file.
  absl::string_view system = text;
  absl::string_view user;
  int user_first_line = 1;
  size_t start = 0;
  int line = 1;
  while (start <= text.size()) {
    size_t end = text.find('\n', start);
    absl::string_view current = text.substr(start, end == absl::string_view::npos ? absl::string_view::npos : end - start);
    if (absl::StripAsciiWhitespace(current) == kUserSeparator) {
      system = text.substr(0, start);
      user = end == absl::string_view::npos ? absl::string_view() : text.substr(end + 1);
      user_first_line = line + 1;
      break;
    }
    if (end == absl::string_view::npos) break;
    start = end + 1;
    ++line;
  }
  SITENAV_ASSIGN_OR_RETURN(result.system_, ParsePart(result.id_, system, 1, &result.components_));
  SITENAV_ASSIGN_OR_RETURN(result.user_, ParsePart(result.id_, user, user_first_line, &result.components_));
  return result;
}

absl::StatusOr<RenderedPrompt> PromptTemplate::Render(const json& context) const {
  RenderedPrompt prompt{id_, version_, "", ""};
  Renderer renderer(id_, context);
  SITENAV_RETURN_IF_ERROR(renderer.Render(*system_, &prompt.system));
  SITENAV_RETURN_IF_ERROR(renderer.Render(*user_, &prompt.user));
  prompt.system = std::string(absl::StripTrailingAsciiWhitespace(prompt.system));
  prompt.user = std::string(absl::StripAsciiWhitespace(prompt.user));
  return prompt;
}

absl::StatusOr<PromptLibrary> PromptLibrary::Load(const std::filesystem::path& dir) {
  std::error_code error;
  if (!std::filesystem::is_directory(dir, error)) {
    return absl::NotFoundError(absl::StrCat("prompt folder ", dir.string(), " does not exist (see --prompt_dir)"));
  }
  // The highest version of each id wins.
  static const std::regex kTemplateName(R"(([a-z0-9_]+)\.v([0-9]+)\.txt)");
  std::map<std::string, std::pair<int, std::filesystem::path>> newest;
  for (const auto& entry : std::filesystem::directory_iterator(dir, error)) {
    std::string name = entry.path().filename().string();
    std::smatch match;
    if (!entry.is_regular_file() || !std::regex_match(name, match, kTemplateName)) continue;
    int version = 0;
    if (!absl::SimpleAtoi(match[2].str(), &version)) continue;
    auto [it, inserted] = newest.try_emplace(match[1].str(), version, entry.path());
    if (!inserted && version > it->second.first) it->second = {version, entry.path()};
  }
  if (error) return absl::InternalError(absl::StrCat("listing ", dir.string(), ": ", error.message()));

  PromptLibrary library;
  library.dir_ = dir;
  for (const auto& [id, version_and_path] : newest) {
    const auto& [version, path] = version_and_path;
    SITENAV_ASSIGN_OR_RETURN(std::string text, ReadFile(path, kMaxFileBytes));
    SITENAV_ASSIGN_OR_RETURN(PromptTemplate tmpl, PromptTemplate::Parse(id, absl::StrCat(version), text));
    std::filesystem::path schema_path = dir / absl::StrCat(id, ".v", version, ".schema.json");
    if (std::filesystem::exists(schema_path, error)) {
      SITENAV_ASSIGN_OR_RETURN(std::string schema_text, ReadFile(schema_path, kMaxFileBytes));
      tmpl.output_schema_ = json::parse(schema_text, nullptr, /*allow_exceptions=*/false);
      if (tmpl.output_schema_.is_discarded() || !tmpl.output_schema_.is_object()) {
        return absl::InvalidArgumentError(absl::StrCat(schema_path.string(), ": not a JSON object"));
      }
      // Each schema carries "examples" of valid answers: checking them walks the whole schema, so a
      // keyword ValidateSchema does not support fails here at start-up, not on the first real reply.
      auto examples = tmpl.output_schema_.find("examples");
      if (examples == tmpl.output_schema_.end() || !examples->is_array() || examples->empty()) {
        return absl::InvalidArgumentError(absl::StrCat(schema_path.string(), ": needs a non-empty \"examples\" array"));
      }
      for (const json& example : *examples) {
        SITENAV_RETURN_IF_ERROR(Annotate(ValidateSchema(example, tmpl.output_schema_),
                                         absl::StrCat(schema_path.string(), ": example ", example.dump())));
      }
    }
    library.templates_.emplace(id, std::move(tmpl));
  }
  return library;
}

absl::StatusOr<const PromptTemplate*> PromptLibrary::Get(std::string_view id) const {
  auto it = templates_.find(id);
  if (it == templates_.end()) {
    return absl::NotFoundError(absl::StrCat("no prompt template '", std::string(id), "' in ", dir_.string()));
  }
  return &it->second;
}

std::filesystem::path DefaultPromptDir() { return SITENAV_VLM_PROMPT_DIR; }

}  // namespace sitenav::vlm
