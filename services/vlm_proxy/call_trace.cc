#include "services/vlm_proxy/call_trace.h"

#include <cerrno>
#include <cstring>
#include <system_error>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/file.h"
#include "common/log.h"
#include "common/sha256.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/message.h"
#include "google/protobuf/util/json_util.h"

namespace sitenav::vlm {
namespace {

using google::protobuf::FieldDescriptor;
using google::protobuf::Message;
using google::protobuf::Reflection;
using nlohmann::json;

// Invalid UTF-8 (a model's reply cut mid-character) is replaced, not thrown about.
std::string Dump(const json& value) { return value.dump(-1, ' ', false, json::error_handler_t::replace); }

// VlmCallOptions fields that say how to call, not what to answer.
bool IsVolatileOption(const FieldDescriptor* field) {
  static const char* const kVolatile[] = {"backend", "cache", "include_rendered_prompt", "episode_id", "step_index"};
  if (field->containing_type()->full_name() != "sitenav.v1.VlmCallOptions") return false;
  for (const char* name : kVolatile) {
    if (field->name() == name) return true;
  }
  return false;
}

json MessageJson(const Message& message, RequestDigest* digest);

// One value of `field` (element `index` of a repeated field, or the singular value when index < 0).
json FieldValue(const Message& message, const Reflection& r, const FieldDescriptor* field, int index,
                RequestDigest* digest) {
  const bool rep = index >= 0;
  switch (field->cpp_type()) {
    case FieldDescriptor::CPPTYPE_INT32: return rep ? r.GetRepeatedInt32(message, field, index) : r.GetInt32(message, field);
    case FieldDescriptor::CPPTYPE_INT64: return rep ? r.GetRepeatedInt64(message, field, index) : r.GetInt64(message, field);
    case FieldDescriptor::CPPTYPE_UINT32:
      return rep ? r.GetRepeatedUInt32(message, field, index) : r.GetUInt32(message, field);
    case FieldDescriptor::CPPTYPE_UINT64:
      return rep ? r.GetRepeatedUInt64(message, field, index) : r.GetUInt64(message, field);
    case FieldDescriptor::CPPTYPE_DOUBLE:
      return rep ? r.GetRepeatedDouble(message, field, index) : r.GetDouble(message, field);
    case FieldDescriptor::CPPTYPE_FLOAT: return rep ? r.GetRepeatedFloat(message, field, index) : r.GetFloat(message, field);
    case FieldDescriptor::CPPTYPE_BOOL: return rep ? r.GetRepeatedBool(message, field, index) : r.GetBool(message, field);
    case FieldDescriptor::CPPTYPE_ENUM: {
      const int number = rep ? r.GetRepeatedEnumValue(message, field, index) : r.GetEnumValue(message, field);
      const auto* value = field->enum_type()->FindValueByNumber(number);
      return value != nullptr ? json(value->name()) : json(number);
    }
    case FieldDescriptor::CPPTYPE_STRING: {
      std::string scratch;
      const std::string& text =
          rep ? r.GetRepeatedStringReference(message, field, index, &scratch) : r.GetStringReference(message, field, &scratch);
      // Bytes (image data above all) are replaced by their size and hash: the trace holds no image.
      if (field->type() == FieldDescriptor::TYPE_BYTES) {
        std::string sha = Sha256Hex(text);
        if (&text != &scratch) digest->bytes_sha256.emplace(&text, sha);
        return {{"bytes", text.size()}, {"sha256", std::move(sha)}};
      }
      return text;
    }
    case FieldDescriptor::CPPTYPE_MESSAGE:
      return MessageJson(rep ? r.GetRepeatedMessage(message, field, index) : r.GetMessage(message, field), digest);
  }
  return nullptr;
}

json MessageJson(const Message& message, RequestDigest* digest) {
  const Reflection& r = *message.GetReflection();
  std::vector<const FieldDescriptor*> fields;
  r.ListFields(message, &fields);  // set fields only, by number
  json out = json::object();
  for (const FieldDescriptor* field : fields) {
    if (IsVolatileOption(field)) continue;
    if (field->is_repeated()) {
      json list = json::array();
      for (int i = 0; i < r.FieldSize(message, field); ++i) list.push_back(FieldValue(message, r, field, i, digest));
      out[field->name()] = std::move(list);
    } else {
      json value = FieldValue(message, r, field, -1, digest);
      // Options holding only call mechanics are no options: the same request as without them.
      if (value.empty() && field->message_type() != nullptr &&
          field->message_type()->full_name() == "sitenav.v1.VlmCallOptions") {
        continue;
      }
      out[field->name()] = std::move(value);
    }
  }
  return out;
}

}  // namespace

std::string ProtoJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = true;
  std::string out;
  (void)google::protobuf::util::MessageToJsonString(message, &out, options);
  return out;
}

