// The one way a service receives a file streamed in chunks (BimService.UploadIfc, SimService.UploadWorld):
// the first message carries a header with a sitenav.v1.FileInfo, every message may carry data. The stream
// is bounded: the header's size_bytes, the largest file and the largest chunk are enforced while it
// flows, and the total size and SHA-256 are checked at its end.
//
//   v1::UploadIfcHeader header;
//   std::string bytes;
//   SITENAV_RETURN_IF_ERROR(ReadUpload(reader, context, limits, &header, &bytes));
//
// Errors are INVALID_ARGUMENT naming the message and the field ("message 3: data of 5242880 bytes is
// more than the chunk limit of 4194304"), CANCELLED when the client went away.
#ifndef SITENAV_COMMON_UPLOAD_H_
#define SITENAV_COMMON_UPLOAD_H_

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/sha256.h"
#include "grpcpp/server_context.h"
#include "grpcpp/support/sync_stream.h"

namespace sitenav {

struct UploadLimits {
  uint64_t max_file_bytes = uint64_t{512} << 20;
  uint64_t max_chunk_bytes = uint64_t{4} << 20;
};

// Checks a header's FileInfo before data flows (exposed for tests).
absl::Status CheckUploadHeader(uint64_t declared_size, const std::string& sha256_hex, const UploadLimits& limits);
// Checks the whole upload once it ended.
absl::Status CheckUploadEnd(const std::string& bytes, uint64_t declared_size, const std::string& sha256_hex);
// Checks one message's data against the limits, given what arrived before it.
absl::Status CheckUploadChunk(uint64_t message, bool has_header, uint64_t chunk_bytes, uint64_t received_bytes,
                              uint64_t declared_size, const UploadLimits& limits);

// Reads the whole upload from `reader`. `Message` has header() / has_header() / data(); its header has
// file() (a v1::FileInfo).
template <typename Message, typename Header>
absl::Status ReadUpload(grpc::ServerReaderInterface<Message>* reader, grpc::ServerContext* context,
                        const UploadLimits& limits, Header* header, std::string* bytes) {
  Message message;
  if (!reader->Read(&message)) return absl::InvalidArgumentError("the upload holds no message");
  if (!message.has_header()) {
    return absl::InvalidArgumentError("header: the first message of an upload must carry the header");
  }
  *header = message.header();
  const uint64_t declared = header->file().size_bytes();
  const std::string& sha = header->file().sha256_hex();
  if (absl::Status status = CheckUploadHeader(declared, sha, limits); !status.ok()) return status;
  bytes->clear();
  if (declared > 0) bytes->reserve(declared);
  uint64_t index = 0;
  do {
    if (context->IsCancelled()) return absl::CancelledError("the upload was cancelled");
    absl::Status chunk = CheckUploadChunk(index, index > 0 && message.has_header(), message.data().size(),
                                          bytes->size(), declared, limits);
    if (!chunk.ok()) return chunk;
    bytes->append(message.data());
    ++index;
  } while (reader->Read(&message));
  return CheckUploadEnd(*bytes, declared, sha);
}

}  // namespace sitenav

#endif  // SITENAV_COMMON_UPLOAD_H_
