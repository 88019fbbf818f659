// The response cache: keys over length-prefixed parts, LRU eviction by entries and by bytes, hit and
// miss counts, and concurrent use.
#include "services/vlm_proxy/response_cache.h"

#include <string>
#include <thread>
#include <vector>

#include "gtest/gtest.h"

namespace sitenav::vlm {
namespace {

CachedAnswer Answer(const std::string& parsed, size_t raw_bytes = 0) { return {parsed, std::string(raw_bytes, 'r')}; }

TEST(ResponseCacheTest, KeysDependOnEveryPartAndItsBoundaries) {
  const std::string key = ResponseCache::Key({"openai", "decide_actions", "1", "prompt", "t=0.7"});
  EXPECT_EQ(key.size(), 64u);
  EXPECT_EQ(key, ResponseCache::Key({"openai", "decide_actions", "1", "prompt", "t=0.7"}));
  EXPECT_NE(key, ResponseCache::Key({"openai", "decide_actions", "2", "prompt", "t=0.7"}));
  // Moving a character across a part boundary is another request.
  EXPECT_NE(ResponseCache::Key({"ab", "c"}), ResponseCache::Key({"a", "bc"}));
  EXPECT_NE(ResponseCache::Key({"", "x"}), ResponseCache::Key({"x", ""}));
}

TEST(ResponseCacheTest, HitsMissesAndTheLeastRecentlyUsedGoesFirst) {
  ResponseCache cache({/*max_entries=*/3, /*max_bytes=*/1 << 20});
  EXPECT_FALSE(cache.Lookup("a").has_value());
  cache.Insert("a", Answer(R"({"v":1})"));
  cache.Insert("b", Answer(R"({"v":2})"));
  cache.Insert("c", Answer(R"({"v":3})"));
  ASSERT_TRUE(cache.Lookup("a").has_value());  // a is now the most recent; b the least
  cache.Insert("d", Answer(R"({"v":4})"));
  EXPECT_FALSE(cache.Lookup("b").has_value()) << "the least recently used entry is evicted";
  EXPECT_EQ(cache.Lookup("a")->parsed_json, R"({"v":1})");
  EXPECT_TRUE(cache.Lookup("c").has_value());
  EXPECT_TRUE(cache.Lookup("d").has_value());
  const ResponseCacheStats stats = cache.stats();
  EXPECT_EQ(stats.entries, 3u);
  EXPECT_EQ(stats.hits, 4u);
  EXPECT_EQ(stats.misses, 2u);
  EXPECT_EQ(stats.evictions, 1u);
}

TEST(ResponseCacheTest, BytesBoundEvictsAndReplacingAKeyKeepsTheCountRight) {
  // Each entry: 1-byte key + 2-byte JSON + raw bytes.
  ResponseCache cache({/*max_entries=*/100, /*max_bytes=*/100});
  cache.Insert("a", Answer("{}", 40));
  cache.Insert("b", Answer("{}", 40));
  EXPECT_EQ(cache.stats().bytes, 86u);
  cache.Insert("c", Answer("{}", 40));  // 129 bytes: a goes
  EXPECT_FALSE(cache.Lookup("a").has_value());
  EXPECT_EQ(cache.stats().bytes, 86u);
  cache.Insert("b", Answer("{}", 10));  // replaced, not added twice
  EXPECT_EQ(cache.stats().entries, 2u);
  EXPECT_EQ(cache.stats().bytes, 56u);
  cache.Insert("huge", Answer("{}", 200));  // larger than the whole cache: not stored, nothing evicted
  EXPECT_FALSE(cache.Lookup("huge").has_value());
  EXPECT_EQ(cache.stats().entries, 2u);
}

TEST(ResponseCacheTest, ZeroBoundsDisableIt) {
  ResponseCache cache({/*max_entries=*/0, /*max_bytes=*/1 << 20});
  EXPECT_FALSE(cache.enabled());
  cache.Insert("a", Answer("{}"));
  EXPECT_FALSE(cache.Lookup("a").has_value());
}

TEST(ResponseCacheTest, ConcurrentReadersAndWritersStayWithinBounds) {
  ResponseCache cache({/*max_entries=*/50, /*max_bytes=*/1 << 20});
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&cache, t] {
      for (int i = 0; i < 500; ++i) {
        const std::string key = std::to_string((t * 7919 + i) % 120);
        if (auto hit = cache.Lookup(key)) {
          EXPECT_EQ(hit->parsed_json, "{\"k\":\"" + key + "\"}");
        } else {
          cache.Insert(key, {"{\"k\":\"" + key + "\"}", ""});
        }
      }
    });
  }
  for (std::thread& t : threads) t.join();
  const ResponseCacheStats stats = cache.stats();
  EXPECT_LE(stats.entries, 50u);
  EXPECT_EQ(stats.hits + stats.misses, 8u * 500u);
}

}  // namespace
}  // namespace sitenav::vlm
