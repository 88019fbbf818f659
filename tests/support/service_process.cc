#include "tests/support/service_process.h"

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <cstdlib>
#include <cstring>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "nlohmann/json.hpp"

extern char** environ;

namespace sitenav::testing {

std::string BinDir() {
  if (const char* dir = std::getenv("SITENAV_BIN_DIR")) return dir;
  char self[4096] = {};
  ssize_t n = readlink("/proc/self/exe", self, sizeof(self) - 1);
  std::string path(self, n > 0 ? static_cast<size_t>(n) : 0);
  // build/tests/x -> build/bin
  return path.substr(0, path.rfind('/', path.rfind('/') - 1)) + "/bin";
}

ServiceProcess::~ServiceProcess() {
  if (pid_ > 0 && !exit_code_) {
    ::kill(pid_, SIGKILL);
    WaitForExit(absl::Seconds(5));
  }
  if (reader_.joinable()) reader_.join();
  if (!data_dir_.empty()) {
    std::error_code ignored;
    std::filesystem::remove_all(data_dir_, ignored);
  }
}

absl::Status ServiceProcess::Start(const std::string& binary, const std::vector<std::string>& args,
                                   absl::Duration timeout) {
  std::string path = BinDir() + "/" + binary;
  std::vector<std::string> argv_strings = {path, "--grpc_port=0", "--metrics_port=0"};
  argv_strings.insert(argv_strings.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& arg : argv_strings) argv.push_back(arg.data());
  argv.push_back(nullptr);

  int pipe_fds[2];
  if (::pipe(pipe_fds) != 0) return absl::InternalError("pipe failed");
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, pipe_fds[1], STDERR_FILENO);
  posix_spawn_file_actions_addclose(&actions, pipe_fds[0]);
  posix_spawn_file_actions_addclose(&actions, pipe_fds[1]);
  // Services that keep state (sitenav-bim's --data_dir) get a folder of their own, never the system's.
  static std::atomic<int> started{0};
  std::vector<std::string> env_strings;
  for (char** e = environ; *e != nullptr; ++e) env_strings.emplace_back(*e);
  if (std::getenv("SITENAV_DATA_DIR") == nullptr) {
    std::error_code ignored;
    data_dir_ = absl::StrCat(std::filesystem::temp_directory_path(ignored).string(), "/", binary, "_data_", ::getpid(),
                             "_", started++);
    env_strings.push_back("SITENAV_DATA_DIR=" + data_dir_);
  }
  std::vector<char*> envp;
  for (std::string& e : env_strings) envp.push_back(e.data());
  envp.push_back(nullptr);
  int error = posix_spawn(&pid_, path.c_str(), &actions, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&actions);
  ::close(pipe_fds[1]);
  if (error != 0) {
    ::close(pipe_fds[0]);
    pid_ = -1;
    return absl::NotFoundError(absl::StrCat("cannot start ", path, ": ", std::strerror(error)));
  }
  reader_ = std::thread([this, fd = pipe_fds[0]] { ReadStderr(fd); });

  const absl::Time deadline = absl::Now() + timeout;
  while (absl::Now() < deadline) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (grpc_port_ != 0) return absl::OkStatus();
    }
    if (WaitForExit(absl::ZeroDuration())) {
      return absl::InternalError(absl::StrCat(binary, " exited with code ", *exit_code_, "; stderr:\n", Stderr()));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return absl::DeadlineExceededError(absl::StrCat(binary, " logged no 'serving' line; stderr:\n", Stderr()));
}

void ServiceProcess::ReadStderr(int fd) {
  std::string pending;
  char buffer[4096];
  while (true) {
    ssize_t n = ::read(fd, buffer, sizeof(buffer));
    if (n <= 0) break;
    pending.append(buffer, static_cast<size_t>(n));
    size_t newline;
    while ((newline = pending.find('\n')) != std::string::npos) {
      std::string line = pending.substr(0, newline);
      pending.erase(0, newline + 1);
      nlohmann::json json = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
      std::lock_guard<std::mutex> lock(mutex_);
      stderr_ += line + "\n";
      if (json.is_object() && json.value("message", "") == "serving") {
        metrics_port_ = json.value("metrics_port", 0);
        grpc_port_ = json.value("grpc_port", 0);
      }
    }
  }
  ::close(fd);
}

void ServiceProcess::Signal(int signo) {
  if (pid_ > 0 && !exit_code_) ::kill(pid_, signo);
}

std::optional<int> ServiceProcess::WaitForExit(absl::Duration timeout) {
  if (exit_code_ || pid_ <= 0) return exit_code_;
  const absl::Time deadline = absl::Now() + timeout;
  do {
    int status = 0;
    pid_t done = ::waitpid(pid_, &status, WNOHANG);
    if (done == pid_) {
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      return exit_code_;
    }
    if (timeout > absl::ZeroDuration()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  } while (absl::Now() < deadline);
  return std::nullopt;
}

std::string ServiceProcess::Stderr() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stderr_;
}

}  // namespace sitenav::testing
