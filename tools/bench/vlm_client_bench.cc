// What the VLM proxy adds to a decide-actions call (issue 5 "Done when": under 20 ms median for 20
// frames of 1280x720, and 50 concurrent calls without errors), against the loopback fake server
// answering instantly. Two layers:
//   transport  OpenAiClient alone: base64 and request body, HTTP over loopback, the reply's JSON
//              extraction and schema validation;
//   service    the whole proxy: a DecideActions RPC from a gRPC client through a real gRPC server on
//              loopback to VlmServiceImpl (request digest with image hashes, prompt rendering, the
//              transport, call record, metrics, ring of recent calls) and back; once without and once
//              with the JSONL trace file.
// Medians are over several runs of --calls calls each (the median of the runs' medians).
//
//   build/bin/vlm_client_bench [--calls=N] [--runs=N]
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include "absl/time/time.h"
#include "common/client.h"
#include "grpcpp/client_context.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "prometheus/registry.h"
#include "services/vlm_proxy/json_extract.h"
#include "services/vlm_proxy/openai_client.h"
#include "services/vlm_proxy/prompts.h"
#include "services/vlm_proxy/vlm_service.h"
#include "tests/support/fake_openai_server.h"
#include "tests/support/in_process_server.h"

namespace {

using Clock = std::chrono::steady_clock;
using sitenav::vlm::ChatMessage;
using sitenav::vlm::ChatRequest;

double Percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * v.size()))];
}

// A 1280x720 camera-like frame (gradients, edges, sensor noise) as JPEG at quality 85.
std::string Frame(int index) {
  cv::Mat image(720, 1280, CV_8UC3);
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      image.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uchar>((x / 5 + index * 7) % 256),
                                            static_cast<uchar>((y / 3) % 256), static_cast<uchar>((x + y) / 8 % 256));
    }
  }
  for (int i = 0; i < 12; ++i) {
    cv::rectangle(image, cv::Rect(60 + i * 97, 80 + (i * 53 + index * 11) % 400, 70, 160),
                  cv::Scalar(30 * i % 255, 200, 90), cv::FILLED);
  }
  cv::Mat noise(image.size(), image.type());
  cv::randn(noise, cv::Scalar::all(0), cv::Scalar::all(12));
  image += noise;
  std::vector<uchar> jpeg;
  cv::imencode(".jpg", image, jpeg, {cv::IMWRITE_JPEG_QUALITY, 85});
  return std::string(jpeg.begin(), jpeg.end());
}

const char kSchema[] = R"({"type": "object", "required": ["actions", "done", "rationale"], "properties": {
  "actions": {"type": "array", "maxItems": 2,
              "items": {"enum": ["move_forward", "turn_left", "turn_right", "stop"]}},
  "done": {"type": "boolean"}, "rationale": {"type": "string"}}})";

double Ms(Clock::time_point since) { return std::chrono::duration<double, std::milli>(Clock::now() - since).count(); }

// Median over `runs` runs of `calls` timed calls each: {median of the run medians, p90 of all calls}.
template <typename Call>
std::pair<double, double> Measure(int runs, int calls, const Call& call, bool* failed) {
  std::vector<double> medians;
  std::vector<double> all;
  for (int r = 0; r < runs; ++r) {
    std::vector<double> ms;
    for (int i = 0; i < calls; ++i) {
      const auto start = Clock::now();
      if (!call()) *failed = true;
      ms.push_back(Ms(start));
    }
    medians.push_back(Percentile(ms, 0.5));
    all.insert(all.end(), ms.begin(), ms.end());
  }
  return {Percentile(medians, 0.5), Percentile(all, 0.9)};
}

// The seed 000 decide-actions request: m = 20 frames (JPEG, as the simulator sends them), omega = 10
// memory entries, L = 2.
sitenav::v1::DecideActionsRequest DecideRequest(const std::vector<std::string>& frames) {
  sitenav::v1::DecideActionsRequest request;
  for (const std::string& jpeg : frames) {
    sitenav::v1::Image* frame = request.add_frames();
    frame->set_encoding(sitenav::v1::IMAGE_ENCODING_JPEG);
    frame->set_width_px(1280);
    frame->set_height_px(720);
    frame->set_data(jpeg);
  }
  request.mutable_subtask()->set_text("Turn left to face door D12 and walk through it into hallway H105.");
  for (int i = 0; i < 10; ++i) request.add_memory("Moved forward 0.3 m along the corridor; the door is ahead-left.");
  for (auto a : {sitenav::v1::ACTION_MOVE_FORWARD, sitenav::v1::ACTION_TURN_LEFT, sitenav::v1::ACTION_TURN_RIGHT,
                 sitenav::v1::ACTION_STOP}) {
    request.mutable_action_space()->add_allowed_actions(a);
  }
  request.set_max_actions(2);
  return request;
}

