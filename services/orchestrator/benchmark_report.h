// The aggregate report of benchmark runs: tables of MetricsSummary rows as the seeds report them, plus
// CSV and JSON (PNG plots: benchmark_plots.h). Plain functions over finished episodes (no I/O), thread-safe.
//
//   v1::GetBenchmarkReportResponse report = BuildBenchmarkReport(episodes, {.csv = true});
//   std::cout << FormatReportTable(report.tables(0));
//
// Rows name agents by AgentLabel (episode_store.h). Tables (ReportTable.name):
//   "by_category": object search runs by agent and object category, SR and SPL (seed 001 table 2);
//   "by_agent":    every run by agent and task, SR, SPL, FN, FP, NE (seed 001 table 3);
//   "land_air":    land-air runs by agent: time, energy (the simulator's and the trigger's, whose clock
//                  includes the time braked for verdicts), braked time, land and air distance (seed 002 table III);
//   "inspection":  inspection runs by agent: SR, SPL, nDTW, sub-tasks completed of the plan's, VLM calls;
//   "overall":     one row over every run.
// Tables without runs are left out. Means are over COMPLETED runs (FAILED ones could not run and are only
// counted in failed_run_count); FN, FP and NE are fractions of the completed runs; nDTW and SDTW are means
// over runs with a reference path (unset without one: "-" in the text tables, empty in the CSV, absent from
// the JSON), subtask_completion over runs whose plan has sub-tasks. Rows are sorted
// by agent, then task, then category.
#ifndef SITENAV_SERVICES_ORCHESTRATOR_BENCHMARK_REPORT_H_
#define SITENAV_SERVICES_ORCHESTRATOR_BENCHMARK_REPORT_H_

#include <string>
#include <vector>

#include "sitenav/v1/orchestrator.pb.h"

namespace sitenav::orchestrator {

struct BenchmarkReportOptions {
  // Fill GetBenchmarkReportResponse.csv (one section per table).
  bool csv = false;
  // Fill GetBenchmarkReportResponse.json (the tables and overall summary).
  bool json = false;
};

// The summary of `runs` (finished episodes; unfinished ones are ignored).
v1::MetricsSummary SummarizeRuns(const std::vector<const v1::Episode*>& runs);

// The report over `runs` (see the file comment). is_partial is left false.
v1::GetBenchmarkReportResponse BuildBenchmarkReport(const std::vector<v1::Episode>& runs,
                                                    const BenchmarkReportOptions& options = {});

// The tables as CSV: a header line, then one line per row with the table name in the first column.
std::string ReportCsv(const v1::GetBenchmarkReportResponse& report);

// `table` as aligned text with the columns the seed's table shows, for terminals.
std::string FormatReportTable(const v1::ReportTable& table);

}  // namespace sitenav::orchestrator

#endif  // SITENAV_SERVICES_ORCHESTRATOR_BENCHMARK_REPORT_H_
