#include "services/route_planner/text_metrics.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <unordered_map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace sitenav::planner {
namespace {

constexpr int kMaxOrder = 4;

// n-gram -> count for n = 1..4; an n-gram is its tokens joined by a separator no token contains.
using NgramCounts = std::unordered_map<std::string, int>;

NgramCounts Ngrams(const std::vector<std::string>& tokens) {
  NgramCounts counts;
  for (int n = 1; n <= kMaxOrder; ++n) {
    for (size_t i = 0; i + n <= tokens.size(); ++i) {
      std::string key = absl::StrCat(n, "\x1f", absl::StrJoin(tokens.begin() + i, tokens.begin() + i + n, "\x1f"));
      ++counts[key];
    }
  }
  return counts;
}

int OrderOf(const std::string& key) { return key[0] - '0'; }

// Sufficient statistics of one segment (sacrebleu BLEU._compute_segment_statistics).
struct BleuStats {
  uint64_t hyp_len = 0;
  uint64_t ref_len = 0;
  uint64_t correct[kMaxOrder] = {0, 0, 0, 0};
  uint64_t total[kMaxOrder] = {0, 0, 0, 0};
  void Add(const BleuStats& o) {
    hyp_len += o.hyp_len;
    ref_len += o.ref_len;
    for (int n = 0; n < kMaxOrder; ++n) {
      correct[n] += o.correct[n];
      total[n] += o.total[n];
    }
  }
};

BleuStats SegmentStats(const std::string& hypothesis, const std::vector<std::string>& references, bool lowercase) {
  BleuStats stats;
  const std::vector<std::string> hyp = Tokenize(hypothesis, lowercase);
  stats.hyp_len = hyp.size();
  NgramCounts max_ref;
  int64_t closest_diff = -1, closest_len = -1;
  for (const std::string& reference : references) {
    const std::vector<std::string> ref = Tokenize(reference, lowercase);
    for (const auto& [ngram, count] : Ngrams(ref)) max_ref[ngram] = std::max(max_ref[ngram], count);
    // The closest reference length; the shorter one on a tie.
    const int64_t len = static_cast<int64_t>(ref.size());
    const int64_t diff = std::abs(static_cast<int64_t>(hyp.size()) - len);
    if (closest_diff == -1 || diff < closest_diff) {
      closest_diff = diff;
      closest_len = len;
    } else if (diff == closest_diff && len < closest_len) {
      closest_len = len;
    }
  }
  stats.ref_len = static_cast<uint64_t>(std::max<int64_t>(0, closest_len));
  for (const auto& [ngram, count] : Ngrams(hyp)) {
    const int n = OrderOf(ngram) - 1;
    stats.total[n] += count;
    auto ref = max_ref.find(ngram);
    if (ref != max_ref.end()) stats.correct[n] += std::min(count, ref->second);
  }
  return stats;
}

// sacrebleu BLEU.compute_bleu with smooth_method="exp".
BleuScore Score(const BleuStats& s, bool effective_order) {
  BleuScore out;
  out.precisions.assign(kMaxOrder, 0.0);
  out.hypothesis_length = s.hyp_len;
  out.reference_length = s.ref_len;
  out.brevity_penalty = 1.0;
  if (s.hyp_len < s.ref_len) {
    out.brevity_penalty = s.hyp_len > 0 ? std::exp(1.0 - static_cast<double>(s.ref_len) / s.hyp_len) : 0.0;
  }
  bool any = false;
  for (int n = 0; n < kMaxOrder; ++n) any |= s.correct[n] > 0;
  if (!any) return out;
  double smooth = 1.0;
  int order = kMaxOrder;
  for (int n = 0; n < kMaxOrder; ++n) {
    if (s.total[n] == 0) break;
    if (effective_order) order = n + 1;
    if (s.correct[n] == 0) {
      smooth *= 2;
      out.precisions[n] = 100.0 / (smooth * s.total[n]);
    } else {
      out.precisions[n] = 100.0 * s.correct[n] / s.total[n];
    }
  }
  // sacrebleu's my_log: log(0) is floored to -9999999999.
  double sum = 0.0;
  for (int n = 0; n < order; ++n) sum += out.precisions[n] == 0.0 ? -9999999999.0 : std::log(out.precisions[n]);
  out.score = out.brevity_penalty * std::exp(sum / order);
  return out;
}

double F1(double overlap, size_t hyp, size_t ref) {
  if (overlap <= 0) return 0.0;
  const double p = overlap / hyp, r = overlap / ref;
  return 2 * p * r / (p + r);
}

size_t Lcs(const std::vector<std::string>& a, const std::vector<std::string>& b) {
  std::vector<size_t> row(b.size() + 1, 0);
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = 0;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t above = row[j];
      row[j] = a[i - 1] == b[j - 1] ? diagonal + 1 : std::max(row[j], row[j - 1]);
      diagonal = above;
    }
  }
  return row[b.size()];
}

}  // namespace