// The whole proxy in process behind a real gRPC server, its backend the fake server.
struct ServiceUnderTest {
  ServiceUnderTest(const std::string& base_url, const std::string& trace_path)
      : registry(std::make_shared<prometheus::Registry>()) {
    sitenav::vlm::VlmServiceOptions options;
    options.prompt_dir = sitenav::vlm::DefaultPromptDir();
    options.base_url = base_url;
    options.model = "qwen3-vl-8b-instruct";
    options.api_key_env = "";
    options.trace_path = trace_path;
    service = std::make_unique<sitenav::vlm::VlmServiceImpl>(options, registry.get());
    if (absl::Status opened = service->Open(); !opened.ok()) {
      std::fprintf(stderr, "service: %s\n", opened.ToString().c_str());
      std::exit(1);
    }
    server = std::make_unique<sitenav::testing::InProcessServer>(std::vector<grpc::Service*>{service.get()});
    stub = sitenav::v1::VlmService::NewStub(server->channel());
  }

  // One call; false (and a message) on an error or a fallback, which would hide one.
  bool Call(const sitenav::v1::DecideActionsRequest& request, size_t min_actions = 2) const {
    grpc::ClientContext context;
    sitenav::SetDeadline(context, absl::Seconds(60));
    sitenav::v1::DecideActionsResponse response;
    grpc::Status status = stub->DecideActions(&context, request, &response);
    if (!status.ok() || response.call().outcome() == sitenav::v1::VLM_OUTCOME_FALLBACK) {
      std::fprintf(stderr, "service call failed: %s %s\n", status.error_message().c_str(),
                   response.call().detail().c_str());
      return false;
    }
    return static_cast<size_t>(response.actions_size()) >= min_actions;
  }

  std::shared_ptr<prometheus::Registry> registry;
  std::unique_ptr<sitenav::vlm::VlmServiceImpl> service;
  std::unique_ptr<sitenav::testing::InProcessServer> server;
  std::unique_ptr<sitenav::v1::VlmService::Stub> stub;
};

// 50 calls at once: {errors, wall ms, per-call median ms, per-call max ms}.
template <typename Call>
std::vector<double> Concurrent(int count, const Call& call) {
  std::atomic<int> failures{0};
  std::vector<double> ms(count);
  std::vector<std::thread> threads;
  const auto start = Clock::now();
  for (int i = 0; i < count; ++i) {
    threads.emplace_back([&, i] {
      const auto t0 = Clock::now();
      if (!call()) ++failures;
      ms[i] = Ms(t0);
    });
  }
  for (std::thread& t : threads) t.join();
  return {static_cast<double>(failures.load()), Ms(start), Percentile(ms, 0.5), Percentile(ms, 1.0)};
}

}  // namespace

