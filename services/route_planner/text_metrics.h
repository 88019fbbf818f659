// Text metrics of seed 000 (section 3.2, table 2: BLEU 64.24, ROUGE-L F1 0.795, Token F1 0.803) for
// generated route descriptions against human references.
//
//   std::vector<TextPair> pairs = {{"walk to the door", {"walk to the red door"}}};
//   SITENAV_ASSIGN_OR_RETURN(TextEvaluation e, EvaluateTexts(pairs, /*lowercase=*/false));
//   e.bleu.score ... e.rouge_l_f1 ... e.per_pair[0].token_f1 ...
//
// Tokens are whitespace-separated words (after optional lower-casing); nothing else is split off.
// - BLEU: corpus BLEU-4 exactly as sacrebleu 2.x computes it with tokenize="none" and its other defaults
//   (smooth_method="exp", no effective order at corpus level): clipped n-gram counts against the
//   per-n-gram maximum over the references, the closest reference length (the shorter on ties), brevity
//   penalty exp(1 - r/c) when c < r, and a score of 0 when no unigram matches. Sentence BLEU per pair is
//   sacrebleu's sentence_bleu (effective order on). sacrebleu's default tokenizer "13a" also splits
//   punctuation off words ("door." -> "door ."), so on text with punctuation the numbers equal
//   sacrebleu's only with tokenize="none" (or text tokenised beforehand); without punctuation they are
//   the same either way.
// - ROUGE-L F1: longest common subsequence of tokens, P = LCS / |hyp|, R = LCS / |ref|,
//   F1 = 2PR / (P + R); the best reference counts.
// - Token F1 (SQuAD-style, on these tokens): the multiset intersection of hypothesis and reference
//   tokens, same P / R / F1; the best reference counts; two empty texts score 1.
#ifndef SITENAV_SERVICES_ROUTE_PLANNER_TEXT_METRICS_H_
#define SITENAV_SERVICES_ROUTE_PLANNER_TEXT_METRICS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace sitenav::planner {

struct TextPair {
  std::string hypothesis;
  std::vector<std::string> references;  // at least one
};

struct BleuScore {
  double score = 0.0;                 // 0-100
  std::vector<double> precisions;     // n = 1..4, 0-100 (smoothed as sacrebleu reports them)
  double brevity_penalty = 0.0;
  uint64_t hypothesis_length = 0;
  uint64_t reference_length = 0;
};

struct PairScores {
  double bleu = 0.0;  // sentence BLEU, 0-100
  double rouge_l_f1 = 0.0;
  double token_f1 = 0.0;
};

struct TextEvaluation {
  BleuScore bleu;          // corpus BLEU
  double rouge_l_f1 = 0.0; // mean over pairs
  double token_f1 = 0.0;   // mean over pairs
  std::vector<PairScores> per_pair;
};

// Whitespace tokens of `text`, lower-cased (ASCII) when asked.
std::vector<std::string> Tokenize(const std::string& text, bool lowercase);

// Corpus BLEU-4 over the pairs (sacrebleu corpus_bleu, tokenize="none").
BleuScore CorpusBleu(const std::vector<TextPair>& pairs, bool lowercase);
// Sentence BLEU-4 (sacrebleu sentence_bleu, tokenize="none").
BleuScore SentenceBleu(const std::string& hypothesis, const std::vector<std::string>& references, bool lowercase);
double RougeLF1(const std::string& hypothesis, const std::vector<std::string>& references, bool lowercase);
double TokenF1(const std::string& hypothesis, const std::vector<std::string>& references, bool lowercase);

// All of them. INVALID_ARGUMENT naming the pair for an empty list or a pair without references.
absl::StatusOr<TextEvaluation> EvaluateTexts(const std::vector<TextPair>& pairs, bool lowercase);

}  // namespace sitenav::planner

#endif  // SITENAV_SERVICES_ROUTE_PLANNER_TEXT_METRICS_H_
