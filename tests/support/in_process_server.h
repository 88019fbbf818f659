// Test support: a real gRPC server on a free loopback port for one or more service objects, and a
// channel to it made the way SiteNav clients make them (common/client.h).
//
//   bim::BimServiceImpl service(options, nullptr);
//   InProcessServer server({&service});
//   auto stub = v1::BimService::NewStub(server.channel());
#ifndef SITENAV_TESTS_SUPPORT_IN_PROCESS_SERVER_H_
#define SITENAV_TESTS_SUPPORT_IN_PROCESS_SERVER_H_

#include <memory>
#include <string>
#include <vector>

#include "grpcpp/channel.h"

namespace grpc {
class Server;
class Service;
}  // namespace grpc

namespace sitenav::testing {

class InProcessServer {
 public:
  // Serves `services` (not owned; they must outlive the server) with 64 MiB message limits.
  explicit InProcessServer(const std::vector<grpc::Service*>& services);
  ~InProcessServer();  // shuts the server down

  std::shared_ptr<grpc::Channel> channel() const { return channel_; }
  std::string address() const { return address_; }

 private:
  std::unique_ptr<grpc::Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::string address_;
};

}  // namespace sitenav::testing

#endif  // SITENAV_TESTS_SUPPORT_IN_PROCESS_SERVER_H_
