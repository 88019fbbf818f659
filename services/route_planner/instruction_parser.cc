#include "services/route_planner/instruction_parser.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <set>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace sitenav::planner {
namespace {

constexpr double kCodeScore = 1.0;
constexpr double kComponentCodeScore = 0.95;
constexpr double kNameScore = 0.9;
constexpr double kSynonymScore = 0.9;
constexpr double kPartialLongNameWeight = 0.8;
constexpr double kKindScore = 0.6;
// A part whose best candidate scores below this is not resolved: its candidates are suggestions.
constexpr double kResolveScore = 0.5;
constexpr double kNumberAsNameScore = 0.5;
constexpr double kSpellingScore = 0.3;
constexpr size_t kMaxCandidates = 10;

// Words of several languages folded to one canonical English word, for long names and instructions.
const std::map<std::string, std::string>& Synonyms() {
  static const auto* synonyms = new std::map<std::string, std::string>{
      {"küche", "kitchen"},       {"kueche", "kitchen"},     {"cuisine", "kitchen"},  {"büro", "office"},
      {"buero", "office"},        {"bureau", "office"},      {"flur", "corridor"},    {"gang", "corridor"},
      {"hallway", "corridor"},    {"hallways", "corridor"},  {"corridors", "corridor"}, {"couloir", "corridor"},
      {"ost", "east"},            {"osten", "east"},         {"est", "east"},         {"westen", "west"},
      {"ouest", "west"},          {"nord", "north"},         {"norden", "north"},     {"süd", "south"},
      {"sued", "south"},          {"sud", "south"},          {"treppenhaus", "staircase"}, {"treppe", "staircase"},
      {"stair", "staircase"},     {"stairs", "staircase"},   {"stairwell", "staircase"}, {"stairway", "staircase"},
      {"staircases", "staircase"}, {"escalier", "staircase"}, {"lab", "laboratory"},  {"labor", "laboratory"},
      {"labs", "laboratory"},     {"laboratories", "laboratory"}, {"toilet", "toilets"}, {"wc", "toilets"},
      {"restroom", "toilets"},    {"restrooms", "toilets"},  {"bathroom", "toilets"}, {"rooms", "room"},
      {"raum", "room"},           {"zimmer", "room"},        {"salle", "room"},       {"classrooms", "classroom"},
      {"klassenzimmer", "classroom"}, {"halle", "hall"},     {"saal", "hall"},        {"mensa", "cafeteria"},
      {"canteen", "cafeteria"},   {"bibliothek", "library"}, {"foyer", "lobby"},      {"entrance", "lobby"},
  };
  return *synonyms;
}

// Canonical kind words -> the code letter of the spaces they mean.
const std::map<std::string, char>& KindWords() {
  static const auto* kinds = new std::map<std::string, char>{{"room", 'R'}, {"corridor", 'H'}, {"staircase", 'S'}};
  return *kinds;
}

const std::set<std::string>& StartCues() {
  static const auto* cues = new std::set<std::string>{"from", "leave", "leaving", "starting", "start", "begin",
                                                      "beginning", "departing"};
  return *cues;
}

const std::set<std::string>& TargetCues() {
  static const auto* cues = new std::set<std::string>{"to", "towards", "toward", "into", "inspect", "reach",
                                                      "visit", "check", "go", "navigate", "head", "goal", "target",
                                                      "until", "find", "enter"};
  return *cues;
}

// Words that carry no place: skipped when reporting what matched nothing.
const std::set<std::string>& StopWords() {
  static const auto* words = new std::set<std::string>{
      "the", "a", "an", "of", "on", "in", "at", "and", "then", "please", "walk", "move", "robot", "me",
      "you", "your", "my", "now", "up", "down", "there", "here", "is", "are", "it", "its", "that", "this",
      "with", "for", "by", "via", "through", "over", "next", "near", "go", "get", "take", "floor", "level",
      "storey", "story", "point", "place", "area", "space", "first", "second", "third", "fourth", "fifth",
      "ground", "upper", "lower", "inspection", "task", "run", "do", "some", "any", "one", "again"};
  return *words;
}

// Lower-case (ASCII; UTF-8 bytes kept) words, punctuation other than '-' and '.' inside numbers removed.
std::vector<std::string> Words(const std::string& text) {
  std::vector<std::string> words;
  std::string current;
  auto flush = [&] {
    while (!current.empty() && (current.back() == '.' || current.back() == '-')) current.pop_back();
    if (!current.empty()) words.push_back(current);
    current.clear();
  };
  for (unsigned char c : text) {
    if (c >= 0x80 || std::isalnum(c) || ((c == '-' || c == '.') && !current.empty())) {
      current.push_back(static_cast<char>(c < 0x80 ? std::tolower(c) : c));
    } else {
      flush();
    }
  }
  flush();
  return words;
}

std::string Canonical(const std::string& word) {
  auto it = Synonyms().find(word);
  return it == Synonyms().end() ? word : it->second;
}

bool IsCodeShaped(const std::string& word) {
  if (word.size() < 2 || !std::isalpha(static_cast<unsigned char>(word[0]))) return false;
  return std::all_of(word.begin() + 1, word.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); });
}

