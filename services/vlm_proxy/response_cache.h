// The VLM proxy's response cache: validated answers keyed by everything that decides them, so that a
// repeated request (same backend and model, template version, rendered prompt, images, sampling
// parameters) is answered without asking the model again.
//
//   ResponseCache cache({.max_entries = 1024, .max_bytes = 64 << 20});
//   std::string key = ResponseCache::Key({"openai", "qwen3-vl", "decide_actions", "1", prompt, "t=0"});
//   if (std::optional<CachedAnswer> hit = cache.Lookup(key)) return hit->parsed_json;
//   cache.Insert(key, {parsed_json, raw_reply});
//
// Bounded by entries and by bytes (keys and values counted); the least recently used entries go first.
// Only validated answers belong here: a fallback must not outlive the outage that caused it. Which calls
// may use the cache (CachePolicy, temperature) is the caller's decision. Thread-safe.
#ifndef SITENAV_SERVICES_VLM_PROXY_RESPONSE_CACHE_H_
#define SITENAV_SERVICES_VLM_PROXY_RESPONSE_CACHE_H_

#include <cstddef>
#include <cstdint>
#include <list>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace sitenav::vlm {

// What the cache keeps of one call.
struct CachedAnswer {
  // The validated answer as JSON.
  std::string parsed_json;
  // The model's reply it came from (for the call trace).
  std::string raw_reply;
};

struct ResponseCacheOptions {
  // Most entries kept; 0 disables the cache.
  size_t max_entries = 1024;
  // Most bytes kept (keys and values); 0 disables the cache.
  size_t max_bytes = size_t{64} << 20;
};

struct ResponseCacheStats {
  size_t entries = 0;
  size_t bytes = 0;
  uint64_t hits = 0;
  uint64_t misses = 0;
  uint64_t evictions = 0;
};

class ResponseCache {
 public:
  explicit ResponseCache(ResponseCacheOptions options = {});

  // The key of a request: SHA-256 (hex) over the parts, each length-prefixed so that no two part lists
  // collide.
  static std::string Key(const std::vector<std::string_view>& parts);

  // The answer stored under `key` (now the most recently used), or nullopt. Counts a hit or a miss.
  std::optional<CachedAnswer> Lookup(const std::string& key);
  // Stores (or replaces) the answer under `key`, evicting the least recently used entries beyond the
  // bounds. An entry larger than max_bytes by itself is not stored.
  void Insert(const std::string& key, CachedAnswer answer);

  bool enabled() const { return options_.max_entries > 0 && options_.max_bytes > 0; }
  ResponseCacheStats stats() const;

 private:
  struct Entry {
    std::string key;
    CachedAnswer answer;
    size_t bytes = 0;
  };
  void EvictLocked();

  const ResponseCacheOptions options_;
  mutable std::mutex mutex_;
  // Most recently used first.
  std::list<Entry> lru_;
  std::unordered_map<std::string, std::list<Entry>::iterator> index_;
  ResponseCacheStats stats_;
};

}  // namespace sitenav::vlm

#endif  // SITENAV_SERVICES_VLM_PROXY_RESPONSE_CACHE_H_
