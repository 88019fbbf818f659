// Transport settings every SiteNav server and client shares: TLS (optional, mutual when a client CA is
// given), message size limits and keepalive.
//
// TLS is off by default: the native stack and docker compose talk over loopback or a private bridge.
// For deployments that cross machines, give every service
//   --tls_cert_file / --tls_key_file   its own certificate and key (served; also presented to peers)
//   --tls_ca_file                      the CA that signed the peers' server certificates (turns on TLS
//                                      for outgoing calls)
//   --tls_client_ca_file               the CA that signed clients' certificates (servers then require
//                                      and verify a client certificate: mutual TLS)
// each also as SITENAV_TLS_* environment variables.
#ifndef SITENAV_COMMON_TRANSPORT_H_
#define SITENAV_COMMON_TRANSPORT_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"

namespace grpc {
class ChannelArguments;
class ChannelCredentials;
class ServerBuilder;
class ServerCredentials;
}  // namespace grpc

namespace sitenav {

// PEM files for TLS; empty paths mean "not used".
struct TlsFiles {
  // This process's certificate chain and private key.
  std::string cert_file;
  std::string key_file;
  // Server side: CA bundle that client certificates must chain to; set = mutual TLS required.
  std::string client_ca_file;
  // Client side: CA bundle that server certificates must chain to; set = outgoing calls use TLS.
  std::string ca_file;
  // Client side: the name expected in the server certificate when it differs from the target host.
  std::string server_name;
};

// The --tls_* flags.
TlsFiles TlsFilesFromFlags();

// Insecure credentials when no certificate is given; INVALID_ARGUMENT naming the file when one is
// unreadable or only one of certificate and key is given.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(const TlsFiles& tls);
absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> MakeChannelCredentials(const TlsFiles& tls);

// Largest message a server or client sends or receives (--max_message_mb, default 64 MiB).
int MaxMessageBytes();

// Message limits and keepalive policy for a server.
void ApplyServerTransport(grpc::ServerBuilder& builder);
// Message limits, keepalive and (for TLS) the target name override for a client channel.
void ApplyClientTransport(const TlsFiles& tls, grpc::ChannelArguments& args);

}  // namespace sitenav

#endif  // SITENAV_COMMON_TRANSPORT_H_
