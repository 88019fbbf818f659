// Test support: runs a SiteNav service binary as a child process on free ports and watches its logs.
//
//   ServiceProcess bim;
//   ASSERT_OK(bim.Start("sitenav-bim"));            // --grpc_port=0 --metrics_port=0
//   auto channel = grpc::CreateChannel(bim.grpc_address(), grpc::InsecureChannelCredentials());
//   bim.Signal(SIGTERM);
//   EXPECT_EQ(bim.WaitForExit(absl::Seconds(5)), 0);
#ifndef SITENAV_TESTS_SUPPORT_SERVICE_PROCESS_H_
#define SITENAV_TESTS_SUPPORT_SERVICE_PROCESS_H_

#include <sys/types.h>

#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/time/time.h"

namespace sitenav::testing {

// build/bin, from $SITENAV_BIN_DIR (set by ctest) or next to the test binary.
std::string BinDir();

class ServiceProcess {
 public:
  ServiceProcess() = default;
  ~ServiceProcess();  // kills the process if it still runs
  ServiceProcess(const ServiceProcess&) = delete;
  ServiceProcess& operator=(const ServiceProcess&) = delete;

  // Starts BinDir()/binary with --grpc_port=0 --metrics_port=0 and `args`, and waits (up to `timeout`)
  // for its "serving" log line, which gives the ports. The error holds the process's stderr.
  absl::Status Start(const std::string& binary, const std::vector<std::string>& args = {},
                     absl::Duration timeout = absl::Seconds(10));

  int grpc_port() const { return grpc_port_; }
  int metrics_port() const { return metrics_port_; }
  std::string grpc_address() const { return "127.0.0.1:" + std::to_string(grpc_port_); }
  pid_t pid() const { return pid_; }

  void Signal(int signo);
  // The exit code once the process has exited within `timeout` (128 + n when killed by signal n);
  // nullopt if it is still running.
  std::optional<int> WaitForExit(absl::Duration timeout);
  // Everything the process wrote to stderr so far.
  std::string Stderr() const;

 private:
  void ReadStderr(int fd);

  pid_t pid_ = -1;
  std::optional<int> exit_code_;
  int grpc_port_ = 0;
  int metrics_port_ = 0;
  std::thread reader_;
  mutable std::mutex mutex_;
  std::string stderr_;  // guarded by mutex_
  std::string data_dir_;  // SITENAV_DATA_DIR given to the process; removed with it
};

}  // namespace sitenav::testing

#endif  // SITENAV_TESTS_SUPPORT_SERVICE_PROCESS_H_