int OrdinalFloor(const std::string& word) {
  static const auto* ordinals = new std::map<std::string, int>{
      {"ground", 1}, {"first", 1}, {"1st", 1}, {"second", 2}, {"2nd", 2}, {"third", 3}, {"3rd", 3},
      {"fourth", 4}, {"4th", 4},   {"fifth", 5}, {"5th", 5},  {"sixth", 6}, {"6th", 6}};
  auto it = ordinals->find(word);
  return it == ordinals->end() ? 0 : it->second;
}

// How strong a match is: a code or a name (2), a kind or a partial name (1), a suggestion (0). Synonyms
// count as names, so "the east corridor on level 3" finds "Flur Ost" there although "Corridor East"
// matches word for word elsewhere.
int Strength(double score) { return score >= kSynonymScore ? 2 : score >= kResolveScore ? 1 : 0; }

size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

// One part of the instruction (the start's or the target's words).
struct Part {
  std::vector<std::string> words;
  bool present = false;
};

struct Candidate {
  const v1::SceneNode* node = nullptr;
  double score = 0.0;
  v1::PlaceMatchKind kind = v1::PLACE_MATCH_KIND_UNSPECIFIED;
  std::string matched;
};

struct PartResult {
  enum class State { kNone, kResolved, kAmbiguous, kUnknown } state = State::kNone;
  std::vector<Candidate> candidates;  // best first
  std::vector<std::string> unknown;
  std::string explanation;
};

class Matcher {
 public:
  explicit Matcher(const SceneRouteGraph& graph) : graph_(graph) {
    for (const v1::SceneNode& node : graph.proto().nodes()) {
      if (graph.FindNode(node.place().code()) != &node || node.place().code().empty()) continue;
      const char letter = node.place().code()[0];
      if (letter != 'R' && letter != 'H' && letter != 'S') continue;
      if (node.kind() == v1::SCENE_NODE_KIND_COMPONENT) continue;
      Space space;
      space.node = &node;
      for (const std::string& w : Words(node.place().long_name())) {
        space.long_raw.push_back(w);
        space.long_canonical.push_back(Canonical(w));
      }
      space.name = Words(node.place().name());
      spaces_.push_back(std::move(space));
    }
  }

