// SHA-256 digests (OpenSSL's libcrypto), for content-addressed files: building ids, FileInfo.sha256_hex.
//
//   Sha256 digest;
//   for (const auto& chunk : chunks) digest.Update(chunk);
//   std::string hex = digest.HexDigest();     // 64 lower-case hex digits
#ifndef SITENAV_COMMON_SHA256_H_
#define SITENAV_COMMON_SHA256_H_

#include <memory>
#include <string>
#include <string_view>

namespace sitenav {

// Incremental SHA-256. Not thread-safe; one per stream.
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;

  void Update(std::string_view bytes);
  // The digest of everything passed to Update; the object is spent afterwards.
  std::string HexDigest();

 private:
  struct Context;
  std::unique_ptr<Context> context_;
};

// Lower-case hex SHA-256 of `bytes`.
std::string Sha256Hex(std::string_view bytes);

// Whether `text` has the form Sha256Hex gives: 64 lower-case hex digits (content ids: buildings,
// worlds, FileInfo.sha256_hex).
bool IsSha256Hex(std::string_view text);

}  // namespace sitenav

#endif  // SITENAV_COMMON_SHA256_H_
