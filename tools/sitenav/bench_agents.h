// The agent list of `sitenav bench --agents`: comma-separated items, each
//
//   KIND | NAME:KIND, then optionally :miss=R and :fp=R (in any order, each at most once)
//
// KIND is expert, vlm, frontier or value_map; NAME labels the agent in the report (default: the kind).
// miss and fp are the simulated detector's per-frame rates (AgentSpec.detector.rates.miss_rate and
// .false_positive_rate, probabilities in [0, 1]) and apply to the object-search kinds only (frontier,
// value_map; the vlm agent detects with the VLM, the expert needs no detector). E.g. seed 001's P2:
//
//   ParseBenchAgents("expert,P2:value_map:miss=0.6:fp=0.004")
//
// Errors are INVALID_ARGUMENT naming --agents and the offending item.
#ifndef SITENAV_TOOLS_SITENAV_BENCH_AGENTS_H_
#define SITENAV_TOOLS_SITENAV_BENCH_AGENTS_H_

#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "sitenav/v1/orchestrator.pb.h"

namespace sitenav::cli {

// The agents of `text` in order; at least one.
absl::StatusOr<std::vector<v1::AgentSpec>> ParseBenchAgents(absl::string_view text);

}  // namespace sitenav::cli

#endif  // SITENAV_TOOLS_SITENAV_BENCH_AGENTS_H_
