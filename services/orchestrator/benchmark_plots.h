// PNG bar plots of a benchmark report (OpenCV): per table except "overall", SR and SPL bars per row,
// named "sr_spl_<table>" (e.g. "sr_spl_by_agent"). Thread-safe.
//
//   for (v1::ReportPlot& plot : *ReportPlots(report)) *report.add_plots() = std::move(plot);
#ifndef SITENAV_SERVICES_ORCHESTRATOR_BENCHMARK_PLOTS_H_
#define SITENAV_SERVICES_ORCHESTRATOR_BENCHMARK_PLOTS_H_

#include <vector>

#include "absl/status/statusor.h"
#include "sitenav/v1/orchestrator.pb.h"

namespace sitenav::orchestrator {

// The plots of `report`'s tables (see the file comment).
absl::StatusOr<std::vector<v1::ReportPlot>> ReportPlots(const v1::GetBenchmarkReportResponse& report);

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_BENCHMARK_PLOTS_H_
