#include "common/health_service.h"

#include <utility>

namespace sitenav {

using grpc::health::v1::HealthCheckRequest;
using grpc::health::v1::HealthCheckResponse;

// One Watch stream. Writes the current status, then every change; at most one write is in flight and the
// newest status wins. Lives until OnDone. gRPC may run a reaction inline inside StartWrite or Finish, so
// those are called with no lock held and the object is not touched after them.
class HealthService::Watcher final : public grpc::ServerWriteReactor<HealthCheckResponse> {
 public:
  Watcher(HealthService* health, std::string service) : health_(health), service_(std::move(service)) {}

  void Notify(ServingStatus status) {
    std::unique_lock<std::mutex> lock(mutex_);
    latest_ = status;
    WriteIfChanged(std::move(lock));
  }

  void End(const grpc::Status& status) { FinishOnce(std::unique_lock<std::mutex>(mutex_), status); }

  void OnWriteDone(bool ok) override {
    std::unique_lock<std::mutex> lock(mutex_);
    writing_ = false;
    if (!ok) {
      FinishOnce(std::move(lock), grpc::Status(grpc::StatusCode::CANCELLED, "watch stream broken"));
      return;
    }
    WriteIfChanged(std::move(lock));
  }

  void OnCancel() override { FinishOnce(std::unique_lock<std::mutex>(mutex_), grpc::Status::CANCELLED); }

  void OnDone() override {
    health_->Unregister(this);
    delete this;
  }

  const std::string& service() const { return service_; }

 private:
  void WriteIfChanged(std::unique_lock<std::mutex> lock) {
    if (finished_ || writing_ || (sent_any_ && latest_ == sent_)) return;
    writing_ = true;
    sent_any_ = true;
    sent_ = latest_;
    response_.set_status(sent_);
    lock.unlock();
    StartWrite(&response_);
  }

  void FinishOnce(std::unique_lock<std::mutex> lock, const grpc::Status& status) {
    if (finished_) return;
    finished_ = true;
    lock.unlock();
    Finish(status);
  }

  HealthService* health_;
  const std::string service_;
  std::mutex mutex_;
  HealthCheckResponse response_;                         // the message being written
  ServingStatus latest_ = HealthCheckResponse::UNKNOWN;  // guarded by mutex_
  ServingStatus sent_ = HealthCheckResponse::UNKNOWN;    // guarded by mutex_
  bool sent_any_ = false;                                // guarded by mutex_
  bool writing_ = false;                                 // guarded by mutex_
  bool finished_ = false;                                // guarded by mutex_
};

HealthService::HealthService(const std::vector<std::string>& services) {
  status_[""] = HealthCheckResponse::NOT_SERVING;
  for (const std::string& name : services) status_[name] = HealthCheckResponse::NOT_SERVING;
}

HealthService::~HealthService() = default;

HealthService::ServingStatus HealthService::StatusLocked(const std::string& service) const {
  auto it = status_.find(service);
  return it == status_.end() ? HealthCheckResponse::SERVICE_UNKNOWN : it->second;
}

void HealthService::NotifyAllLocked() {
  // A copy: a watcher may finish, and unregister itself, inside Notify.
  std::set<Watcher*> watchers = watchers_;
  for (Watcher* watcher : watchers) watcher->Notify(StatusLocked(watcher->service()));
}

void HealthService::SetServing(bool serving) {
  std::lock_guard<std::recursive_mutex> lock(mutex_);
  if (draining_) return;
  for (auto& [name, status] : status_) {
    status = serving ? HealthCheckResponse::SERVING : HealthCheckResponse::NOT_SERVING;
  }
  NotifyAllLocked();
}

void HealthService::Drain() {
  std::lock_guard<std::recursive_mutex> lock(mutex_);
  draining_ = true;
  for (auto& [name, status] : status_) status = HealthCheckResponse::NOT_SERVING;
  NotifyAllLocked();
}

void HealthService::EndWatches() {
  std::lock_guard<std::recursive_mutex> lock(mutex_);
  std::set<Watcher*> watchers = watchers_;
  for (Watcher* watcher : watchers) {
    watcher->End(grpc::Status(grpc::StatusCode::UNAVAILABLE, "server is shutting down"));
  }
}

HealthService::ServingStatus HealthService::Status(const std::string& service) const {
  std::lock_guard<std::recursive_mutex> lock(mutex_);
  return StatusLocked(service);
}

grpc::ServerUnaryReactor* HealthService::Check(grpc::CallbackServerContext* context,
                                               const HealthCheckRequest* request, HealthCheckResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  ServingStatus status = Status(request->service());
  if (status == HealthCheckResponse::SERVICE_UNKNOWN) {
    reactor->Finish(grpc::Status(grpc::StatusCode::NOT_FOUND, "unknown service '" + request->service() + "'"));
  } else {
    response->set_status(status);
    reactor->Finish(grpc::Status::OK);
  }
  return reactor;
}

grpc::ServerWriteReactor<HealthCheckResponse>* HealthService::Watch(grpc::CallbackServerContext* /*context*/,
                                                                    const HealthCheckRequest* request) {
  auto* watcher = new Watcher(this, request->service());
  std::lock_guard<std::recursive_mutex> lock(mutex_);
  watchers_.insert(watcher);
  // An unknown service reports SERVICE_UNKNOWN and the stream stays open, as the health protocol says.
  watcher->Notify(StatusLocked(request->service()));
  return watcher;
}

void HealthService::Unregister(Watcher* watcher) {
  std::lock_guard<std::recursive_mutex> lock(mutex_);
  watchers_.erase(watcher);
}

}  // namespace sitenav
