#include "common/transport.h"

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/file.h"
#include "grpcpp/security/credentials.h"
#include "grpcpp/security/server_credentials.h"
#include "grpcpp/server_builder.h"
#include "grpcpp/support/channel_arguments.h"

ABSL_FLAG(std::string, tls_cert_file, "", "PEM certificate chain of this process; set = the server uses TLS");
ABSL_FLAG(std::string, tls_key_file, "", "PEM private key matching --tls_cert_file");
ABSL_FLAG(std::string, tls_client_ca_file, "",
          "PEM CA bundle for client certificates; set = the server requires mutual TLS");
ABSL_FLAG(std::string, tls_ca_file, "", "PEM CA bundle for peer server certificates; set = outgoing calls use TLS");
ABSL_FLAG(std::string, tls_server_name, "", "Name expected in peer server certificates when it differs from the host");
ABSL_FLAG(int, max_message_mb, 64, "Largest gRPC message sent or received, in MiB");
ABSL_FLAG(int, keepalive_time_s, 30, "Seconds between HTTP/2 keepalive pings on idle client connections");

namespace sitenav {
namespace {

absl::StatusOr<std::string> ReadPem(const std::string& path, const char* flag) {
  absl::StatusOr<std::string> text = ReadFile(path, /*max_bytes=*/1 << 20);
  if (!text.ok()) return absl::InvalidArgumentError(absl::StrCat("--", flag, ": ", std::string(text.status().message())));
  if (text->find("-----BEGIN") == std::string::npos) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, ": '", path, "' is not a PEM file"));
  }
  return text;
}

}  // namespace

TlsFiles TlsFilesFromFlags() {
  TlsFiles tls;
  tls.cert_file = absl::GetFlag(FLAGS_tls_cert_file);
  tls.key_file = absl::GetFlag(FLAGS_tls_key_file);
  tls.client_ca_file = absl::GetFlag(FLAGS_tls_client_ca_file);
  tls.ca_file = absl::GetFlag(FLAGS_tls_ca_file);
  tls.server_name = absl::GetFlag(FLAGS_tls_server_name);
  return tls;
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(const TlsFiles& tls) {
  if (tls.cert_file.empty() && tls.key_file.empty()) {
    if (!tls.client_ca_file.empty()) {
      return absl::InvalidArgumentError("--tls_client_ca_file needs --tls_cert_file and --tls_key_file");
    }
    return grpc::InsecureServerCredentials();
  }
  if (tls.cert_file.empty() || tls.key_file.empty()) {
    return absl::InvalidArgumentError("--tls_cert_file and --tls_key_file must be given together");
  }
  grpc::SslServerCredentialsOptions options(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
  grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
  auto cert = ReadPem(tls.cert_file, "tls_cert_file");
  if (!cert.ok()) return cert.status();
  auto key = ReadPem(tls.key_file, "tls_key_file");
  if (!key.ok()) return key.status();
  pair.cert_chain = *cert;
  pair.private_key = *key;
  options.pem_key_cert_pairs.push_back(pair);
  if (!tls.client_ca_file.empty()) {
    auto ca = ReadPem(tls.client_ca_file, "tls_client_ca_file");
    if (!ca.ok()) return ca.status();
    options.pem_root_certs = *ca;
    options.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  return grpc::SslServerCredentials(options);
}

absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> MakeChannelCredentials(const TlsFiles& tls) {
  if (tls.ca_file.empty()) return grpc::InsecureChannelCredentials();
  grpc::SslCredentialsOptions options;
  auto ca = ReadPem(tls.ca_file, "tls_ca_file");
  if (!ca.ok()) return ca.status();
  options.pem_root_certs = *ca;
  if (!tls.cert_file.empty() || !tls.key_file.empty()) {
    if (tls.cert_file.empty() || tls.key_file.empty()) {
      return absl::InvalidArgumentError("--tls_cert_file and --tls_key_file must be given together");
    }
    auto cert = ReadPem(tls.cert_file, "tls_cert_file");
    if (!cert.ok()) return cert.status();
    auto key = ReadPem(tls.key_file, "tls_key_file");
    if (!key.ok()) return key.status();
    options.pem_cert_chain = *cert;
    options.pem_private_key = *key;
  }
  return grpc::SslCredentials(options);
}

int MaxMessageBytes() { return absl::GetFlag(FLAGS_max_message_mb) * 1024 * 1024; }

void ApplyServerTransport(grpc::ServerBuilder& builder) {
  builder.SetMaxReceiveMessageSize(MaxMessageBytes());
  builder.SetMaxSendMessageSize(MaxMessageBytes());
  // Ping idle clients every 60 s, drop them after 20 s without an answer; let clients ping us as often
  // as every 10 s (ours do every --keepalive_time_s) without counting strikes against them.
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, 60 * 1000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 20 * 1000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10 * 1000);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 0);
}

void ApplyClientTransport(const TlsFiles& tls, grpc::ChannelArguments& args) {
  args.SetMaxReceiveMessageSize(MaxMessageBytes());
  args.SetMaxSendMessageSize(MaxMessageBytes());
  args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, absl::GetFlag(FLAGS_keepalive_time_s) * 1000);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 10 * 1000);
  args.SetInt(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  if (!tls.ca_file.empty() && !tls.server_name.empty()) {
    args.SetSslTargetNameOverride(tls.server_name);
  }
}

}  // namespace sitenav
