#include "tests/support/fake_openai_server.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <openssl/err.h>
#include <openssl/ssl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <condition_variable>
#include <csignal>
#include <cstring>
#include <deque>
#include <mutex>
#include <set>
#include <thread>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace sitenav::testing {
namespace {

constexpr size_t kMaxHeaderBytes = 64 << 10;
constexpr size_t kMaxBodyBytes = 256 << 20;

const char* Reason(int status) {
  switch (status) {
    case 200: return "OK";
    case 400: return "Bad Request";
    case 401: return "Unauthorized";
    case 403: return "Forbidden";
    case 404: return "Not Found";
    case 408: return "Request Timeout";
    case 429: return "Too Many Requests";
    case 500: return "Internal Server Error";
    case 502: return "Bad Gateway";
    case 503: return "Service Unavailable";
    default: return "Status";
  }
}

// A connection's byte stream, plain or TLS.
class Stream {
 public:
  Stream(int fd, SSL* ssl) : fd_(fd), ssl_(ssl) {}
  ~Stream() {
    if (ssl_ != nullptr) {
      SSL_shutdown(ssl_);
      SSL_free(ssl_);
    }
  }
  // Bytes read, 0 at end of stream or on error.
  size_t Read(char* buf, size_t n) {
    if (ssl_ != nullptr) {
      int got = SSL_read(ssl_, buf, static_cast<int>(n));
      return got > 0 ? static_cast<size_t>(got) : 0;
    }
    ssize_t got;
    do {
      got = ::recv(fd_, buf, n, 0);
    } while (got < 0 && errno == EINTR);
    return got > 0 ? static_cast<size_t>(got) : 0;
  }
  bool Write(const std::string& data) {
    size_t done = 0;
    while (done < data.size()) {
      if (ssl_ != nullptr) {
        int n = SSL_write(ssl_, data.data() + done, static_cast<int>(data.size() - done));
        if (n <= 0) return false;
        done += static_cast<size_t>(n);
      } else {
        ssize_t n = ::send(fd_, data.data() + done, data.size() - done, MSG_NOSIGNAL);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) return false;
        done += static_cast<size_t>(n);
      }
    }
    return true;
  }

 private:
  int fd_;
  SSL* ssl_;
};

}  // namespace

FakeReply FakeReply::Completion(std::string content, uint32_t prompt_tokens, uint32_t completion_tokens,
                                std::string finish_reason) {
  nlohmann::json body = {
      {"id", "chatcmpl-fake"},
      {"object", "chat.completion"},
      {"model", "fake"},
      {"choices",
       {{{"index", 0}, {"message", {{"role", "assistant"}, {"content", content}}}, {"finish_reason", finish_reason}}}},
      {"usage",
       {{"prompt_tokens", prompt_tokens},
        {"completion_tokens", completion_tokens},
        {"total_tokens", prompt_tokens + completion_tokens}}}};
  FakeReply reply;
  reply.body = body.dump();
  return reply;
}

FakeReply FakeReply::Error(int status, std::string message) {
  FakeReply reply;
  reply.status = status;
  reply.body = nlohmann::json{{"error", {{"message", message}, {"type", "fake_error"}, {"code", status}}}}.dump();
  return reply;
}

nlohmann::json RecordedRequest::Json() const { return nlohmann::json::parse(body, nullptr, false); }

std::string RecordedRequest::Header(const std::string& name) const {
  auto it = headers.find(absl::AsciiStrToLower(name));
  return it == headers.end() ? "" : it->second;
}

struct FakeOpenAiServer::State {
  int listen_fd = -1;
  SSL_CTX* tls = nullptr;
  bool record_bodies = true;
  std::thread acceptor;

  mutable std::mutex mu;
  std::condition_variable stopping_cv;
  bool stopping = false;                                       // guarded by mu
  std::set<int> open_fds;                                      // guarded by mu
  std::vector<std::thread> connections;                        // guarded by mu
  std::deque<FakeReply> queue;                                 // guarded by mu
  std::function<FakeReply(const RecordedRequest&)> handler;    // guarded by mu
  std::vector<RecordedRequest> requests;                       // guarded by mu
  int in_flight = 0;                                           // guarded by mu
  int max_in_flight = 0;                                       // guarded by mu
  int accepted = 0;                                            // guarded by mu

