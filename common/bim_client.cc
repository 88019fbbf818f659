#include "common/bim_client.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/client.h"
#include "common/sha256.h"
#include "common/status.h"
#include "grpcpp/client_context.h"

namespace sitenav {

absl::StatusOr<WorldMeshDownload> DownloadWorldMesh(v1::BimService::StubInterface& stub, const std::string& building_id,
                                                    absl::Duration timeout) {
  constexpr uint64_t kMaxBytes = uint64_t{1} << 30;
  grpc::ClientContext context;
  SetDeadline(context, timeout);
  v1::GetWorldMeshRequest request;
  request.set_building_id(building_id);
  request.set_max_chunk_bytes(4u << 20);
  auto reader = stub.GetWorldMesh(&context, request);
  v1::GetWorldMeshResponse message;
  WorldMeshDownload out;
  while (reader->Read(&message)) {
    if (message.has_info()) out.info = message.info();
    if (out.glb.size() + message.data().size() > kMaxBytes) {
      context.TryCancel();
      reader->Finish();
      return absl::ResourceExhaustedError(absl::StrCat("building ", building_id, ": world mesh larger than 1 GiB"));
    }
    out.glb += message.data();
  }
  SITENAV_RETURN_IF_ERROR(Annotate(FromGrpcStatus(reader->Finish()), absl::StrCat("bim GetWorldMesh ", building_id)));
  if (out.glb.size() != out.info.size_bytes() ||
      (!out.info.sha256_hex().empty() && Sha256Hex(out.glb) != out.info.sha256_hex())) {
    return absl::DataLossError(absl::StrCat("building ", building_id, ": world mesh arrived damaged (", out.glb.size(),
                                            " of ", out.info.size_bytes(), " bytes)"));
  }
  return out;
}

absl::StatusOr<v1::IngestResult> UploadIfc(v1::BimService::StubInterface& stub, std::string_view bytes,
                                           const std::string& file_name, const v1::IngestOptions& options,
                                           size_t chunk_bytes, absl::Duration timeout) {
  if (chunk_bytes == 0 || chunk_bytes > (size_t{4} << 20)) {
    return absl::InvalidArgumentError(absl::StrCat("chunk size ", chunk_bytes, " outside [1, 4 MiB]"));
  }
  grpc::ClientContext context;
  SetDeadline(context, timeout);
  v1::UploadIfcResponse uploaded;
  auto writer = stub.UploadIfc(&context, &uploaded);
  v1::IfcChunk message;
  message.mutable_header()->mutable_file()->set_file_name(file_name);
  message.mutable_header()->mutable_file()->set_size_bytes(bytes.size());
  *message.mutable_header()->mutable_options() = options;
  for (size_t at = 0; at == 0 || at < bytes.size(); at += chunk_bytes) {
    const std::string_view chunk = bytes.substr(std::min(at, bytes.size()), chunk_bytes);
    message.set_data(chunk.data(), chunk.size());
    if (!writer->Write(message)) break;  // the server ended the call; Finish says why
    message.clear_header();
  }
  writer->WritesDone();
  SITENAV_RETURN_IF_ERROR(Annotate(FromGrpcStatus(writer->Finish()), absl::StrCat("bim UploadIfc ", file_name)));
  return std::move(*uploaded.mutable_result());
}

}  // namespace sitenav