RequestDigest DigestRequest(const google::protobuf::Message& request) {
  RequestDigest digest;
  digest.json = MessageJson(request, &digest);
  digest.sha256 = Sha256Hex(Dump(digest.json));
  return digest;
}

v1::VlmCallTrace TraceEntry::ToProto(bool raw) const {
  v1::VlmCallTrace out = trace;
  if (raw) {
    out.set_request_json(Dump(request));
  } else {
    out.clear_request_json();
    out.clear_raw_response();
  }
  return out;
}

std::string TraceLine(const TraceEntry& entry) {
  const v1::VlmCallTrace& t = entry.trace;
  json parsed = t.parsed_json().empty() ? json(nullptr) : json::parse(t.parsed_json(), nullptr, false);
  if (parsed.is_discarded()) parsed = t.parsed_json();
  return absl::StrCat("{\"call_id\":", Dump(t.info().call_id()), ",\"info\":", ProtoJson(t.info()),
                      ",\"episode_id\":", Dump(t.episode_id()), ",\"step_index\":", t.step_index(),
                      ",\"request_sha256\":", Dump(entry.request_sha256), ",\"request\":", Dump(entry.request),
                      ",\"raw_response\":", Dump(t.raw_response()), ",\"parsed\":", Dump(parsed),
                      ",\"extraction_fixes\":", Dump(entry.extraction_fixes),
                      ",\"response\":", entry.response_json.empty() ? "{}" : entry.response_json, "}");
}

absl::StatusOr<TraceEntry> ParseTraceLine(std::string_view line) {
  json value = json::parse(line.begin(), line.end(), nullptr, /*allow_exceptions=*/false);
  if (!value.is_object()) return absl::InvalidArgumentError("not a JSON object");
  TraceEntry entry;
  const json& info = value["info"];
  if (!info.is_object()) return absl::InvalidArgumentError("info: missing or not an object");
  google::protobuf::util::JsonParseOptions lenient;
  lenient.ignore_unknown_fields = true;  // traces written by newer versions
  if (auto status = google::protobuf::util::JsonStringToMessage(Dump(info), entry.trace.mutable_info(), lenient);
      !status.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("info: ", std::string(status.message())));
  }
  if (entry.trace.info().task() == v1::VLM_TASK_UNSPECIFIED) return absl::InvalidArgumentError("info.task: missing");
  const json& sha = value["request_sha256"];
  if (!sha.is_string() || !IsSha256Hex(sha.get<std::string>())) {
    return absl::InvalidArgumentError("request_sha256: missing or not 64 lower-case hex digits");
  }
  entry.request_sha256 = sha.get<std::string>();
  const json& response = value["response"];
  if (!response.is_object()) return absl::InvalidArgumentError("response: missing or not an object");
  entry.response_json = Dump(response);
  if (value.contains("request")) entry.request = value["request"];
  if (value["raw_response"].is_string()) entry.trace.set_raw_response(value["raw_response"].get<std::string>());
  if (value["parsed"].is_object()) entry.trace.set_parsed_json(Dump(value["parsed"]));
  if (value["episode_id"].is_string()) entry.trace.set_episode_id(value["episode_id"].get<std::string>());
  if (value["step_index"].is_number_unsigned()) entry.trace.set_step_index(value["step_index"].get<uint32_t>());
  if (value["extraction_fixes"].is_array()) {
    for (const json& fix : value["extraction_fixes"]) {
      if (fix.is_string()) entry.extraction_fixes.push_back(fix.get<std::string>());
    }
  }
  return entry;
}

// ---- CallLog ----

absl::StatusOr<std::unique_ptr<CallLog>> CallLog::Open(const Options& options) {
  if (options.capacity == 0) return absl::InvalidArgumentError("call log capacity must be at least 1");
  std::unique_ptr<CallLog> log(new CallLog(options));
  if (!options.path.empty()) {
    std::error_code error;
    if (options.path.has_parent_path()) std::filesystem::create_directories(options.path.parent_path(), error);
    log->file_ = std::fopen(options.path.c_str(), "ae");  // O_APPEND: whole lines at the end, O_CLOEXEC
    if (log->file_ == nullptr) {
      return absl::UnavailableError(
          absl::StrCat("trace file ", options.path.string(), ": cannot open for appending: ", std::strerror(errno)));
    }
  }
  return log;
}

CallLog::~CallLog() {
  if (file_ != nullptr) std::fclose(file_);
}

void CallLog::Record(TraceEntry entry) {
  auto kept = std::make_shared<const TraceEntry>(std::move(entry));
  std::string line;
  if (file_ != nullptr) line = absl::StrCat(TraceLine(*kept), "\n");
  {
    std::lock_guard<std::mutex> lock(ring_mutex_);
    ring_.push_back({next_sequence_++, kept});
    while (ring_.size() > options_.capacity) ring_.pop_front();
  }
  if (file_ == nullptr) return;
  std::lock_guard<std::mutex> lock(file_mutex_);
  const bool written = std::fwrite(line.data(), 1, line.size(), file_) == line.size() && std::fflush(file_) == 0;
  if (!written) {
    if (write_errors_++ == 0) {
      log::Error("vlm trace write failed", {{"path", options_.path.string()}, {"error", std::strerror(errno)}});
    }
    std::clearerr(file_);
  }
}