std::vector<std::string> Tokenize(const std::string& text, bool lowercase) {
  std::vector<std::string> tokens;
  std::string current;
  for (char c : text) {
    if (std::isspace(static_cast<unsigned char>(c))) {
      if (!current.empty()) tokens.push_back(std::move(current));
      current.clear();
    } else {
      current.push_back(lowercase ? static_cast<char>(std::tolower(static_cast<unsigned char>(c))) : c);
    }
  }
  if (!current.empty()) tokens.push_back(std::move(current));
  return tokens;
}

BleuScore CorpusBleu(const std::vector<TextPair>& pairs, bool lowercase) {
  BleuStats total;
  for (const TextPair& pair : pairs) total.Add(SegmentStats(pair.hypothesis, pair.references, lowercase));
  return Score(total, /*effective_order=*/false);
}

BleuScore SentenceBleu(const std::string& hypothesis, const std::vector<std::string>& references, bool lowercase) {
  return Score(SegmentStats(hypothesis, references, lowercase), /*effective_order=*/true);
}

double RougeLF1(const std::string& hypothesis, const std::vector<std::string>& references, bool lowercase) {
  const std::vector<std::string> hyp = Tokenize(hypothesis, lowercase);
  double best = 0.0;
  for (const std::string& reference : references) {
    const std::vector<std::string> ref = Tokenize(reference, lowercase);
    best = std::max(best, F1(static_cast<double>(Lcs(hyp, ref)), hyp.size(), ref.size()));
  }
  return best;
}

double TokenF1(const std::string& hypothesis, const std::vector<std::string>& references, bool lowercase) {
  const std::vector<std::string> hyp = Tokenize(hypothesis, lowercase);
  std::unordered_map<std::string, int> hyp_counts;
  for (const std::string& t : hyp) ++hyp_counts[t];
  double best = 0.0;
  for (const std::string& reference : references) {
    const std::vector<std::string> ref = Tokenize(reference, lowercase);
    if (hyp.empty() && ref.empty()) return 1.0;
    std::unordered_map<std::string, int> ref_counts;
    for (const std::string& t : ref) ++ref_counts[t];
    int common = 0;
    for (const auto& [token, count] : hyp_counts) {
      auto it = ref_counts.find(token);
      if (it != ref_counts.end()) common += std::min(count, it->second);
    }
    best = std::max(best, F1(common, hyp.size(), ref.size()));
  }
  return best;
}

absl::StatusOr<TextEvaluation> EvaluateTexts(const std::vector<TextPair>& pairs, bool lowercase) {
  if (pairs.empty()) return absl::InvalidArgumentError("pairs: at least one is required");
  for (size_t i = 0; i < pairs.size(); ++i) {
    if (pairs[i].references.empty()) {
      return absl::InvalidArgumentError(absl::StrCat("pairs[", i, "].references: at least one is required"));
    }
  }
  TextEvaluation out;
  out.bleu = CorpusBleu(pairs, lowercase);
  for (const TextPair& pair : pairs) {
    PairScores scores;
    scores.bleu = SentenceBleu(pair.hypothesis, pair.references, lowercase).score;
    scores.rouge_l_f1 = RougeLF1(pair.hypothesis, pair.references, lowercase);
    scores.token_f1 = TokenF1(pair.hypothesis, pair.references, lowercase);
    out.rouge_l_f1 += scores.rouge_l_f1;
    out.token_f1 += scores.token_f1;
    out.per_pair.push_back(scores);
  }
  out.rouge_l_f1 /= pairs.size();
  out.token_f1 /= pairs.size();
  return out;
}

}  // namespace sitenav::planner