  PartResult Match(const Part& part) const {
    PartResult result;
    if (!part.present || part.words.empty()) return result;
    // Floor phrases: "floor 2", "level 3", "storey 1", "2nd floor", "ground floor".
    int floor = 0;
    std::vector<char> used(part.words.size(), 0);
    for (size_t i = 0; i < part.words.size(); ++i) {
      const std::string& w = part.words[i];
      if (w != "floor" && w != "level" && w != "storey" && w != "story") continue;
      int number = 0;
      if (i + 1 < part.words.size() && absl::SimpleAtoi(part.words[i + 1], &number) && number >= 0) {
        floor = number;
        used[i] = used[i + 1] = 1;
      } else if (i > 0 && (number = OrdinalFloor(part.words[i - 1])) > 0) {
        floor = number;
        used[i] = used[i - 1] = 1;
      }
    }
    std::vector<std::string> raw, canonical;
    for (size_t i = 0; i < part.words.size(); ++i) {
      if (used[i]) continue;
      raw.push_back(part.words[i]);
      canonical.push_back(Canonical(part.words[i]));
    }

    std::map<const v1::SceneNode*, Candidate> best;
    std::set<std::string> matched_words;
    auto offer = [&best](const v1::SceneNode* node, double score, v1::PlaceMatchKind kind, const std::string& text) {
      Candidate& c = best[node];
      if (c.node == nullptr || score > c.score) c = {node, score, kind, text};
    };
    for (const std::string& word : raw) {
      if (!IsCodeShaped(word)) continue;
      const std::string code = absl::AsciiStrToUpper(word);
      matched_words.insert(word);
      if (const v1::SceneNode* node = graph_.FindNode(code)) {
        if (const v1::SceneNode* space = graph_.SpaceOfComponent(code)) {
          offer(space, kComponentCodeScore, v1::PLACE_MATCH_KIND_CODE, code);
        } else if (IsSpace(node)) {
          offer(node, kCodeScore, v1::PLACE_MATCH_KIND_CODE, code);
        }
        continue;
      }
      if (graph_.HasDoor(code)) {
        for (const std::string& s : graph_.SpacesOfDoor(code)) {
          offer(graph_.FindNode(s), kComponentCodeScore, v1::PLACE_MATCH_KIND_CODE, code);
        }
        continue;
      }
      // Not a code of this building: spaces whose Name is its number are suggestions, not a match.
      result.unknown.push_back(code);
      const std::string number = code.substr(1);
      for (const Space& space : spaces_) {
        if (space.name.size() == 1 && space.name[0] == number) {
          offer(space.node, kNumberAsNameScore * (space.node->place().code()[0] == code[0] ? 1.0 : 0.8),
                v1::PLACE_MATCH_KIND_NAME, code);
        }
      }
    }
    for (const Space& space : spaces_) {
      // Names: every word of the Name in the part ("room 230").
      if (!space.name.empty() && Contains(raw, space.name)) {
        offer(space.node, kNameScore, v1::PLACE_MATCH_KIND_NAME, absl::StrJoin(space.name, " "));
        matched_words.insert(space.name.begin(), space.name.end());
      }
      if (space.long_raw.empty()) continue;
      if (Contains(raw, space.long_raw)) {
        offer(space.node, 1.0, v1::PLACE_MATCH_KIND_LONG_NAME, space.node->place().long_name());
        matched_words.insert(space.long_raw.begin(), space.long_raw.end());
      } else if (Contains(canonical, space.long_canonical)) {
        offer(space.node, kSynonymScore, v1::PLACE_MATCH_KIND_LONG_NAME, space.node->place().long_name());
        for (size_t i = 0; i < raw.size(); ++i) {
          if (std::count(space.long_canonical.begin(), space.long_canonical.end(), canonical[i])) matched_words.insert(raw[i]);
        }
      } else {
        // Part of a longer name: the share of its words present.
        size_t present = 0;
        for (const std::string& w : space.long_canonical) present += std::count(canonical.begin(), canonical.end(), w) ? 1 : 0;
        if (present > 0 && !KindOnly(space.long_canonical, canonical)) {
          offer(space.node, kPartialLongNameWeight * present / space.long_canonical.size(), v1::PLACE_MATCH_KIND_LONG_NAME,
                space.node->place().long_name());
        }
      }
    }
    // Kinds: "the staircase", "a hallway", "the room".
    for (size_t i = 0; i < canonical.size(); ++i) {
      auto kind = KindWords().find(canonical[i]);
      if (kind == KindWords().end()) continue;
      matched_words.insert(raw[i]);
      for (const Space& space : spaces_) {
        if (space.node->place().code()[0] == kind->second) {
          offer(space.node, kKindScore, v1::PLACE_MATCH_KIND_KIND_AND_FLOOR, raw[i]);
        }
      }
    }
    // Words that matched nothing and carry meaning.
    std::vector<std::string> leftover;
    for (const std::string& word : raw) {
      if (matched_words.count(word) || StopWords().count(word) || StartCues().count(word) || TargetCues().count(word)) {
        continue;
      }
      if (IsCodeShaped(word)) continue;
      leftover.push_back(word);
    }

    std::vector<Candidate> all;
    for (auto& [node, c] : best) all.push_back(c);
    if (all.empty()) {
      // Spelling suggestions for the words left over.
      for (const std::string& word : leftover) {
        if (word.size() < 4) continue;
        for (const Space& space : spaces_) {
          for (const std::string& w : space.long_canonical) {
            if (EditDistance(word, w) <= (word.size() < 7 ? 1u : 2u)) {
              offer(space.node, kSpellingScore, v1::PLACE_MATCH_KIND_LONG_NAME, space.node->place().long_name());
            }
          }
        }
      }
      for (auto& [node, c] : best) all.push_back(c);
    }
    auto order = [](const Candidate& x, const Candidate& y) {
      if (x.score != y.score) return x.score > y.score;
      return x.node->place().code() < y.node->place().code();
    };
    std::sort(all.begin(), all.end(), order);

    // A floor phrase keeps the places on that floor (codes name their place whatever the floor).
    if (floor > 0 && !all.empty()) {
      std::vector<Candidate> on_floor, elsewhere;
      for (const Candidate& c : all) {
        const bool exact_code = c.kind == v1::PLACE_MATCH_KIND_CODE && c.score == kCodeScore;
        (exact_code || c.node->place().storey_index() + 1 == floor ? on_floor : elsewhere).push_back(c);
      }
      for (Candidate& c : on_floor) {
        if (c.kind == v1::PLACE_MATCH_KIND_KIND_AND_FLOOR) c.matched = absl::StrCat(c.matched, " on floor ", floor);
      }
      // Unknown when the best evidence lies on another floor ("the MEP room on floor 2" with the MEP room
      // on floor 3): the other floors' places are the candidates.
      if (on_floor.empty() || on_floor.front().score < kResolveScore ||
          Strength(on_floor.front().score) < Strength(all.front().score)) {
        result.state = PartResult::State::kUnknown;
        result.unknown.push_back(absl::StrJoin(part.words, " "));
        result.candidates = elsewhere;
        result.candidates.insert(result.candidates.begin(), on_floor.begin(), on_floor.end());
        std::sort(result.candidates.begin(), result.candidates.end(), order);
        Truncate(result.candidates);
        result.explanation = absl::StrCat("nothing matches '", absl::StrJoin(part.words, " "), "' on floor ", floor,
                                          result.candidates.empty() ? "" : " (see the candidates on other floors)");
        return result;
      }
      all = on_floor;
    }
    result.candidates = all;
    Truncate(result.candidates);
    // A code-like mention that is no code here is unknown even when a space carries its number as Name.
    if (all.empty() || all.front().score < kResolveScore ||
        (!result.unknown.empty() && all.front().score <= kNumberAsNameScore)) {
      result.state = PartResult::State::kUnknown;
      if (result.unknown.empty()) result.unknown.push_back(leftover.empty() ? absl::StrJoin(part.words, " ") : absl::StrJoin(leftover, " "));
      result.explanation = absl::StrCat("'", absl::StrJoin(result.unknown, "', '"), "' matches no place of the building",
                                        result.candidates.empty() ? "" : " (see the candidates)");
      return result;
    }
    size_t tied = 1;
    while (tied < all.size() && all[tied].score == all[0].score) ++tied;
    if (tied > 1) {
      result.state = PartResult::State::kAmbiguous;
      std::vector<std::string> codes;
      for (size_t i = 0; i < tied && i < kMaxCandidates; ++i) codes.push_back(all[i].node->place().code());
      result.explanation = absl::StrCat("'", all[0].matched, "' may mean ", tied, " places: ", absl::StrJoin(codes, ", "),
                                        tied > kMaxCandidates ? ", ..." : "");
      return result;
    }
    result.state = PartResult::State::kResolved;
    return result;
  }

