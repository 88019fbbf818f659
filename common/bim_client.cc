#include "common/bim_client.h"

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

}  // namespace sitenav
