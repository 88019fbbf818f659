// The orchestrator's overhead per episode step over loopback gRPC (issue 9 target: under 15 ms median at
// 640x480 with mapping on). Starts the real sitenav-bim (sample building ingested), sitenav-sim,
// sitenav-mapping and sitenav-vlm (baseline backend) binaries, then runs ObjectNav episodes in-process with
// EpisodeRunner on the objectnav_agent profile (one RGB-D 640x480 camera; seed 001's clutter, layout
// seed 1) with the frontier agent and the value-map agent (semantic relevance; it asks the VLM once, sees
// the baseline and stops).
//
// A step is the wall time between two consecutive step events of an episode: the policy's decision
// (GetFrontiers, navmesh GetShortestPath, UpdateValueMap for the value-map agent), sim Step (physics,
// depth render of the navigation camera, ground truth, encoding), the runner's GeodesicDistance for the
// metrics, mapping IntegrateDepth of the depth frame, the detector, every proto copy and gRPC round trip.
// The step's VLM latency (its vlm_call.latency_s) is subtracted. The first step of each episode (its
// interval includes session creation) is left out. A client interceptor gives the per-RPC breakdown and
// splits each step into the runner thread's own RPCs, its waits for the background calls (the previous
// frame's value updates and IntegrateDepth) and the rest (the orchestrator's own work).
//
// Measured (Release, defaults, the 2-core VM otherwise idle, two invocations): 12.1 and 11.4 ms median
// (0.80x / 0.76x the target), mean 15.0-16.6 ms, p90 23-25 ms. Map-writing is in the
// background (services/orchestrator/call_queue.h), so most steps are the runner's own RPCs (sim Step
// 7-8 ms, GetGeodesicDistance 0.8, GetShortestPath 0.5); the frontier refreshes (every 4th step) are the
// slow tail. Before the queue, jemalloc and the run-wise visible-instance scan: 16.1 ms median idle, 22 ms
// at load 4-5. The last table splits the map-reading steps from the others and gives the spread.
//
//   build/bin/orchestrator_step_bench [--episodes=N] [--runs=N] [--max_steps=N]   (defaults 3, 3, 150)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "grpcpp/create_channel.h"
#include "grpcpp/support/client_interceptor.h"
#include "services/orchestrator/episode_runner.h"
#include "services/orchestrator/sample_building_testing.h"
#include "tests/support/service_process.h"

namespace {

namespace v1 = sitenav::v1;
namespace orch = sitenav::orchestrator;
using sitenav::testing::ServiceProcess;
using Clock = std::chrono::steady_clock;

constexpr double kTargetMs = 15.0;
// Start of the episodes (the corridor of the sample building's ground floor, as the object-search test).
constexpr double kStartX = 4.0, kStartY = 7.5;

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * v.size()))];
}

// One RPC as the client saw it.
struct CallSpan {
  std::thread::id thread;
  Clock::time_point start, end;
  bool reads_map;  // GetFrontiers or GetValueMap: waits for the queued map writes first
};

// Wall time spent in each RPC method, and when each call ran.
struct RpcTimes {
  std::mutex mutex;
  std::map<std::string, std::vector<double>> ms;  // method -> each call's ms
  std::vector<CallSpan> spans;
};

using Spans = std::vector<std::pair<Clock::time_point, Clock::time_point>>;

// The union of `spans` clipped to [from, to], sorted and disjoint.
Spans Merge(Spans spans, Clock::time_point from, Clock::time_point to) {
  Spans out;
  std::sort(spans.begin(), spans.end());
  for (auto [a, b] : spans) {
    a = std::max(a, from);
    b = std::min(b, to);
    if (a >= b) continue;
    if (!out.empty() && a <= out.back().second) {
      out.back().second = std::max(out.back().second, b);
    } else {
      out.push_back({a, b});
    }
  }
  return out;
}

double Length(const Spans& spans) {
  double ms = 0.0;
  for (const auto& [a, b] : spans) ms += Ms(b - a);
  return ms;
}