uint64_t CallLog::write_errors() const {
  std::lock_guard<std::mutex> lock(file_mutex_);
  return write_errors_;
}

absl::Status CallLog::List(const v1::ListVlmCallsRequest& request, v1::ListVlmCallsResponse* response) const {
  if (request.page_size() < 0 || request.page_size() > 1000) {
    return absl::InvalidArgumentError(absl::StrCat("page_size: ", request.page_size(), " is outside [0, 1000]"));
  }
  const size_t page_size = request.page_size() == 0 ? 100 : static_cast<size_t>(request.page_size());
  uint64_t before = UINT64_MAX;  // sequence numbers below this
  if (!request.page_token().empty() && !absl::SimpleAtoi(request.page_token(), &before)) {
    return absl::InvalidArgumentError("page_token: not a token from a previous ListVlmCalls answer");
  }
  std::vector<Kept> page;
  bool more = false;
  {
    std::lock_guard<std::mutex> lock(ring_mutex_);
    for (auto it = ring_.rbegin(); it != ring_.rend(); ++it) {
      if (it->sequence >= before) continue;
      const v1::VlmCallInfo& info = it->entry->trace.info();
      if (request.task() != v1::VLM_TASK_UNSPECIFIED && info.task() != request.task()) continue;
      if (request.outcome() != v1::VLM_OUTCOME_UNSPECIFIED && info.outcome() != request.outcome()) continue;
      if (!request.episode_id().empty() && it->entry->trace.episode_id() != request.episode_id()) continue;
      if (request.since_time_unix_s() > 0 && info.start_time_unix_s() < request.since_time_unix_s()) continue;
      if (page.size() == page_size) {
        more = true;
        break;
      }
      page.push_back(*it);
    }
  }
  for (const Kept& kept : page) *response->add_calls() = kept.entry->ToProto(request.include_raw());
  if (more) response->set_next_page_token(absl::StrCat(page.back().sequence));
  return absl::OkStatus();
}

absl::StatusOr<v1::VlmCallTrace> CallLog::Get(std::string_view call_id) const {
  if (call_id.empty()) return absl::InvalidArgumentError("call_id: required");
  std::lock_guard<std::mutex> lock(ring_mutex_);
  for (auto it = ring_.rbegin(); it != ring_.rend(); ++it) {
    if (it->entry->trace.info().call_id() == call_id) return it->entry->ToProto(/*raw=*/true);
  }
  return absl::NotFoundError(absl::StrCat("call_id: no recorded call '", std::string(call_id.substr(0, 80)),
                                          "' (the last ", options_.capacity, " calls are kept)"));
}

// ---- ReplayTrace ----

absl::StatusOr<std::unique_ptr<ReplayTrace>> ReplayTrace::Load(const std::filesystem::path& path) {
  absl::StatusOr<std::string> bytes = ReadFile(path, uint64_t{4} << 30);
  if (!bytes.ok()) return bytes.status();
  auto replay = std::make_unique<ReplayTrace>();
  replay->path_ = path;
  std::vector<std::string_view> lines;
  for (absl::string_view line : absl::StrSplit(*bytes, '\n')) lines.emplace_back(line.data(), line.size());
  for (size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].find_first_not_of(" \t\r") == std::string_view::npos) continue;
    absl::StatusOr<TraceEntry> entry = ParseTraceLine(lines[i]);
    if (!entry.ok()) {
      // The last line without its newline: a writer killed mid-line. Every line before it is whole.
      if (i + 1 == lines.size()) {
        log::Warning("vlm replay trace: skipping a cut last line", {{"path", path.string()}, {"line", i + 1}});
        break;
      }
      return absl::InvalidArgumentError(
          absl::StrCat("replay trace ", path.string(), " line ", i + 1, ": ", std::string(entry.status().message())));
    }
    const auto key = std::make_pair(static_cast<int>(entry->trace.info().task()), entry->request_sha256);
    replay->calls_[key].entries.push_back(std::make_shared<const TraceEntry>(*std::move(entry)));
    ++replay->size_;
  }
  return replay;
}

std::shared_ptr<const TraceEntry> ReplayTrace::Next(v1::VlmTask task, const std::string& request_sha256) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto found = calls_.find(std::make_pair(static_cast<int>(task), request_sha256));
  if (found == calls_.end()) return nullptr;
  Recorded& recorded = found->second;
  const size_t index = std::min(recorded.next, recorded.entries.size() - 1);
  if (recorded.next < recorded.entries.size()) ++recorded.next;
  return recorded.entries[index];
}

}  // namespace sitenav::vlm
