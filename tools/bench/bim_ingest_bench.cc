// BIM ingestion throughput on real IFC exports, medians of --runs:
//   index        StepFile::Parse alone (the reader's one pass)
//   index+args   the pass plus reading every record's arguments
//   ingest       parse + building model + scene graph (no images, no mesh)
// with the ratios to the targets of issue 3: the reader at 100 MB/s or more, a 4 MB file ingested in
// under 250 ms (16 MB/s). No real export in ../shared/data/ifc reaches 4 MB, so the bench also ingests
// files of 4 MB and more made from real ones: the DATA section repeated with its entity numbers shifted
// (the same building k times over, every record read and placed again).
//
//   build/bin/bim_ingest_bench [--runs=N] [FILE.ifc ...]   (default: ../shared/data/ifc/*.ifc and the
//                                                           sample building)
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "services/bim_ingest/ifc_model.h"
#include "services/bim_ingest/scene_graph.h"
#include "services/bim_ingest/step_reader.h"

namespace {

constexpr double kTargetMbPerS = 100.0;
// 4 MB in 250 ms.
constexpr double kIngestTargetMbPerS = 4.0 / 0.25;

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// `bytes` with its DATA section written `copies` times, entity numbers of copy k shifted by k * (largest
// number + 1). Strings are copied as they are ('#' inside them is text).
std::string Replicate(const std::string& bytes, int copies) {
  const size_t data = bytes.find("DATA;");
  const size_t end = bytes.rfind("ENDSEC;");
  if (data == std::string::npos || end == std::string::npos || end < data) return bytes;
  const std::string body = bytes.substr(data + 5, end - data - 5);
  uint64_t largest = 0;
  for (size_t i = 0; i + 1 < body.size(); ++i) {
    if (body[i] == '#' && std::isdigit(static_cast<unsigned char>(body[i + 1]))) {
      largest = std::max<uint64_t>(largest, std::strtoull(body.c_str() + i + 1, nullptr, 10));
    }
  }
  std::string out = bytes.substr(0, data + 5);
  for (int k = 0; k < copies; ++k) {
    const uint64_t shift = static_cast<uint64_t>(k) * (largest + 1);
    bool in_string = false;
    for (size_t i = 0; i < body.size(); ++i) {
      const char c = body[i];
      if (c == '\'' ) in_string = !in_string;  // '' inside a string toggles twice
      if (!in_string && c == '#' && i + 1 < body.size() && std::isdigit(static_cast<unsigned char>(body[i + 1]))) {
        char* after = nullptr;
        const uint64_t id = std::strtoull(body.c_str() + i + 1, &after, 10);
        out += '#' + std::to_string(id + shift);
        i = static_cast<size_t>(after - body.c_str()) - 1;
        continue;
      }
      out += c;
    }
  }
  out += bytes.substr(end);
  return out;
}

template <typename F>
double SecondsOf(F&& f) {
  const auto start = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 9;
  std::vector<std::string> files;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--runs=", 7) == 0) {
      runs = std::max(1, std::atoi(argv[i] + 7));
    } else {
      files.push_back(argv[i]);
    }
  }
  // (path, copies): copies > 1 makes a larger file from a real one.
  std::vector<std::pair<std::string, int>> inputs;
  for (const std::string& f : files) inputs.push_back({f, 1});
  if (inputs.empty()) {
    for (const char* name : {"AC20-FZK-Haus.ifc", "Duplex_A_20110907.ifc", "House.ifc"}) {
      inputs.push_back({std::string(SITENAV_IFC_DATA_DIR) + "/" + name, 1});
    }
    inputs.push_back({SITENAV_SAMPLE_BUILDING, 1});
    inputs.push_back({std::string(SITENAV_IFC_DATA_DIR) + "/AC20-FZK-Haus.ifc", 2});
    inputs.push_back({std::string(SITENAV_IFC_DATA_DIR) + "/Duplex_A_20110907.ifc", 2});
    inputs.push_back({std::string(SITENAV_IFC_DATA_DIR) + "/House.ifc", 3});
  }
  std::printf("%-24s %6s %8s %11s %16s %10s %12s %9s %9s\n", "file", "MB", "records", "index MB/s",
              "index+args MB/s", "ingest ms", "ingest MB/s", "x reader", "x ingest");
  std::vector<double> all_index;
  std::vector<double> all_ingest;
  std::vector<double> large_ingest_ms;
  for (const auto& [path, copies] : inputs) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream buffer;
    buffer << in.rdbuf();
    const std::string bytes = Replicate(buffer.str(), copies);
    if (bytes.empty()) {
      std::fprintf(stderr, "step_bench: cannot read %s\n", path.c_str());
      return 1;
    }
    const double mb = static_cast<double>(bytes.size()) / 1e6;
    std::vector<double> index_s;
    std::vector<double> full_s;
    std::vector<double> ingest_s;
    size_t records = 0;
    for (int r = 0; r < runs; ++r) {
      std::string copy = bytes;  // Parse takes ownership; copy outside the timed part
      index_s.push_back(SecondsOf([&] {
        auto file = sitenav::bim::StepFile::Parse(std::move(copy));
        if (!file.ok()) std::abort();
        records = file->records().size();
      }));
      copy = bytes;
      full_s.push_back(SecondsOf([&] {
        auto file = sitenav::bim::StepFile::Parse(std::move(copy));
        if (!file.ok()) std::abort();
        for (const auto& record : file->records()) {
          if (!file->Parts(record).ok()) std::abort();
        }
      }));
      copy = bytes;
      ingest_s.push_back(SecondsOf([&] {
        auto file = sitenav::bim::StepFile::Parse(std::move(copy));
        if (!file.ok()) std::abort();
        auto model = sitenav::bim::ReadBuildingModel(*file);
        if (!model.ok()) std::abort();
        sitenav::bim::SceneGraph graph = sitenav::bim::BuildSceneGraph(*model);
        if (graph.nodes.size() < model->spaces.size()) std::abort();
      }));
    }
    const double index_rate = mb / Median(index_s);
    const double full_rate = mb / Median(full_s);
    const double ingest_ms = Median(ingest_s) * 1000;
    const double ingest_rate = mb / Median(ingest_s);
    all_index.push_back(index_rate);
    all_ingest.push_back(ingest_rate);
    std::string name = path.substr(path.rfind('/') + 1);
    if (copies > 1) name = std::to_string(copies) + "x " + name;
    if (mb >= 4.0) large_ingest_ms.push_back(ingest_ms);
    std::printf("%-24s %6.2f %8zu %11.0f %16.0f %10.1f %12.1f %9.2f %9.2f\n", name.c_str(), mb, records, index_rate,
                full_rate, ingest_ms, ingest_rate, index_rate / kTargetMbPerS, ingest_rate / kIngestTargetMbPerS);
  }
  const double slowest_ingest = *std::min_element(all_ingest.begin(), all_ingest.end());
  std::printf("targets: reader %.0f MB/s, ingest 4 MB in 250 ms (%.0f MB/s); medians of %d runs\n", kTargetMbPerS,
              kIngestTargetMbPerS, runs);
  std::printf("slowest file: reader %.2fx target; ingest %.2fx target (a 4 MB file at that rate: %.0f ms)\n",
              *std::min_element(all_index.begin(), all_index.end()) / kTargetMbPerS,
              slowest_ingest / kIngestTargetMbPerS, 4.0 / slowest_ingest * 1000);
  if (!large_ingest_ms.empty()) {
    const double worst = *std::max_element(large_ingest_ms.begin(), large_ingest_ms.end());
    std::printf("files of 4 MB or more: slowest ingest %.0f ms (target 250 ms: %.2fx)\n", worst, 250.0 / worst);
  }
  return 0;
}
