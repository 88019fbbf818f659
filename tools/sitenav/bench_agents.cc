#include "tools/sitenav/bench_agents.h"

#include <cctype>
#include <string>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace sitenav::cli {
namespace {

absl::Status ItemError(absl::string_view item, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat("--agents: '", item, "': ", what));
}

absl::StatusOr<v1::AgentKind> ParseKind(absl::string_view item, absl::string_view name) {
  std::string upper = "AGENT_KIND_";
  for (char c : name) upper += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  v1::AgentKind kind = v1::AGENT_KIND_UNSPECIFIED;
  if (!v1::AgentKind_Parse(upper, &kind) || kind == v1::AGENT_KIND_UNSPECIFIED) {
    return ItemError(item, absl::StrCat("'", name, "' is not expert, vlm, frontier or value_map"));
  }
  return kind;
}

// One item: KIND or NAME:KIND, then key=value detector settings.
absl::StatusOr<v1::AgentSpec> ParseItem(absl::string_view item) {
  std::vector<absl::string_view> names;
  std::vector<absl::string_view> settings;
  for (absl::string_view part : absl::StrSplit(item, ':')) {
    if (part.find('=') != absl::string_view::npos) {
      settings.push_back(part);
    } else if (!settings.empty()) {
      return ItemError(item, absl::StrCat("'", part, "' after the detector settings (expected NAME:KIND[:miss=R][:fp=R])"));
    } else {
      names.push_back(part);
    }
  }
  if (names.empty() || names.size() > 2 || names.back().empty() || (names.size() == 2 && names[0].empty())) {
    return ItemError(item, "expected KIND or NAME:KIND, then optionally :miss=R and :fp=R");
  }
  absl::StatusOr<v1::AgentKind> kind = ParseKind(item, names.back());
  if (!kind.ok()) return kind.status();
  v1::AgentSpec agent;
  agent.set_kind(*kind);
  agent.set_name(std::string(names.front()));
  bool seen_miss = false, seen_fp = false;
  for (absl::string_view setting : settings) {
    const std::pair<absl::string_view, absl::string_view> kv = absl::StrSplit(setting, absl::MaxSplits('=', 1));
    bool* seen = kv.first == "miss" ? &seen_miss : kv.first == "fp" ? &seen_fp : nullptr;
    if (seen == nullptr) return ItemError(item, absl::StrCat("unknown setting '", kv.first, "' (miss or fp)"));
    if (*seen) return ItemError(item, absl::StrCat("'", kv.first, "' given twice"));
    *seen = true;
    double rate = 0;
    if (!absl::SimpleAtod(kv.second, &rate) || !(rate >= 0.0 && rate <= 1.0)) {
      return ItemError(item, absl::StrCat(kv.first, "='", kv.second, "' is not a probability in [0, 1]"));
    }
    v1::DetectorConfig& detector = *agent.mutable_detector();
    detector.set_kind(v1::DETECTOR_KIND_SIMULATED);
    if (kv.first == "miss") {
      detector.mutable_rates()->set_miss_rate(rate);
    } else {
      detector.mutable_rates()->set_false_positive_rate(rate);
    }
  }
  if (!settings.empty() && *kind != v1::AGENT_KIND_FRONTIER && *kind != v1::AGENT_KIND_VALUE_MAP) {
    return ItemError(item, "miss and fp are the simulated detector's rates, for frontier and value_map only");
  }
  return agent;
}

}  // namespace

absl::StatusOr<std::vector<v1::AgentSpec>> ParseBenchAgents(absl::string_view text) {
  std::vector<v1::AgentSpec> agents;
  for (absl::string_view item : absl::StrSplit(text, ',', absl::SkipEmpty())) {
    absl::StatusOr<v1::AgentSpec> agent = ParseItem(item);
    if (!agent.ok()) return agent.status();
    agents.push_back(*std::move(agent));
  }
  if (agents.empty()) return absl::InvalidArgumentError("--agents: at least one agent");
  return agents;
}

}  // namespace sitenav::cli