  ~State() {
    if (tls != nullptr) SSL_CTX_free(tls);
  }

  void Accept() {
    while (true) {
      int fd = ::accept(listen_fd, nullptr, nullptr);
      std::lock_guard<std::mutex> lock(mu);
      if (stopping) {
        if (fd >= 0) ::close(fd);
        return;
      }
      if (fd < 0) continue;
      int one = 1;
      setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
      ++accepted;
      open_fds.insert(fd);
      connections.emplace_back([this, fd] { Serve(fd); });
    }
  }

  // Waits for `delay` unless the server stops first; false when it stopped.
  bool Sleep(absl::Duration delay) {
    std::unique_lock<std::mutex> lock(mu);
    return !stopping_cv.wait_for(lock, absl::ToChronoNanoseconds(delay), [this] { return stopping; });
  }

  FakeReply Next(RecordedRequest request) {
    std::function<FakeReply(const RecordedRequest&)> answer;
    {
      std::lock_guard<std::mutex> lock(mu);
      max_in_flight = std::max(max_in_flight, ++in_flight);
      if (!queue.empty()) {
        FakeReply reply = std::move(queue.front());
        queue.pop_front();
        requests.push_back(std::move(request));
        return reply;
      }
      answer = handler;
    }
    // Outside the lock: a handler may call the server's accessors.
    FakeReply reply = answer ? answer(request) : FakeReply::Completion("{}");
    std::lock_guard<std::mutex> lock(mu);
    requests.push_back(std::move(request));
    return reply;
  }

  void Serve(int fd) {
    SSL* ssl = nullptr;
    if (tls != nullptr) {
      ssl = SSL_new(tls);
      SSL_set_fd(ssl, fd);
      if (SSL_accept(ssl) <= 0) {  // e.g. the client refused the certificate
        SSL_free(ssl);
        ssl = nullptr;
        Close(fd);
        return;
      }
    }
    {
      Stream stream(fd, ssl);
      ServeRequests(stream);
    }
    Close(fd);
  }

  void Close(int fd) {
    {
      std::lock_guard<std::mutex> lock(mu);
      open_fds.erase(fd);
    }
    ::close(fd);
  }

  void ServeRequests(Stream& stream) {
    std::string buffer;
    char chunk[64 << 10];
    while (true) {
      size_t header_end;
      while ((header_end = buffer.find("\r\n\r\n")) == std::string::npos) {
        if (buffer.size() > kMaxHeaderBytes) return;
        size_t n = stream.Read(chunk, sizeof(chunk));
        if (n == 0) return;
        buffer.append(chunk, n);
      }
      RecordedRequest request;
      request.received = absl::Now();
      std::vector<std::string> lines = absl::StrSplit(buffer.substr(0, header_end), "\r\n");
      std::vector<std::string> request_line = absl::StrSplit(lines[0], ' ');
      if (request_line.size() != 3) return;
      request.method = request_line[0];
      request.path = request_line[1];
      for (size_t i = 1; i < lines.size(); ++i) {
        size_t colon = lines[i].find(':');
        if (colon == std::string::npos) return;
        request.headers[absl::AsciiStrToLower(lines[i].substr(0, colon))] =
            std::string(absl::StripAsciiWhitespace(lines[i].substr(colon + 1)));
      }
      buffer.erase(0, header_end + 4);
      size_t length = 0;
      if (!request.Header("content-length").empty() && !absl::SimpleAtoi(request.Header("content-length"), &length)) {
        return;
      }
      if (length > kMaxBodyBytes) return;
      if (absl::EqualsIgnoreCase(request.Header("expect"), "100-continue") &&
          !stream.Write("HTTP/1.1 100 Continue\r\n\r\n")) {
        return;
      }
      while (buffer.size() < length) {
        size_t n = stream.Read(chunk, sizeof(chunk));
        if (n == 0) return;
        buffer.append(chunk, n);
      }
      if (record_bodies) request.body = buffer.substr(0, length);
      buffer.erase(0, length);
      const bool client_closes = absl::EqualsIgnoreCase(request.Header("connection"), "close");

      FakeReply reply = Next(std::move(request));
      bool alive = Sleep(reply.delay) && !reply.close_connection;
      if (alive) {
        std::string response = absl::StrCat("HTTP/1.1 ", reply.status, " ", Reason(reply.status),
                                            "\r\nContent-Type: application/json\r\nContent-Length: ", reply.body.size(),
                                            "\r\n");
        for (const auto& [name, value] : reply.headers) absl::StrAppend(&response, name, ": ", value, "\r\n");
        absl::StrAppend(&response, "\r\n", reply.body);
        alive = stream.Write(response);
      }
      {
        std::lock_guard<std::mutex> lock(mu);
        --in_flight;
      }
      if (!alive || client_closes) return;
    }
  }
};

