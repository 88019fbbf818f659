#include "common/transport.h"

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/flags/reflection.h"
#include "common/client.h"
#include "gmock/gmock.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "sitenav/test/echo.grpc.pb.h"

ABSL_DECLARE_FLAG(std::string, tls_cert_file);
ABSL_DECLARE_FLAG(std::string, tls_key_file);
ABSL_DECLARE_FLAG(std::string, tls_client_ca_file);
ABSL_DECLARE_FLAG(std::string, tls_ca_file);
ABSL_DECLARE_FLAG(std::string, tls_server_name);
ABSL_DECLARE_FLAG(int, max_message_mb);

namespace sitenav {
namespace {

using ::testing::HasSubstr;

// Read answers `repeat` copies of the text (none for 0), so responses can be smaller or larger than requests.
class EchoService final : public test::Echo::Service {
  grpc::Status Read(grpc::ServerContext*, const test::EchoRequest* request, test::EchoResponse* response) override {
    for (int i = 0; i < request->repeat(); ++i) response->mutable_text()->append(request->text());
    return grpc::Status::OK;
  }
};

// A CA, a server certificate for 127.0.0.1/localhost and a client certificate signed by it, and an
// unrelated CA, made once with the openssl CLI in a temporary directory.
class TransportTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    char pattern[] = "/tmp/sitenav_tls_XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = new std::string(pattern);
    const std::string script = R"(set -e
ca() { openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -keyout $1.key -out $1.pem \
  -days 2 -subj "/CN=$1" -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign"; }
leaf() { openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -keyout $1.key -out $1.csr -subj "/CN=$1"
  openssl x509 -req -in $1.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out $1.pem -days 2 -extfile $1.ext; }
ca ca
ca other_ca
printf 'subjectAltName=IP:127.0.0.1,DNS:localhost\nbasicConstraints=CA:FALSE\n' > server.ext
printf 'extendedKeyUsage=serverAuth\n' >> server.ext
printf 'basicConstraints=CA:FALSE\nextendedKeyUsage=clientAuth\n' > client.ext
leaf server
leaf client
echo 'just some text, no PEM here' > not_pem.txt
)";
    std::ofstream(Path("make_certs.sh")) << script;
    const std::string command = "cd " + *dir_ + " && sh make_certs.sh > openssl.log 2>&1";
    ASSERT_EQ(std::system(command.c_str()), 0) << "openssl failed; see " << Path("openssl.log");
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
  }
  static std::string Path(const std::string& name) { return *dir_ + "/" + name; }

  void TearDown() override {
    if (server_ != nullptr) server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(5));
  }

  // (Re)starts the echo server with `tls`; returns its port (0 on failure).
  int StartServer(const TlsFiles& tls, bool apply_transport = true) {
    if (server_ != nullptr) server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(5));
    auto credentials = MakeServerCredentials(tls);
    EXPECT_TRUE(credentials.ok()) << credentials.status();
    if (!credentials.ok()) return 0;
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", *credentials, &port);
    if (apply_transport) ApplyServerTransport(builder);
    builder.RegisterService(&service_);
    server_ = builder.BuildAndStart();
    EXPECT_NE(server_, nullptr);
    return server_ == nullptr ? 0 : port;
  }

  // One Read of `text` (answered `repeat` times) on a new channel made with `tls`; the call status.
  static grpc::Status CallRead(int port, const TlsFiles& tls, const std::string& text = "hello", int repeat = 1) {
    auto credentials = MakeChannelCredentials(tls);
    if (!credentials.ok()) return grpc::Status(grpc::StatusCode::INTERNAL, credentials.status().ToString());
    grpc::ChannelArguments args;
    ApplyClientTransport(tls, args);
    auto stub = test::Echo::NewStub(grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(port), *credentials, args));
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    test::EchoRequest request;
    request.set_text(text);
    request.set_repeat(repeat);
    test::EchoResponse response;
    grpc::Status status = stub->Read(&context, request, &response);
    const bool echoed = response.text().size() == text.size() * repeat &&
                        (repeat == 0 || response.text().compare(0, text.size(), text) == 0);
    if (status.ok() && !echoed) {
      return grpc::Status(grpc::StatusCode::DATA_LOSS, "echo differs");
    }
    return status;
  }

  TlsFiles ServerTls(bool mutual = false) const {
    TlsFiles tls;
    tls.cert_file = Path("server.pem");
    tls.key_file = Path("server.key");
    if (mutual) tls.client_ca_file = Path("ca.pem");
    return tls;
  }
  TlsFiles ClientTls(const std::string& ca = "ca.pem", bool with_cert = false) const {
    TlsFiles tls;
    tls.ca_file = Path(ca);
    if (with_cert) {
      tls.cert_file = Path("client.pem");
      tls.key_file = Path("client.key");
    }
    return tls;
  }

  static std::string* dir_;
  EchoService service_;
  std::unique_ptr<grpc::Server> server_;
};

