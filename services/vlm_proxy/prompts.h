// Prompt templates of the VLM tasks: versioned text files with a JSON output schema each, loaded from a
// folder at start-up, so that prompts change without a rebuild and every call records which version it used.
//
//   SITENAV_ASSIGN_OR_RETURN(PromptLibrary prompts, PromptLibrary::Load(DefaultPromptDir()));
//   SITENAV_ASSIGN_OR_RETURN(const PromptTemplate* tmpl, prompts.Get("decide_actions"));
//   SITENAV_ASSIGN_OR_RETURN(RenderedPrompt prompt, tmpl->Render({{"subtask", "Walk through D12."}}));
//
// Files. `<id>.v<N>.txt` is version N of template <id>; `<id>.v<N>.schema.json`, when present, is the JSON
// schema of the answer (the subset ValidateSchema checks). When a folder holds several versions of an id,
// the highest is loaded. A line `--- user ---` splits the file into the system prompt (before) and the user
// message text (after); without it the whole file is the system prompt.
//
// Syntax (a strict subset of Mustache; no HTML escaping, prompts are plain text):
//   {{name}}            the value of `name`: string, number or bool; `a.b` looks into objects; `.` is the
//                       current list item. A missing name or an object/array/null value is an error.
//   {{#name}}..{{/name}} rendered once per element when `name` is an array, once when it is true, a
//                       non-empty string, a number or an object (whose members then resolve inside),
//                       never when it is false, null, "" or [].
//   {{^name}}..{{/name}} rendered only when {{#name}} would not be.
//   {{! comment }}      dropped. `{{! components: a, b }}` names the template's components (seed 000's
//                       five for decide_actions), as listed by ListPromptTemplates.
// A section or comment tag alone on its line takes the whole line with it, so loops do not leave blank
// lines. Names resolve from the innermost section outwards.
//
// A loaded PromptLibrary is immutable and safe to share between threads.
#ifndef SITENAV_SERVICES_VLM_PROXY_PROMPTS_H_
#define SITENAV_SERVICES_VLM_PROXY_PROMPTS_H_

#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "nlohmann/json.hpp"

namespace sitenav::vlm {

// A template rendered for one call.
struct RenderedPrompt {
  std::string template_id;
  // "1" for <id>.v1.txt.
  std::string version;
  std::string system;
  // Empty when the template has no `--- user ---` part.
  std::string user;
};

class PromptTemplate {
 public:
  // Parses `text`; INVALID_ARGUMENT naming `id` and the line for unbalanced sections or unclosed tags.
  static absl::StatusOr<PromptTemplate> Parse(std::string id, std::string version, std::string_view text);

  // Renders with `context` (a JSON object); INVALID_ARGUMENT naming the template, line and name when a
  // value is missing or not printable. Thread-safe.
  absl::StatusOr<RenderedPrompt> Render(const nlohmann::json& context) const;

  const std::string& id() const { return id_; }
  const std::string& version() const { return version_; }
  // The file's text as loaded.
  const std::string& text() const { return text_; }
  // SHA-256 (hex) of text().
  const std::string& sha256_hex() const { return sha256_hex_; }
  // From the `{{! components: ... }}` comment; empty when there is none.
  const std::vector<std::string>& components() const { return components_; }
  // The answer's JSON schema; null when the template has none (e.g. the repair re-ask).
  const nlohmann::json& output_schema() const { return output_schema_; }

  struct Node;  // parsed form, defined in prompts.cc

 private:
  friend class PromptLibrary;
  PromptTemplate() = default;

  std::string id_;
  std::string version_;
  std::string text_;
  std::string sha256_hex_;
  std::vector<std::string> components_;
  nlohmann::json output_schema_;
  // Two parts: system and user. shared_ptr keeps PromptTemplate copyable; the nodes are never mutated.
  std::shared_ptr<const std::vector<Node>> system_;
  std::shared_ptr<const std::vector<Node>> user_;
};

class PromptLibrary {
 public:
  // Loads every `<id>.v<N>.txt` in `dir` (and its schema). A schema must carry a non-empty "examples"
  // array of valid answers; they are validated here. Errors name the file: NOT_FOUND for a missing folder,
  // INVALID_ARGUMENT for a template that does not parse, a schema that is not a JSON object or an example
  // that fails it, INTERNAL for a schema using a keyword ValidateSchema does not check.
  static absl::StatusOr<PromptLibrary> Load(const std::filesystem::path& dir);

  // The template `id`; NOT_FOUND naming the folder when it was not loaded.
  absl::StatusOr<const PromptTemplate*> Get(std::string_view id) const;

  // All templates, by id.
  const std::map<std::string, PromptTemplate, std::less<>>& templates() const { return templates_; }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
  std::map<std::string, PromptTemplate, std::less<>> templates_;
};

// The source tree's services/vlm_proxy/prompts (a compile definition). Services take --prompt_dir.
std::filesystem::path DefaultPromptDir();

}  // namespace sitenav::vlm

#endif  // SITENAV_SERVICES_VLM_PROXY_PROMPTS_H_
