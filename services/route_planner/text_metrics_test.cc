// Text metrics against hand-computed values and sacrebleu 2.6.0 (pip install sacrebleu; values printed
// by sacrebleu.metrics.BLEU(tokenize="none").corpus_score and sacrebleu.sentence_bleu(...,
// tokenize="none")), including sacrebleu's published README example.
#include "services/route_planner/text_metrics.h"

#include <cmath>

#include "gtest/gtest.h"

namespace sitenav::planner {
namespace {

TEST(TextMetricsTest, TokenizeSplitsOnWhitespaceOnly) {
  EXPECT_EQ(Tokenize("  Turn left,\tthen\nstop. ", false), (std::vector<std::string>{"Turn", "left,", "then", "stop."}));
  EXPECT_EQ(Tokenize("Turn LEFT", true), (std::vector<std::string>{"turn", "left"}));
  EXPECT_TRUE(Tokenize(" \t", false).empty());
}

// sacrebleu's README: BLEU = 48.53 82.4/50.0/45.5/37.5 (BP = 0.943 ratio = 0.944 hyp_len = 17 ref_len = 18)
// with its default 13a tokenizer, which splits the final periods off; the same text tokenised that way
// beforehand gives the same numbers on whitespace tokens.
TEST(TextMetricsTest, CorpusBleuMatchesSacrebleuReadmeExample) {
  std::vector<TextPair> pairs = {
      {"The dog bit the man .", {"The dog bit the man .", "The dog had bit the man ."}},
      {"It wasn't surprising .", {"It was not unexpected .", "No one was surprised ."}},
      {"The man had just bitten him .", {"The man bit him first .", "The man had bitten the dog ."}},
  };
  BleuScore bleu = CorpusBleu(pairs, false);
  EXPECT_NEAR(bleu.score, 48.530827009929865, 1e-9);
  ASSERT_EQ(bleu.precisions.size(), 4u);
  EXPECT_NEAR(bleu.precisions[0], 82.3529411764706, 1e-9);
  EXPECT_NEAR(bleu.precisions[1], 50.0, 1e-9);
  EXPECT_NEAR(bleu.precisions[2], 45.45454545454545, 1e-9);
  EXPECT_NEAR(bleu.precisions[3], 37.5, 1e-9);
  EXPECT_NEAR(bleu.brevity_penalty, 0.9428731438548749, 1e-12);
  EXPECT_EQ(bleu.hypothesis_length, 17u);
  EXPECT_EQ(bleu.reference_length, 18u);

  // The raw text (periods attached) on whitespace tokens: sacrebleu tokenize="none" gives 49.19.
  std::vector<TextPair> raw = {
      {"The dog bit the man.", {"The dog bit the man.", "The dog had bit the man."}},
      {"It wasn't surprising.", {"It was not unexpected.", "No one was surprised."}},
      {"The man had just bitten him.", {"The man bit him first.", "The man had bitten the dog."}},
  };
  BleuScore none = CorpusBleu(raw, false);
  EXPECT_NEAR(none.score, 49.19195660047277, 1e-9);
  EXPECT_NEAR(none.precisions[0], 71.42857142857143, 1e-9);
  EXPECT_EQ(none.hypothesis_length, 14u);
  EXPECT_EQ(none.reference_length, 15u);
}

TEST(TextMetricsTest, RouteTextsMatchSacrebleuCorpusAndSentenceScores) {
  // No punctuation: sacrebleu gives the same 31.925021394894888 with 13a and with "none".
  std::vector<TextPair> pairs = {
      {"turn left to face door D113 and walk through it into hallway H105",
       {"turn left and walk through door D113 into hallway H105"}},
      {"walk along the corridor to the stairs S107 and climb to floor 2",
       {"walk along the corridor to staircase S107 and climb the stairs to floor 2"}},
      {"stop at the centre of room R230", {"walk into room R230 and stop at its centre"}},
  };
  BleuScore corpus = CorpusBleu(pairs, false);
  EXPECT_NEAR(corpus.score, 31.925021394894888, 1e-9);
  EXPECT_NEAR(corpus.precisions[3], 8.333333333333334, 1e-9);
  EXPECT_NEAR(corpus.brevity_penalty, 1.0, 0);
  EXPECT_EQ(corpus.hypothesis_length, 33u);

  const double sentence[] = {24.316915840399716, 47.3162019483831, 14.759564526951554};
  const double bp[] = {1.0, 0.925961078642316, 0.7514772930752859};
  for (int i = 0; i < 3; ++i) {
    BleuScore s = SentenceBleu(pairs[i].hypothesis, pairs[i].references, false);
    EXPECT_NEAR(s.score, sentence[i], 1e-9) << i;
    EXPECT_NEAR(s.brevity_penalty, bp[i], 1e-12) << i;
  }
  // Effective order: 2 tokens have no trigram, so only n = 1, 2 count (100 * BP = 13.53).
  BleuScore short_hyp = SentenceBleu("the cat", {"the cat sat on the mat"}, false);
  EXPECT_NEAR(short_hyp.score, 13.533528323661276, 1e-9);
  // Exp smoothing: a missing bigram match counts as 100 / (2 * total).
  BleuScore shuffled = SentenceBleu("mat the on", {"the cat sat on the mat"}, false);
  EXPECT_NEAR(shuffled.score, 14.599305297825525, 1e-9);
  EXPECT_NEAR(shuffled.precisions[1], 25.0, 1e-12);
  // Lower-casing, and the closest of two references (6 tokens for a 7-token hypothesis).
  BleuScore lower = CorpusBleu({{"The Cat sat ON the mat today", {"the cat sat on the mat", "a cat was on the mat"}}}, true);
  EXPECT_NEAR(lower.score, 80.91067115702207, 1e-9);
  EXPECT_EQ(lower.reference_length, 6u);
  // No unigram in common: 0.
  EXPECT_EQ(CorpusBleu({{"alpha beta", {"gamma delta"}}}, false).score, 0.0);
}

TEST(TextMetricsTest, RougeLAndTokenF1MatchHandComputedValues) {
  // hyp: a b c d e f (6), ref: a x c e f y g (7). LCS = a c e f = 4: P = 4/6, R = 4/7, F1 = 2*4/(6+7).
  EXPECT_NEAR(RougeLF1("a b c d e f", {"a x c e f y g"}, false), 8.0 / 13.0, 1e-12);
  // Token F1 counts the multiset overlap, order free: "the door the hall" vs "the hall door" -> common
  // {the, door, hall} = 3, P = 3/4, R = 3/3, F1 = 6/7.
  EXPECT_NEAR(TokenF1("the door the hall", {"the hall door"}, false), 6.0 / 7.0, 1e-12);
  // ROUGE-L on the same: LCS "the hall" or "the door" = 2 -> 2*2/(4+3) = 4/7.
  EXPECT_NEAR(RougeLF1("the door the hall", {"the hall door"}, false), 4.0 / 7.0, 1e-12);
  // The best reference counts.
  EXPECT_NEAR(TokenF1("go up", {"nothing", "go up now"}, false), 0.8, 1e-12);
  EXPECT_EQ(TokenF1("", {""}, false), 1.0);
  EXPECT_EQ(RougeLF1("", {"x"}, false), 0.0);
  EXPECT_NEAR(TokenF1("Turn LEFT", {"turn left"}, true), 1.0, 1e-12);
  EXPECT_EQ(TokenF1("Turn LEFT", {"turn left"}, false), 0.0);
}

TEST(TextMetricsTest, EvaluateAveragesPerPairAndRefusesPairsWithoutReferences) {
  auto e = EvaluateTexts({{"a b c d e f", {"a x c e f y g"}}, {"the door the hall", {"the hall door"}}}, false);
  ASSERT_TRUE(e.ok());
  ASSERT_EQ(e->per_pair.size(), 2u);
  EXPECT_NEAR(e->rouge_l_f1, (8.0 / 13.0 + 4.0 / 7.0) / 2, 1e-12);
  EXPECT_NEAR(e->token_f1, (2.0 * 4 / 13 + 6.0 / 7.0) / 2, 1e-12);
  EXPECT_EQ(EvaluateTexts({}, false).status().code(), absl::StatusCode::kInvalidArgument);
  auto missing = EvaluateTexts({{"a", {"a"}}, {"b", {}}}, false);
  EXPECT_NE(missing.status().message().find("pairs[1].references"), std::string::npos);
}

}  // namespace
}  // namespace sitenav::planner
