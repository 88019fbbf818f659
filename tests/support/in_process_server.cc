#include "tests/support/in_process_server.h"

#include <cstdlib>
#include <cstdio>

#include "common/client.h"
#include "grpcpp/security/server_credentials.h"
#include "grpcpp/server.h"
#include "grpcpp/server_builder.h"

namespace sitenav::testing {

InProcessServer::InProcessServer(const std::vector<grpc::Service*>& services) {
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  builder.SetMaxReceiveMessageSize(64 << 20);
  builder.SetMaxSendMessageSize(64 << 20);
  for (grpc::Service* service : services) builder.RegisterService(service);
  server_ = builder.BuildAndStart();
  if (server_ == nullptr || port == 0) {
    std::fprintf(stderr, "InProcessServer: cannot listen on 127.0.0.1\n");
    std::abort();
  }
  address_ = "127.0.0.1:" + std::to_string(port);
  auto channel = NewChannel(address_);
  if (!channel.ok()) {
    std::fprintf(stderr, "InProcessServer: %s\n", channel.status().ToString().c_str());
    std::abort();
  }
  channel_ = *channel;
}

InProcessServer::~InProcessServer() { server_->Shutdown(); }

}  // namespace sitenav::testing
