// What the VLM proxy's transport adds to a decide-actions call (issue 5 "Done when": under 20 ms median
// for 20 frames of 1280x720, and 50 concurrent calls without errors), against the loopback fake server
// answering instantly: base64 and request body, HTTP over loopback, the reply's JSON extraction and
// schema validation.
//
//   build/bin/vlm_client_bench [--calls=N]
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

#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "services/vlm_proxy/json_extract.h"
#include "services/vlm_proxy/openai_client.h"
#include "tests/support/fake_openai_server.h"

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

}  // namespace

int main(int argc, char** argv) {
  int calls = 50;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--calls=", 8) == 0) calls = std::max(1, std::atoi(argv[i] + 8));
  }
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

  for (int i = 0; i < 3; ++i) call();  // warm the connection
  std::vector<double> ms;
  for (int i = 0; i < calls; ++i) {
    const auto start = Clock::now();
    if (!call()) return 1;
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  std::printf("decide-actions call, 20 frames 1280x720 (%.1f kB JPEG each, %.1f MB request): median %.2f ms, "
              "p90 %.2f ms over %d calls\n",
              frame_bytes / 20.0 / 1024.0, frame_bytes * 4.0 / 3.0 / 1e6, Percentile(ms, 0.5), Percentile(ms, 0.9),
              calls);

  constexpr int kConcurrent = 50;
  std::atomic<int> failures{0};
  std::vector<double> concurrent_ms(kConcurrent);
  std::vector<std::thread> threads;
  const auto start = Clock::now();
  for (int i = 0; i < kConcurrent; ++i) {
    threads.emplace_back([&, i] {
      const auto t0 = Clock::now();
      if (!call()) ++failures;
      concurrent_ms[i] = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    });
  }
  for (std::thread& t : threads) t.join();
  const double wall = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  std::printf("%d concurrent calls: %d errors, wall %.1f ms, per call median %.1f ms, max %.1f ms, "
              "server saw at most %d at once\n",
              kConcurrent, failures.load(), wall, Percentile(concurrent_ms, 0.5), Percentile(concurrent_ms, 1.0),
              (*server)->max_concurrent_requests());
  return failures.load() == 0 ? 0 : 1;
}
