// STEP reader throughput on real IFC exports: the index pass alone (StepFile::Parse) and the index pass
// plus reading every record's arguments. Prints MB/s per file (median of --runs) and the ratio to the
// target of issue 3 (the reader parses at 100 MB/s or more).
//
//   build/bin/step_bench [--runs=N] [FILE.ifc ...]     (default: ../shared/data/ifc/*.ifc)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "services/bim_ingest/step_reader.h"

namespace {

constexpr double kTargetMbPerS = 100.0;

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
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
  if (files.empty()) {
    for (const char* name : {"AC20-FZK-Haus.ifc", "Duplex_A_20110907.ifc", "House.ifc"}) {
      files.push_back(std::string(SITENAV_IFC_DATA_DIR) + "/" + name);
    }
  }
  std::printf("%-24s %9s %9s %12s %14s %8s\n", "file", "MB", "records", "index MB/s", "index+args MB/s",
              "x target");
  std::vector<double> all_index;
  for (const std::string& path : files) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream buffer;
    buffer << in.rdbuf();
    const std::string bytes = buffer.str();
    if (bytes.empty()) {
      std::fprintf(stderr, "step_bench: cannot read %s\n", path.c_str());
      return 1;
    }
    const double mb = static_cast<double>(bytes.size()) / 1e6;
    std::vector<double> index_s;
    std::vector<double> full_s;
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
    }
    const double index_rate = mb / Median(index_s);
    const double full_rate = mb / Median(full_s);
    all_index.push_back(index_rate);
    const std::string name = path.substr(path.rfind('/') + 1);
    std::printf("%-24s %9.2f %9zu %12.0f %14.0f %8.2f\n", name.c_str(), mb, records, index_rate, full_rate,
                index_rate / kTargetMbPerS);
  }
  std::printf("target: %.0f MB/s for the reader (index pass); medians of %d runs; slowest file %.2fx target\n",
              kTargetMbPerS, runs, *std::min_element(all_index.begin(), all_index.end()) / kTargetMbPerS);
  return 0;
}