// Length of the parts of `a` not covered by `b` (both from Merge).
double LengthOutside(const Spans& a, const Spans& b) {
  double covered = 0.0;
  for (const auto& [a0, a1] : a) {
    for (const auto& [b0, b1] : b) {
      const auto lo = std::max(a0, b0), hi = std::min(a1, b1);
      if (lo < hi) covered += Ms(hi - lo);
    }
  }
  return Length(a) - covered;
}

class TimingInterceptor final : public grpc::experimental::Interceptor {
 public:
  TimingInterceptor(RpcTimes* times, std::string method) : times_(times), method_(std::move(method)) {}
  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    using grpc::experimental::InterceptionHookPoints;
    if (methods->QueryInterceptionHookPoint(InterceptionHookPoints::PRE_SEND_INITIAL_METADATA)) start_ = Clock::now();
    if (methods->QueryInterceptionHookPoint(InterceptionHookPoints::POST_RECV_STATUS)) {
      const Clock::time_point end = Clock::now();
      std::lock_guard<std::mutex> lock(times_->mutex);
      times_->ms[method_].push_back(Ms(end - start_));
      const bool reads_map = method_ == "MappingService/GetFrontiers" || method_ == "MappingService/GetValueMap";
      times_->spans.push_back({std::this_thread::get_id(), start_, end, reads_map});
    }
    methods->Proceed();
  }

 private:
  RpcTimes* times_;
  std::string method_;
  Clock::time_point start_;
};

class TimingFactory final : public grpc::experimental::ClientInterceptorFactoryInterface {
 public:
  explicit TimingFactory(RpcTimes* times) : times_(times) {}
  grpc::experimental::Interceptor* CreateClientInterceptor(grpc::experimental::ClientRpcInfo* info) override {
    std::string method = info->method();
    method = method.substr(method.rfind('.') + 1);  // "/sitenav.v1.SimService/Step" -> "SimService/Step"
    return new TimingInterceptor(times_, method);
  }

 private:
  RpcTimes* times_;
};

std::shared_ptr<grpc::Channel> TimedChannel(const ServiceProcess& process, RpcTimes* times) {
  std::vector<std::unique_ptr<grpc::experimental::ClientInterceptorFactoryInterface>> factories;
  factories.push_back(std::make_unique<TimingFactory>(times));
  return grpc::experimental::CreateCustomChannelWithInterceptors(
      process.grpc_address(), grpc::InsecureChannelCredentials(), grpc::ChannelArguments(), std::move(factories));
}

// Object categories of the cluttered world (no building elements, doors or soft obstacles), sorted.
std::vector<std::string> Categories(v1::SimService::Stub& sim, const std::string& building_id) {
  v1::CreateSimSessionRequest create;
  create.set_session_id("bench-probe");
  create.mutable_world()->set_building_id(building_id);
  create.set_robot_profile_name("objectnav_agent");
  create.mutable_clutter()->set_enabled(true);
  create.mutable_clutter()->set_layout_seed(1);
  v1::CreateSimSessionResponse created;
  grpc::ClientContext c1;
  c1.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(180));
  if (!sim.CreateSimSession(&c1, create, &created).ok()) return {};
  v1::ListObjectInstancesRequest list;
  list.set_session_id("bench-probe");
  v1::ListObjectInstancesResponse instances;
  grpc::ClientContext c2;
  std::set<std::string> names;
  if (sim.ListObjectInstances(&c2, list, &instances).ok()) {
    for (const v1::ObjectInstance& i : instances.instances()) {
      if (i.element().code().empty() && !i.openable() && !i.soft()) names.insert(i.category());
    }
  }
  v1::DeleteSimSessionRequest del;
  del.set_session_id("bench-probe");
  v1::DeleteSimSessionResponse deleted;
  grpc::ClientContext c3;
  (void)sim.DeleteSimSession(&c3, del, &deleted);
  return {names.begin(), names.end()};
}