 private:
  struct Space {
    const v1::SceneNode* node = nullptr;
    std::vector<std::string> long_raw, long_canonical, name;
  };

  static bool IsSpace(const v1::SceneNode* node) {
    const char letter = node->place().code()[0];
    return node->kind() != v1::SCENE_NODE_KIND_COMPONENT && (letter == 'R' || letter == 'H' || letter == 'S');
  }
  // Every word of `needle` occurs in `words`.
  static bool Contains(const std::vector<std::string>& words, const std::vector<std::string>& needle) {
    for (const std::string& w : needle) {
      if (std::find(words.begin(), words.end(), w) == words.end()) return false;
    }
    return true;
  }
  // The only words shared with the long name are kind words ("room" of "MEP Room"): the kind match
  // covers them.
  static bool KindOnly(const std::vector<std::string>& long_name, const std::vector<std::string>& words) {
    for (const std::string& w : long_name) {
      if (std::count(words.begin(), words.end(), w) && KindWords().count(w) == 0) return false;
    }
    return true;
  }
  static void Truncate(std::vector<Candidate>& c) {
    if (c.size() > kMaxCandidates) c.resize(kMaxCandidates);
  }

  const SceneRouteGraph& graph_;
  std::vector<Space> spaces_;
};

void ToProto(const Candidate& c, v1::PlaceMatch* out) {
  *out->mutable_place() = c.node->place();
  out->set_matched_text(c.matched);
  out->set_match_kind(c.kind);
  out->set_score(c.score);
}

}  // namespace

