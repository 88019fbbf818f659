#include "services/vlm_proxy/response_cache.h"

#include "absl/strings/str_cat.h"
#include "common/sha256.h"

namespace sitenav::vlm {

ResponseCache::ResponseCache(ResponseCacheOptions options) : options_(options) {}

std::string ResponseCache::Key(const std::vector<std::string_view>& parts) {
  Sha256 digest;
  for (std::string_view part : parts) {
    digest.Update(absl::StrCat(part.size(), ":"));
    digest.Update(part);
  }
  return digest.HexDigest();
}

std::optional<CachedAnswer> ResponseCache::Lookup(const std::string& key) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto found = index_.find(key);
  if (found == index_.end()) {
    ++stats_.misses;
    return std::nullopt;
  }
  lru_.splice(lru_.begin(), lru_, found->second);
  ++stats_.hits;
  return found->second->answer;
}

void ResponseCache::Insert(const std::string& key, CachedAnswer answer) {
  if (!enabled()) return;
  const size_t bytes = key.size() + answer.parsed_json.size() + answer.raw_reply.size();
  if (bytes > options_.max_bytes) return;
  std::lock_guard<std::mutex> lock(mutex_);
  if (auto found = index_.find(key); found != index_.end()) {
    stats_.bytes -= found->second->bytes;
    lru_.erase(found->second);
    index_.erase(found);
  }
  lru_.push_front(Entry{key, std::move(answer), bytes});
  index_.emplace(key, lru_.begin());
  stats_.bytes += bytes;
  EvictLocked();
}

void ResponseCache::EvictLocked() {
  while (!lru_.empty() && (lru_.size() > options_.max_entries || stats_.bytes > options_.max_bytes)) {
    stats_.bytes -= lru_.back().bytes;
    index_.erase(lru_.back().key);
    lru_.pop_back();
    ++stats_.evictions;
  }
}

ResponseCacheStats ResponseCache::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  ResponseCacheStats out = stats_;
  out.entries = lru_.size();
  return out;
}

}  // namespace sitenav::vlm
