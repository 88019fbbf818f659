// The VLM proxy's call trace: what each task call asked and got, for debugging, datasets and replay.
//
//   RequestDigest digest = DigestRequest(*request);          // request JSON with image hashes, its SHA-256
//   SITENAV_ASSIGN_OR_RETURN(auto log, CallLog::Open({.path = "/var/lib/sitenav/vlm/calls.jsonl"}));
//   log->Record(entry);                                      // the in-memory ring, and one line of the file
//   SITENAV_ASSIGN_OR_RETURN(auto replay, ReplayTrace::Load("calls.jsonl"));
//   std::shared_ptr<const TraceEntry> recorded = replay->Next(v1::VLM_TASK_DECIDE_ACTIONS, digest.sha256);
//
// Trace file: JSON Lines, one object per call, written whole and flushed per line by one writer (calls
// never interleave or lose lines):
//   {"call_id": "...",              the call's id (VlmCallInfo.call_id)
//    "info": {...},                 VlmCallInfo as proto JSON (field names as in the .proto): task,
//                                   backend_name/kind, model, template_id/version, rendered_prompt (images
//                                   as "<image sha256=...>"), image_sha256, start_time_unix_s, latency_s,
//                                   tokens, attempts, cache_hit, outcome, fallback_reason, detail
//    "episode_id": "...", "step_index": 7,
//    "request_sha256": "...",       SHA-256 of "request" as written (the replay key, with the task)
//    "request": {...},              the request's set fields by proto name, the data of every image (and
//                                   any other bytes field) replaced by {"bytes": size, "sha256": hex}:
//                                   no image data
//    "raw_response": "...",         the model's last reply text ("" for the baseline)
//    "parsed": {...} | null,        the validated answer; null on fallback and for the baseline (whose
//                                   answer is in "response")
//    "extraction_fixes": [...],     what ExtractJsonObject repaired in it (json_extract.h kFix* names)
//    "response": {...}}             the task's response message as proto JSON, without `call`
// API keys never reach the trace: requests do not carry them and backends do not echo them.
#ifndef SITENAV_SERVICES_VLM_PROXY_CALL_TRACE_H_
#define SITENAV_SERVICES_VLM_PROXY_CALL_TRACE_H_

#include <cstdint>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "nlohmann/json.hpp"
#include "sitenav/v1/vlm.pb.h"

namespace sitenav::vlm {

// A task request as the trace records it.
struct RequestDigest {
  // The request's set fields by proto name (enums by name), every bytes field (the data of each
  // sitenav.v1.Image) replaced by {"bytes": size, "sha256": hex}. The VlmCallOptions fields
  // that do not change the answer (backend, cache, include_rendered_prompt, episode_id, step_index) are
  // left out, so a replay through another backend, episode or cache policy finds the same key.
  nlohmann::json json;
  // SHA-256 (hex) of json.dump().
  std::string sha256;
  // The hash of each bytes field, by the address of its value inside the request: lets the service reuse
  // the hash of an image it passes on unchanged. Valid while the request is.
  std::unordered_map<const std::string*, std::string> bytes_sha256;
};

// Describes `request` (any task request message). Thread-safe.
RequestDigest DigestRequest(const google::protobuf::Message& request);

// One recorded call.
struct TraceEntry {
  // info (rendered prompt always filled), raw_response, parsed_json, episode_id, step_index;
  // request_json is filled from `request` when asked for (TraceEntry::ToProto).
  v1::VlmCallTrace trace;
  std::string request_sha256;
  nlohmann::json request;
  std::vector<std::string> extraction_fixes;
  // The task response without `call`, as proto JSON.
  std::string response_json;

  // The trace as served by ListVlmCalls / GetVlmCall; request_json and raw_response only with `raw`.
  v1::VlmCallTrace ToProto(bool raw) const;
};

// `message` as proto JSON with the .proto's field names (the trace's form of messages).
std::string ProtoJson(const google::protobuf::Message& message);

// The trace file line of `entry` (no newline).
std::string TraceLine(const TraceEntry& entry);
// Reads a trace file line; INVALID_ARGUMENT naming the member that is missing or malformed.
absl::StatusOr<TraceEntry> ParseTraceLine(std::string_view line);

// The recent calls (a ring) and, when a path is given, the trace file. Thread-safe.
class CallLog {
 public:
  struct Options {
    // Calls kept in memory for ListVlmCalls / GetVlmCall; at least 1.
    size_t capacity = 500;
    // Trace file appended to (created with its folder when missing); empty = no file.
    std::filesystem::path path;
  };

  // UNAVAILABLE naming the path when the trace file cannot be opened for appending.
  static absl::StatusOr<std::unique_ptr<CallLog>> Open(const Options& options);
  ~CallLog();
  CallLog(const CallLog&) = delete;
  CallLog& operator=(const CallLog&) = delete;

  // Keeps `entry` in the ring (the oldest leaves when it is full) and appends its line to the file. A
  // failed write is counted (write_errors) and logged once; the call itself is not failed.
  void Record(TraceEntry entry);

  // ListVlmCalls: newest first, filtered, paged. INVALID_ARGUMENT naming page_size or page_token.
  absl::Status List(const v1::ListVlmCallsRequest& request, v1::ListVlmCallsResponse* response) const;
  // GetVlmCall: INVALID_ARGUMENT for an empty id, NOT_FOUND when the call is not (or no longer) kept.
  absl::StatusOr<v1::VlmCallTrace> Get(std::string_view call_id) const;

  // Lines that could not be written.
  uint64_t write_errors() const;
  const std::filesystem::path& path() const { return options_.path; }

 private:
  explicit CallLog(Options options) : options_(std::move(options)) {}

  struct Kept {
    uint64_t sequence;
    std::shared_ptr<const TraceEntry> entry;
  };
  const Options options_;
  mutable std::mutex ring_mutex_;
  std::deque<Kept> ring_;  // oldest first
  uint64_t next_sequence_ = 1;
  mutable std::mutex file_mutex_;  // one writer: whole lines, in order
  std::FILE* file_ = nullptr;
  uint64_t write_errors_ = 0;
};

// A trace file loaded for the `replay` backend. Thread-safe.
class ReplayTrace {
 public:
  // Reads every line of `path`: NOT_FOUND for a missing file, INVALID_ARGUMENT naming the line for one
  // that is not a trace entry (a last line cut without its newline, as a killed writer leaves it, is
  // skipped).
  static absl::StatusOr<std::unique_ptr<ReplayTrace>> Load(const std::filesystem::path& path);

  // The recorded call of `task` with request hash `request_sha256`, or null. Repeated identical requests
  // get the recorded calls in recorded order (so sampled answers replay as they came); past the last
  // one, the last repeats.
  std::shared_ptr<const TraceEntry> Next(v1::VlmTask task, const std::string& request_sha256);

  size_t size() const { return size_; }
  const std::filesystem::path& path() const { return path_; }

 private:
  struct Recorded {
    std::vector<std::shared_ptr<const TraceEntry>> entries;
    size_t next = 0;
  };
  std::filesystem::path path_;
  size_t size_ = 0;
  std::mutex mutex_;
  std::map<std::pair<int, std::string>, Recorded> calls_;
};

}  // namespace sitenav::vlm

#endif  // SITENAV_SERVICES_VLM_PROXY_CALL_TRACE_H_