v1::ParseInstructionResponse ParseInstruction(const SceneRouteGraph& graph, const std::string& instruction,
                                              const std::string& default_start_code) {
  // Split into the start part and the target part at the cue words; text before any cue is the target.
  const std::vector<std::string> words = Words(instruction);
  Part start, target;
  Part* current = &target;
  for (size_t i = 0; i < words.size(); ++i) {
    const std::string& w = words[i];
    if (StartCues().count(w)) {
      current = &start;
      start.present = true;
      continue;
    }
    if (TargetCues().count(w)) {
      // "start at" / "starting at" are start cues; "at" alone is not a cue.
      current = &target;
      target.present = true;
      continue;
    }
    current->words.push_back(w);
    current->present = true;
  }

  const Matcher matcher(graph);
  const PartResult target_result = matcher.Match(target);
  const PartResult start_result = matcher.Match(start);

  v1::ParseInstructionResponse response;
  for (const Candidate& c : target_result.candidates) ToProto(c, response.add_target_candidates());
  for (const Candidate& c : start_result.candidates) ToProto(c, response.add_start_candidates());
  for (const std::string& u : target_result.unknown) response.add_unknown_mentions(u);
  for (const std::string& u : start_result.unknown) response.add_unknown_mentions(u);

  using State = PartResult::State;
  std::vector<std::string> notes;
  if (target_result.state == State::kNone) {
    response.set_outcome(v1::PARSE_OUTCOME_NO_TARGET);
    response.set_message("the instruction names no target place");
    return response;
  }
  if (target_result.state == State::kResolved) ToProto(target_result.candidates.front(), response.mutable_target());
  if (start_result.state == State::kResolved) ToProto(start_result.candidates.front(), response.mutable_start());
  if (target_result.state != State::kResolved) notes.push_back("target: " + target_result.explanation);
  if (start_result.state != State::kResolved && start_result.state != State::kNone) {
    notes.push_back("start: " + start_result.explanation);
  }
  const bool unknown = target_result.state == State::kUnknown || start_result.state == State::kUnknown;
  const bool ambiguous = target_result.state == State::kAmbiguous || start_result.state == State::kAmbiguous;
  if (unknown || ambiguous) {
    response.set_outcome(unknown ? v1::PARSE_OUTCOME_UNKNOWN_PLACE : v1::PARSE_OUTCOME_AMBIGUOUS);
    response.set_message(absl::StrJoin(notes, "; "));
    return response;
  }
  if (start_result.state == State::kNone) {
    const v1::SceneNode* node = default_start_code.empty() ? nullptr : graph.FindNode(default_start_code);
    if (node == nullptr) {
      response.set_outcome(v1::PARSE_OUTCOME_NO_START);
      response.set_message("the instruction names no start place and no default start was given");
      return response;
    }
    Candidate c{node, kCodeScore, v1::PLACE_MATCH_KIND_CODE, default_start_code};
    ToProto(c, response.mutable_start());
    ToProto(c, response.add_start_candidates());
  }
  response.set_outcome(v1::PARSE_OUTCOME_RESOLVED);
  response.set_message(absl::StrCat("from ", response.start().place().code(), " to ", response.target().place().code()));
  return response;
}

}  // namespace sitenav::planner