struct Sample {
  std::vector<double> step_ms;  // overhead per step (VLM latency subtracted)
  double vlm_ms = 0.0;          // VLM latency subtracted
  int episodes = 0, failed = 0;
  // Per step: the runner thread's RPCs, its waits for a background call (IntegrateDepth), and the rest
  // (the orchestrator's own work).
  std::vector<double> serial_rpc_ms, wait_ms, rest_ms;
  // Steps that read the map (a frontier refresh: the runner waits for the queued map writes first) and the
  // others.
  std::vector<double> reading_ms, other_ms;
};

// Runs one episode and appends its steps' overhead to `sample`; `times` has its calls afterwards.
void RunEpisode(const orch::Downstream& services, const std::string& id, const v1::EpisodeSpec& spec,
                const v1::AgentSpec& agent, RpcTimes* times, Sample* sample) {
  Clock::time_point last{};
  bool first = true;
  std::thread::id runner_thread;
  Spans intervals;  // the steps kept
  std::vector<double> vlm;
  orch::EpisodeRunner runner(services, id, spec, agent, {}, [&](v1::EpisodeEvent event) {
    if (!event.has_step()) return;
    const Clock::time_point now = Clock::now();
    runner_thread = std::this_thread::get_id();
    if (!first) {
      const double vlm_ms = 1e3 * event.step().vlm_call().latency_s();
      sample->vlm_ms += vlm_ms;
      sample->step_ms.push_back(Ms(now - last) - vlm_ms);
      intervals.push_back({last, now});
      vlm.push_back(vlm_ms);
    }
    first = false;
    last = now;
  });
  const v1::EpisodeResult result = runner.Run();
  {
    std::lock_guard<std::mutex> lock(times->mutex);
    Spans serial, background;
    for (const CallSpan& c : times->spans) (c.thread == runner_thread ? serial : background).push_back({c.start, c.end});
    for (size_t i = 0; i < intervals.size(); ++i) {
      const auto [from, to] = intervals[i];
      const Spans s = Merge(serial, from, to), b = Merge(background, from, to);
      const double serial_ms = std::max(0.0, Length(s) - vlm[i]), wait_ms = LengthOutside(b, s);
      sample->serial_rpc_ms.push_back(serial_ms);
      sample->wait_ms.push_back(wait_ms);
      sample->rest_ms.push_back(Ms(to - from) - vlm[i] - serial_ms - wait_ms);
      const bool reads = std::any_of(times->spans.begin(), times->spans.end(), [&, from = from, to = to](const CallSpan& c) {
        return c.reads_map && c.start >= from && c.start < to;
      });
      (reads ? sample->reading_ms : sample->other_ms).push_back(Ms(to - from) - vlm[i]);
    }
  }
  ++sample->episodes;
  if (runner.outcome() != v1::EPISODE_STATE_COMPLETED) {
    ++sample->failed;
    std::fprintf(stderr, "orchestrator_step_bench: %s: %s\n", id.c_str(), result.error().message().c_str());
  }
}

}  // namespace