absl::StatusOr<std::unique_ptr<FakeOpenAiServer>> FakeOpenAiServer::Start(const Options& options) {
  // Writes to a connection the client already dropped must fail, not kill the test with SIGPIPE
  // (OpenSSL writes with write(2), which has no MSG_NOSIGNAL).
  std::signal(SIGPIPE, SIG_IGN);
  auto state = std::make_shared<State>();
  state->record_bodies = options.record_bodies;
  const bool tls = !options.tls_cert_file.empty();
  if (tls) {
    state->tls = SSL_CTX_new(TLS_server_method());
    if (state->tls == nullptr ||
        SSL_CTX_use_certificate_chain_file(state->tls, options.tls_cert_file.c_str()) != 1 ||
        SSL_CTX_use_PrivateKey_file(state->tls, options.tls_key_file.c_str(), SSL_FILETYPE_PEM) != 1 ||
        SSL_CTX_check_private_key(state->tls) != 1) {
      char error[256];
      ERR_error_string_n(ERR_get_error(), error, sizeof(error));
      return absl::InvalidArgumentError(absl::StrCat("fake server TLS setup: ", error));
    }
  }
  state->listen_fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (state->listen_fd < 0) return absl::InternalError(absl::StrCat("socket: ", std::strerror(errno)));
  int one = 1;
  setsockopt(state->listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  socklen_t size = sizeof(address);
  if (::bind(state->listen_fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0 ||
      ::listen(state->listen_fd, 128) != 0 ||
      ::getsockname(state->listen_fd, reinterpret_cast<sockaddr*>(&address), &size) != 0) {
    std::string error = std::strerror(errno);
    ::close(state->listen_fd);
    return absl::InternalError(absl::StrCat("listen on 127.0.0.1: ", error));
  }
  State* raw = state.get();
  state->acceptor = std::thread([raw] { raw->Accept(); });
  return std::unique_ptr<FakeOpenAiServer>(new FakeOpenAiServer(std::move(state), ntohs(address.sin_port), tls));
}

FakeOpenAiServer::FakeOpenAiServer(std::shared_ptr<State> state, int port, bool tls)
    : state_(std::move(state)), port_(port), tls_(tls) {}

FakeOpenAiServer::~FakeOpenAiServer() {
  std::vector<std::thread> connections;
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->stopping = true;
    // shutdown() wakes threads blocked in accept() and recv(); the owners close the descriptors.
    ::shutdown(state_->listen_fd, SHUT_RDWR);
    for (int fd : state_->open_fds) ::shutdown(fd, SHUT_RDWR);
  }
  state_->stopping_cv.notify_all();
  state_->acceptor.join();
  ::close(state_->listen_fd);
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    connections.swap(state_->connections);
  }
  for (std::thread& thread : connections) thread.join();
}

std::string FakeOpenAiServer::base_url() const {
  return absl::StrCat(tls_ ? "https" : "http", "://127.0.0.1:", port_, "/v1");
}

void FakeOpenAiServer::Enqueue(FakeReply reply) {
  std::lock_guard<std::mutex> lock(state_->mu);
  state_->queue.push_back(std::move(reply));
}

void FakeOpenAiServer::SetHandler(std::function<FakeReply(const RecordedRequest&)> handler) {
  std::lock_guard<std::mutex> lock(state_->mu);
  state_->handler = std::move(handler);
}

std::vector<RecordedRequest> FakeOpenAiServer::requests() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->requests;
}

size_t FakeOpenAiServer::request_count() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->requests.size();
}

int FakeOpenAiServer::max_concurrent_requests() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->max_in_flight;
}

int FakeOpenAiServer::connections_accepted() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->accepted;
}

}  // namespace sitenav::testing