std::string* TransportTest::dir_ = nullptr;

void ExpectInvalidNaming(const absl::Status& status, const std::string& flag, const std::string& detail = "") {
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_THAT(std::string(status.message()), HasSubstr(flag));
  if (!detail.empty()) {
    EXPECT_THAT(std::string(status.message()), HasSubstr(detail));
  }
}

// No files: plaintext on both sides, and a TLS client cannot talk to that server.
TEST_F(TransportTest, InsecureWhenNoFiles) {
  const int port = StartServer(TlsFiles());
  ASSERT_GT(port, 0);
  EXPECT_TRUE(CallRead(port, TlsFiles()).ok());
  EXPECT_EQ(CallRead(port, ClientTls()).error_code(), grpc::StatusCode::UNAVAILABLE);
}

// Server certificate + client CA: the call goes over TLS; plaintext clients are refused.
TEST_F(TransportTest, ServerTlsAcceptsClientsTrustingTheCa) {
  const int port = StartServer(ServerTls());
  ASSERT_GT(port, 0);
  const grpc::Status status = CallRead(port, ClientTls());
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_TRUE(CallRead(port, ClientTls("ca.pem", /*with_cert=*/true)).ok());  // a cert the server ignores
  EXPECT_EQ(CallRead(port, TlsFiles()).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(CallRead(port, ClientTls("other_ca.pem")).error_code(), grpc::StatusCode::UNAVAILABLE);
}

// server_name overrides the name checked in the server certificate.
TEST_F(TransportTest, ServerNameOverrideIsChecked) {
  const int port = StartServer(ServerTls());
  ASSERT_GT(port, 0);
  TlsFiles tls = ClientTls();
  tls.server_name = "localhost";  // in the certificate
  EXPECT_TRUE(CallRead(port, tls).ok());
  tls.server_name = "bim.example.org";  // not in the certificate
  EXPECT_EQ(CallRead(port, tls).error_code(), grpc::StatusCode::UNAVAILABLE);
}

// client_ca_file set: only clients presenting a certificate from that CA get through.
TEST_F(TransportTest, MutualTlsRequiresAClientCertificate) {
  const int port = StartServer(ServerTls(/*mutual=*/true));
  ASSERT_GT(port, 0);
  const grpc::Status with_cert = CallRead(port, ClientTls("ca.pem", /*with_cert=*/true));
  EXPECT_TRUE(with_cert.ok()) << with_cert.error_message();
  EXPECT_EQ(CallRead(port, ClientTls("ca.pem", /*with_cert=*/false)).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(CallRead(port, ClientTls("other_ca.pem", /*with_cert=*/true)).error_code(),
            grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(CallRead(port, TlsFiles()).error_code(), grpc::StatusCode::UNAVAILABLE);

  // A client certificate from another CA is refused too.
  TlsFiles stranger = ClientTls();
  stranger.cert_file = Path("other_ca.pem");
  stranger.key_file = Path("other_ca.key");
  EXPECT_EQ(CallRead(port, stranger).error_code(), grpc::StatusCode::UNAVAILABLE);
}

// Incomplete or unreadable TLS settings are INVALID_ARGUMENT naming the flag to fix.
TEST_F(TransportTest, BadServerFilesNameTheFlag) {
  TlsFiles tls;
  tls.cert_file = Path("server.pem");
  ExpectInvalidNaming(MakeServerCredentials(tls).status(), "--tls_key_file");
  tls = TlsFiles();
  tls.key_file = Path("server.key");
  ExpectInvalidNaming(MakeServerCredentials(tls).status(), "--tls_cert_file");
  tls = TlsFiles();
  tls.client_ca_file = Path("ca.pem");
  ExpectInvalidNaming(MakeServerCredentials(tls).status(), "--tls_client_ca_file");

  tls = ServerTls();
  tls.key_file = Path("missing.key");
  ExpectInvalidNaming(MakeServerCredentials(tls).status(), "--tls_key_file:", Path("missing.key"));
  tls = ServerTls();
  tls.cert_file = Path("not_pem.txt");
  ExpectInvalidNaming(MakeServerCredentials(tls).status(), "--tls_cert_file:", "not a PEM file");
  tls = ServerTls(/*mutual=*/true);
  tls.client_ca_file = *dir_;  // a directory cannot be read as a file
  ExpectInvalidNaming(MakeServerCredentials(tls).status(), "--tls_client_ca_file:");
  EXPECT_TRUE(MakeServerCredentials(ServerTls(true)).ok());
}

TEST_F(TransportTest, BadClientFilesNameTheFlag) {
  TlsFiles tls = ClientTls("missing_ca.pem");
  ExpectInvalidNaming(MakeChannelCredentials(tls).status(), "--tls_ca_file:", Path("missing_ca.pem"));
  tls = ClientTls("not_pem.txt");
  ExpectInvalidNaming(MakeChannelCredentials(tls).status(), "--tls_ca_file:", "not a PEM file");
  tls = ClientTls();
  tls.cert_file = Path("client.pem");
  ExpectInvalidNaming(MakeChannelCredentials(tls).status(), "--tls_key_file");
  tls = ClientTls();
  tls.key_file = Path("client.key");
  ExpectInvalidNaming(MakeChannelCredentials(tls).status(), "--tls_cert_file");
  tls = ClientTls("ca.pem", /*with_cert=*/true);
  tls.key_file = Path("not_pem.txt");
  ExpectInvalidNaming(MakeChannelCredentials(tls).status(), "--tls_key_file:", "not a PEM file");
  EXPECT_TRUE(MakeChannelCredentials(ClientTls("ca.pem", true)).ok());
}

// The transport settings lift gRPC's 4 MiB default: 10 MiB goes both ways; without them it does not.
TEST_F(TransportTest, MessageLimitIsRaised) {
  const std::string ten_mib(10 << 20, 'm');
  const int port = StartServer(TlsFiles());
  ASSERT_GT(port, 0);
  const grpc::Status status = CallRead(port, TlsFiles(), ten_mib);
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(MaxMessageBytes(), 64 << 20);

  const int plain_port = StartServer(TlsFiles(), /*apply_transport=*/false);
  ASSERT_GT(plain_port, 0);
  EXPECT_EQ(CallRead(plain_port, TlsFiles(), ten_mib).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
}

// Each of the four limits (server receive and send, client send and receive) is --max_message_mb:
// a message above it fails with RESOURCE_EXHAUSTED.
TEST_F(TransportTest, MessageAboveTheLimitIsResourceExhausted) {
  absl::FlagSaver saver;
  const std::string one_mib(1 << 20, 'm');
  const std::string ten_mib(10 << 20, 'm');
  absl::SetFlag(&FLAGS_max_message_mb, 8);
  EXPECT_EQ(MaxMessageBytes(), 8 << 20);
  int port = StartServer(TlsFiles());  // the server allows 8 MiB, the clients below 64 MiB
  ASSERT_GT(port, 0);
  absl::SetFlag(&FLAGS_max_message_mb, 64);
  EXPECT_EQ(CallRead(port, TlsFiles(), ten_mib, 0).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(CallRead(port, TlsFiles(), one_mib, 10).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_TRUE(CallRead(port, TlsFiles(), one_mib, 7).ok());

  port = StartServer(TlsFiles());  // now the server allows 64 MiB, the clients below 8 MiB
  ASSERT_GT(port, 0);
  absl::SetFlag(&FLAGS_max_message_mb, 8);
  EXPECT_EQ(CallRead(port, TlsFiles(), ten_mib, 0).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(CallRead(port, TlsFiles(), one_mib, 10).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_TRUE(CallRead(port, TlsFiles(), one_mib, 7).ok());
}

// NewChannel takes TLS from the --tls_* flags; a bad flag value is reported before any call.
TEST_F(TransportTest, NewChannelUsesTlsFlags) {
  absl::FlagSaver saver;
  const int port = StartServer(ServerTls());
  ASSERT_GT(port, 0);
  auto call = [port](absl::Duration timeout) {
    auto channel = NewChannel("127.0.0.1:" + std::to_string(port));
    if (!channel.ok()) return grpc::Status(grpc::StatusCode::INTERNAL, channel.status().ToString());
    auto stub = test::Echo::NewStub(*channel);
    grpc::ClientContext context;
    SetDeadline(context, timeout);
    test::EchoRequest request;
    test::EchoResponse response;
    return stub->Read(&context, request, &response);
  };
  absl::SetFlag(&FLAGS_tls_ca_file, Path("ca.pem"));
  const TlsFiles from_flags = TlsFilesFromFlags();
  EXPECT_EQ(from_flags.ca_file, Path("ca.pem"));
  EXPECT_TRUE(from_flags.cert_file.empty());
  const grpc::Status status = call(absl::Seconds(10));
  EXPECT_TRUE(status.ok()) << status.error_message();

  // Trusting the wrong CA, the handshake fails (Echo is not in the default service config, so no
  // wait-for-ready: the call fails fast).
  absl::SetFlag(&FLAGS_tls_ca_file, Path("other_ca.pem"));
  EXPECT_EQ(call(absl::Seconds(2)).error_code(), grpc::StatusCode::UNAVAILABLE);

  absl::SetFlag(&FLAGS_tls_ca_file, Path("missing.pem"));
  auto channel = NewChannel("127.0.0.1:" + std::to_string(port));
  ASSERT_FALSE(channel.ok());
  ExpectInvalidNaming(channel.status(), "--tls_ca_file:", Path("missing.pem"));
}

}  // namespace
}  // namespace sitenav