int main(int argc, char** argv) {
  int calls = 20;
  int runs = 5;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--calls=", 8) == 0) calls = std::max(1, std::atoi(argv[i] + 8));
    if (std::strncmp(argv[i], "--runs=", 7) == 0) runs = std::max(1, std::atoi(argv[i] + 7));
  }
  constexpr double kTargetMs = 20;  // issue 5
  sitenav::testing::FakeOpenAiServer::Options server_options;
  server_options.record_bodies = false;
  auto server = sitenav::testing::FakeOpenAiServer::Start(server_options);
  if (!server.ok()) {
    std::fprintf(stderr, "fake server: %s\n", server.status().ToString().c_str());
    return 1;
  }
  const std::string answer =
      "```json\n{\"actions\": [\"move_forward\", \"turn_left\"], \"done\": false, \"rationale\": \"door ahead\"}\n```";
  (*server)->SetHandler([&](const sitenav::testing::RecordedRequest&) {
    return sitenav::testing::FakeReply::Completion(answer);
  });

  sitenav::vlm::OpenAiClientOptions options;
  options.base_url = (*server)->base_url();
  options.model = "qwen3-vl-8b-instruct";
  options.use_proxy_env = false;
  options.max_concurrency = 64;
  auto client = sitenav::vlm::OpenAiClient::Create(options);
  if (!client.ok()) {
    std::fprintf(stderr, "client: %s\n", client.status().ToString().c_str());
    return 1;
  }
  std::vector<std::string> frames;
  size_t frame_bytes = 0;
  for (int i = 0; i < 20; ++i) {
    frames.push_back(Frame(i));
    frame_bytes += frames.back().size();
  }
  ChatRequest request;
  request.messages = {ChatMessage::System(std::string(3000, 'p')),
                      ChatMessage::User("Sub-task: go through the door on the left.", frames)};
  const nlohmann::json schema = nlohmann::json::parse(kSchema);

  // One call as the task layer will make it: send, then extract and validate the answer.
  auto call = [&]() -> bool {
    auto reply = (*client)->Complete(request, nullptr);
    if (!reply.ok()) {
      std::fprintf(stderr, "call failed: %s\n", reply.status().ToString().c_str());
      return false;
    }
    auto parsed = sitenav::vlm::ExtractJsonObject(reply->text);
    return parsed.ok() && sitenav::vlm::ValidateSchema(parsed->value, schema).ok();
  };

  bool failed = false;
  for (int i = 0; i < 3; ++i) call();  // warm the connection
  const auto [transport_ms, transport_p90] = Measure(runs, calls, call, &failed);
  std::printf("transport: decide-actions call, 20 frames 1280x720 (%.1f kB JPEG each, %.1f MB request): "
              "median %.2f ms, p90 %.2f ms (%d runs x %d calls)\n",
              frame_bytes / 20.0 / 1024.0, frame_bytes * 4.0 / 3.0 / 1e6, transport_ms, transport_p90, runs, calls);

  constexpr int kConcurrent = 50;
  std::vector<double> burst = Concurrent(kConcurrent, call);
  std::printf("transport: %d concurrent calls: %.0f errors, wall %.1f ms, per call median %.1f ms, max %.1f ms, "
              "server saw at most %d at once\n",
              kConcurrent, burst[0], burst[1], burst[2], burst[3], (*server)->max_concurrent_requests());
  failed = failed || burst[0] > 0;

  // The whole proxy, through gRPC.
  const sitenav::v1::DecideActionsRequest decide = DecideRequest(frames);
  {
    // The same RPC answered by the baseline: gRPC transfer, request digest and call record, no model.
    ServiceUnderTest service((*server)->base_url(), "");
    sitenav::v1::DecideActionsRequest to_baseline = decide;
    to_baseline.mutable_options()->set_backend("baseline");
    auto rpc = [&] { return service.Call(to_baseline, 1); };
    for (int i = 0; i < 3; ++i) rpc();
    const auto [baseline_ms, baseline_p90] = Measure(runs, calls, rpc, &failed);
    std::printf("service, baseline backend (gRPC, digest, record; no model): median %.2f ms, p90 %.2f ms\n",
                baseline_ms, baseline_p90);
  }
  const std::string trace_path = "/tmp/vlm_client_bench_trace." + std::to_string(::getpid()) + ".jsonl";
  for (const bool traced : {false, true}) {
    ServiceUnderTest service((*server)->base_url(), traced ? trace_path : "");
    auto rpc = [&] { return service.Call(decide); };
    for (int i = 0; i < 3; ++i) rpc();
    const auto [service_ms, service_p90] = Measure(runs, calls, rpc, &failed);
    std::printf("service%s: DecideActions RPC, 20 frames 1280x720: median %.2f ms, p90 %.2f ms (%d runs x %d calls); "
                "%.2fx the %.0f ms target; the proxy's own work beyond the transport: %.2f ms\n",
                traced ? " with trace file" : "", service_ms, service_p90, runs, calls, service_ms / kTargetMs,
                kTargetMs, service_ms - transport_ms);
    burst = Concurrent(kConcurrent, rpc);
    std::printf("service%s: %d concurrent DecideActions RPCs: %.0f errors, wall %.1f ms, per call median %.1f ms, "
                "max %.1f ms\n",
                traced ? " with trace file" : "", kConcurrent, burst[0], burst[1], burst[2], burst[3]);
    failed = failed || burst[0] > 0;
  }
  std::remove(trace_path.c_str());
  return failed ? 1 : 0;
}