int main(int argc, char** argv) {
  int episodes = 3, runs = 3, max_steps = 150;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--episodes=", 11) == 0) {
      episodes = std::max(1, std::atoi(argv[i] + 11));
    } else if (std::strncmp(argv[i], "--runs=", 7) == 0) {
      runs = std::max(1, std::atoi(argv[i] + 7));
    } else if (std::strncmp(argv[i], "--max_steps=", 12) == 0) {
      max_steps = std::max(2, std::atoi(argv[i] + 12));
    } else {
      std::fprintf(stderr, "usage: %s [--episodes=N] [--runs=N] [--max_steps=N]\n", argv[0]);
      return 2;
    }
  }

  ServiceProcess bim, sim, mapping, vlm;
  auto building_id = orch::StartBimWithSampleBuilding(bim, SITENAV_SAMPLE_BUILDING);
  if (!building_id.ok()) {
    return std::fprintf(stderr, "orchestrator_step_bench: %s\n", std::string(building_id.status().message()).c_str()), 1;
  }
  for (auto [process, binary, args] :
       {std::make_tuple(&sim, "sitenav-sim", std::vector<std::string>{"--bim_addr=" + bim.grpc_address()}),
        std::make_tuple(&mapping, "sitenav-mapping", std::vector<std::string>{}),
        std::make_tuple(&vlm, "sitenav-vlm", std::vector<std::string>{})}) {
    if (const absl::Status started = process->Start(binary, args); !started.ok()) {
      return std::fprintf(stderr, "orchestrator_step_bench: %s: %s\n", binary, process->Stderr().c_str()), 1;
    }
  }

  RpcTimes times;
  orch::Downstream services;
  services.bim = v1::BimService::NewStub(TimedChannel(bim, &times));
  auto sim_stub = v1::SimService::NewStub(orch::ChannelTo(sim));
  services.sim = v1::SimService::NewStub(TimedChannel(sim, &times));
  services.mapping = v1::MappingService::NewStub(TimedChannel(mapping, &times));
  services.vlm = v1::VlmService::NewStub(TimedChannel(vlm, &times));
  const std::vector<std::string> categories = Categories(*sim_stub, *building_id);
  if (categories.empty()) return std::fprintf(stderr, "orchestrator_step_bench: no object category\n"), 1;

  struct Case {
    const char* label;
    v1::AgentKind kind;
  };
  const Case cases[] = {{"frontier", v1::AGENT_KIND_FRONTIER}, {"value_map", v1::AGENT_KIND_VALUE_MAP}};
  std::printf("%-10s %5s %6s %9s %9s %9s %8s %8s\n", "agent", "runs", "steps", "median ms", "p90 ms", "mean ms",
              "vs 15ms", "vlm ms");
  std::vector<double> all_steps;
  size_t total_steps = 0;
  std::map<std::string, std::vector<double>> rpc_ms;
  struct Split {
    const char* label;
    std::vector<double> serial_rpc_ms, wait_ms, rest_ms, reading_ms, other_ms;
  };
  std::vector<Split> splits;
  for (const Case& c : cases) {
    std::vector<double> medians, p90s, steps;
    Split split{c.label, {}, {}, {}, {}, {}};
    double vlm_ms = 0.0;
    int failed = 0;
    for (int run = 0; run < runs; ++run) {
      Sample sample;
      for (int e = 0; e < episodes; ++e) {
        v1::EpisodeSpec spec;
        spec.set_task(v1::TASK_KIND_OBJECT_NAV);
        spec.set_building_id(*building_id);
        spec.set_robot_profile("objectnav_agent");
        spec.mutable_start_position()->set_x_m(kStartX);
        spec.mutable_start_position()->set_y_m(kStartY);
        spec.set_object_category(categories[e % categories.size()]);
        spec.set_seed(3 + e);
        spec.set_max_steps(max_steps);
        spec.mutable_clutter()->set_enabled(true);
        spec.mutable_clutter()->set_layout_seed(1);
        v1::AgentSpec agent;
        agent.set_kind(c.kind);
        agent.mutable_detector()->mutable_rates()->set_miss_rate(0.5);
        {
          std::lock_guard<std::mutex> lock(times.mutex);
          times.ms.clear();
          times.spans.clear();
        }
        const size_t before = sample.step_ms.size();
        RunEpisode(services, std::string(c.label) + "-" + std::to_string(run) + "-" + std::to_string(e), spec, agent,
                   &times, &sample);
        total_steps += sample.step_ms.size() - before + 1;
        std::lock_guard<std::mutex> lock(times.mutex);
        for (auto& [method, v] : times.ms) rpc_ms[method].insert(rpc_ms[method].end(), v.begin(), v.end());
      }
      medians.push_back(Percentile(sample.step_ms, 0.5));
      p90s.push_back(Percentile(sample.step_ms, 0.9));
      steps.insert(steps.end(), sample.step_ms.begin(), sample.step_ms.end());
      for (auto [to, from] : {std::pair{&split.serial_rpc_ms, &sample.serial_rpc_ms}, std::pair{&split.wait_ms, &sample.wait_ms},
                              std::pair{&split.rest_ms, &sample.rest_ms}, std::pair{&split.reading_ms, &sample.reading_ms},
                              std::pair{&split.other_ms, &sample.other_ms}}) {
        to->insert(to->end(), from->begin(), from->end());
      }
      vlm_ms += sample.vlm_ms;
      failed += sample.failed;
    }
    double mean = 0.0;
    for (double s : steps) mean += s;
    mean /= std::max<size_t>(1, steps.size());
    const double median = Percentile(medians, 0.5);
    std::printf("%-10s %5d %6zu %9.2f %9.2f %9.2f %7.2fx %8.1f%s\n", c.label, runs, steps.size(), median,
                Percentile(p90s, 0.5), mean, median / kTargetMs, vlm_ms, failed ? "  (some episodes FAILED)" : "");
    all_steps.insert(all_steps.end(), steps.begin(), steps.end());
    splits.push_back(std::move(split));
  }
  const double median = Percentile(all_steps, 0.5);
  std::printf("all        %5d %6zu %9.2f %9.2f %9s %7.2fx   target under %.0f ms median: %s\n", runs, all_steps.size(),
              median, Percentile(all_steps, 0.9), "", median / kTargetMs, kTargetMs,
              median < kTargetMs ? "met" : "MISSED");

  // Per-RPC breakdown over every episode (session set-up calls included in the counts, not per step).
  std::printf("\n%-32s %8s %10s %10s %12s\n", "rpc (client side, loopback)", "calls", "calls/step", "median ms",
              "ms per step");
  std::vector<std::pair<double, std::string>> order;
  for (const auto& [method, v] : rpc_ms) {
    double sum = 0.0;
    for (double x : v) sum += x;
    order.push_back({sum, method});
  }
  std::sort(order.rbegin(), order.rend());
  for (const auto& [sum, method] : order) {
    const std::vector<double>& v = rpc_ms[method];
    std::printf("%-32s %8zu %10.2f %10.2f %12.2f\n", method.c_str(), v.size(), double(v.size()) / total_steps,
                Percentile(v, 0.5), sum / total_steps);
  }
  // Where a step's time goes on the runner's thread: its own RPCs (sim Step, GeodesicDistance, paths,
  // GetFrontiers ...), waiting for the background calls (the previous frame's value updates and
  // IntegrateDepth), and the rest (the orchestrator's own work: protos, decimation, detector, events).
  std::printf("\n%-10s %16s %22s %14s\n", "agent", "runner RPCs ms", "waiting background ms", "rest ms");
  for (const Split& split : splits) {
    std::printf("%-10s %16.2f %22.2f %14.2f\n", split.label, Percentile(split.serial_rpc_ms, 0.5),
                Percentile(split.wait_ms, 0.5), Percentile(split.rest_ms, 0.5));
  }
  std::printf("(medians per step; they need not add up to the step's median)\n");
  // The step time's spread, and the steps that read the map (frontier refreshes, which wait for the
  // frames' queued map writes and then compute the frontiers) apart from the others.
  std::printf("\n%-10s %8s %8s %8s %8s %8s %8s   %-22s %-22s\n", "agent", "p25 ms", "p50 ms", "p75 ms", "p90 ms",
              "p99 ms", "max ms", "map-reading steps", "other steps");
  for (const Split& split : splits) {
    std::vector<double> all = split.reading_ms;
    all.insert(all.end(), split.other_ms.begin(), split.other_ms.end());
    std::printf("%-10s %8.2f %8.2f %8.2f %8.2f %8.2f %8.2f   %5zu, median %7.2f   %5zu, median %7.2f\n", split.label,
                Percentile(all, 0.25), Percentile(all, 0.5), Percentile(all, 0.75), Percentile(all, 0.9),
                Percentile(all, 0.99), Percentile(all, 1.0), split.reading_ms.size(), Percentile(split.reading_ms, 0.5),
                split.other_ms.size(), Percentile(split.other_ms, 0.5));
  }
  std::printf("\nPer step: wall time between consecutive step events minus the step's VLM latency (first step of "
              "each episode left out); medians of %d runs of %d episodes per agent, at most %d steps each, "
              "objectnav_agent RGB-D 640x480, clutter layout seed 1, mapping on. Release build.\n",
              runs, episodes, max_steps);
  return 0;
}
