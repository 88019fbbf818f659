#include "services/orchestrator/benchmark_report.h"

#include <algorithm>
#include <cctype>
#include <functional>
#include <map>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "google/protobuf/util/json_util.h"
#include "services/orchestrator/episode_store.h"

namespace sitenav::orchestrator {
namespace {

bool Finished(v1::EpisodeState s) {
  return s == v1::EPISODE_STATE_COMPLETED || s == v1::EPISODE_STATE_FAILED || s == v1::EPISODE_STATE_CANCELLED;
}

bool IsObjectSearch(v1::TaskKind task) {
  return task == v1::TASK_KIND_OBJECT_NAV || task == v1::TASK_KIND_INTERACTIVE_OBJECT_NAV;
}

std::string Category(const v1::EpisodeSpec& spec) {
  if (!spec.object_category().empty()) return spec.object_category();
  for (const v1::EpisodeGoal& goal : spec.goals()) {
    if (!goal.object_category().empty()) return goal.object_category();
  }
  return "";
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string TaskName(v1::TaskKind task) {
  if (task == v1::TASK_KIND_UNSPECIFIED) return "";
  return Lower(v1::TaskKind_Name(task).substr(sizeof("TASK_KIND_") - 1));
}

std::string FailureName(v1::FailureMode mode) {
  if (mode == v1::FAILURE_MODE_UNSPECIFIED) return "";
  return Lower(v1::FailureMode_Name(mode).substr(sizeof("FAILURE_MODE_") - 1));
}

double ModeDistance(const v1::EnergyAccount& energy, v1::LocomotionMode mode) {
  double d = 0;
  for (const v1::ModeUsage& usage : energy.modes()) {
    if (usage.mode() == mode) d += usage.distance_m();
  }
  return d;
}

v1::FailureMode DominantFailure(const std::vector<const v1::Episode*>& runs) {
  std::map<int, int> counts;
  for (const v1::Episode* e : runs) {
    if (e->state() != v1::EPISODE_STATE_COMPLETED || e->result().metrics().success()) continue;
    if (e->result().failure_mode() != v1::FAILURE_MODE_UNSPECIFIED) ++counts[e->result().failure_mode()];
  }
  int best = v1::FAILURE_MODE_UNSPECIFIED, best_count = 0;
  for (const auto& [mode, count] : counts) {
    if (count > best_count) best = mode, best_count = count;  // ties: the lower enum value
  }
  return static_cast<v1::FailureMode>(best);
}

// Rows of `name`: the runs `select` keeps, grouped by `key` (agent, task, category).
using RowKey = std::tuple<std::string, v1::TaskKind, std::string>;
void AddTable(const std::vector<v1::Episode>& runs, const std::string& name, const std::string& title,
              const std::function<bool(const v1::Episode&)>& select,
              const std::function<RowKey(const v1::Episode&)>& key, v1::GetBenchmarkReportResponse& report) {
  std::map<RowKey, std::vector<const v1::Episode*>> groups;
  for (const v1::Episode& e : runs) {
    if (Finished(e.state()) && select(e)) groups[key(e)].push_back(&e);
  }
  if (groups.empty()) return;
  v1::ReportTable* table = report.add_tables();
  table->set_name(name);
  table->set_title(title);
  for (const auto& [k, group] : groups) {
    v1::ReportRow* row = table->add_rows();
    row->set_agent_name(std::get<0>(k));
    row->set_task(std::get<1>(k));
    row->set_object_category(std::get<2>(k));
    *row->mutable_metrics() = SummarizeRuns(group);
    row->set_dominant_failure_mode(DominantFailure(group));
  }
}

struct Column {
  const char* header;
  std::function<std::string(const v1::ReportRow&)> value;
  // An empty value is a metric that applies to none of the row's runs: "-" in the text tables.
  bool not_applicable_when_empty = false;
};

std::string Fixed(double v, int digits) { return absl::StrFormat("%.*f", digits, v); }

std::vector<Column> AllColumns() {
  auto m = [](double (v1::MetricsSummary::*field)() const, int digits) {
    return [field, digits](const v1::ReportRow& r) { return Fixed((r.metrics().*field)(), digits); };
  };
  // A mean over the runs it applies to; empty when it applies to none.
  auto optional = [](bool (v1::MetricsSummary::*has)() const, double (v1::MetricsSummary::*field)() const,
                     int digits) {
    return [has, field, digits](const v1::ReportRow& r) {
      return (r.metrics().*has)() ? Fixed((r.metrics().*field)(), digits) : std::string();
    };
  };
  return {
      {"agent", [](const v1::ReportRow& r) { return r.agent_name(); }},
      {"task", [](const v1::ReportRow& r) { return TaskName(r.task()); }},
      {"category", [](const v1::ReportRow& r) { return r.object_category(); }},
      {"runs", [](const v1::ReportRow& r) { return absl::StrCat(r.metrics().run_count()); }},
      {"completed", [](const v1::ReportRow& r) { return absl::StrCat(r.metrics().completed_count()); }},
      {"failed_runs", [](const v1::ReportRow& r) { return absl::StrCat(r.metrics().failed_run_count()); }},
      {"SR", m(&v1::MetricsSummary::success_rate, 3)},
      {"SPL", m(&v1::MetricsSummary::spl, 3)},
      {"soft_SPL", m(&v1::MetricsSummary::soft_spl, 3)},
      {"DTG_m", m(&v1::MetricsSummary::distance_to_goal_m, 2)},
      {"OSR", m(&v1::MetricsSummary::oracle_success_rate, 3)},
      {"nDTW", optional(&v1::MetricsSummary::has_ndtw, &v1::MetricsSummary::ndtw, 3), true},
      {"SDTW", optional(&v1::MetricsSummary::has_sdtw, &v1::MetricsSummary::sdtw, 3), true},
      {"PL_m", m(&v1::MetricsSummary::path_length_m, 2)},
      {"steps", m(&v1::MetricsSummary::steps, 1)},
      {"interactions", m(&v1::MetricsSummary::object_interactions, 2)},
      {"FN", m(&v1::MetricsSummary::false_negative_rate, 3)},
      {"FP", m(&v1::MetricsSummary::false_positive_rate, 3)},
      {"NE", m(&v1::MetricsSummary::not_encountered_rate, 3)},
      {"time_s", m(&v1::MetricsSummary::sim_time_s, 1)},
      {"energy_J", m(&v1::MetricsSummary::energy_j, 1)},
      {"land_m", m(&v1::MetricsSummary::land_distance_m, 2)},
      {"air_m", m(&v1::MetricsSummary::air_distance_m, 2)},
      {"mode_switches", m(&v1::MetricsSummary::mode_switches, 2)},
      {"vlm_calls", m(&v1::MetricsSummary::vlm_calls, 1)},
      {"vlm_latency_s", m(&v1::MetricsSummary::vlm_latency_s, 2)},
      {"trigger_energy_J", m(&v1::MetricsSummary::trigger_energy_j, 1)},
      {"braked_s", m(&v1::MetricsSummary::braked_time_s, 1)},
      {"subtasks_done", m(&v1::MetricsSummary::subtasks_completed, 2)},
      {"subtasks", m(&v1::MetricsSummary::subtask_count, 2)},
      {"subtask_fraction",
       optional(&v1::MetricsSummary::has_subtask_completion, &v1::MetricsSummary::subtask_completion, 3), true},
      {"dominant_failure", [](const v1::ReportRow& r) { return FailureName(r.dominant_failure_mode()); }},
  };
}

// The columns a table shows in FormatReportTable.
std::vector<std::string> TableColumns(const std::string& name) {
  if (name == "by_category") return {"agent", "category", "runs", "SR", "SPL"};
  if (name == "by_agent") return {"agent", "task", "runs", "failed_runs", "SR", "SPL", "FN", "FP", "NE"};
  if (name == "land_air") {
    return {"agent", "runs", "SR", "SPL", "time_s", "energy_J", "trigger_energy_J", "braked_s", "land_m", "air_m",
            "mode_switches"};
  }
  if (name == "inspection") {
    return {"agent", "runs", "SR", "SPL", "nDTW", "PL_m", "subtasks_done", "subtasks", "subtask_fraction", "vlm_calls",
            "dominant_failure"};
  }
  return {"runs", "completed", "failed_runs", "SR", "SPL", "soft_SPL", "DTG_m", "steps"};
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += (c == '"') ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

}  // namespace

v1::MetricsSummary SummarizeRuns(const std::vector<const v1::Episode*>& runs) {
  v1::MetricsSummary s;
  uint32_t completed = 0, with_reference = 0, with_plan = 0;
  double sr = 0, spl = 0, soft_spl = 0, dtg = 0, osr = 0, ndtw = 0, sdtw = 0, pl = 0, steps = 0, inter = 0;
  double fn = 0, fp = 0, ne = 0, time = 0, energy = 0, land = 0, air = 0, switches = 0, vlm = 0, latency = 0;
  double trigger_energy = 0, braked = 0, subtasks_done = 0, subtasks = 0, subtask_fraction = 0;
  for (const v1::Episode* e : runs) {
    if (!Finished(e->state())) continue;
    s.set_run_count(s.run_count() + 1);
    if (e->state() == v1::EPISODE_STATE_FAILED) s.set_failed_run_count(s.failed_run_count() + 1);
    if (e->state() != v1::EPISODE_STATE_COMPLETED) continue;
    ++completed;
    const v1::EpisodeMetrics& m = e->result().metrics();
    sr += m.success();
    spl += m.spl();
    soft_spl += m.soft_spl();
    dtg += m.distance_to_goal_m();
    osr += m.oracle_success();
    pl += m.path_length_m();
    steps += m.steps();
    inter += m.object_interactions();
    if (!m.success()) {
      fn += e->result().failure_mode() == v1::FAILURE_MODE_FALSE_NEGATIVE;
      fp += e->result().failure_mode() == v1::FAILURE_MODE_FALSE_POSITIVE;
      ne += e->result().failure_mode() == v1::FAILURE_MODE_NOT_ENCOUNTERED;
    }
    time += m.sim_time_s();
    energy += m.energy().total_energy_j();
    land += ModeDistance(m.energy(), v1::LOCOMOTION_MODE_LAND);
    air += ModeDistance(m.energy(), v1::LOCOMOTION_MODE_AIR);
    switches += m.energy().mode_switches();
    vlm += m.vlm_calls();
    latency += m.vlm_latency_s();
    trigger_energy += m.trigger_energy().total_energy_j();
    braked += m.braked_time_s();
    subtasks_done += m.subtasks_completed();
    subtasks += m.subtask_count();
    if (m.subtask_count() > 0) {
      ++with_plan;
      subtask_fraction += std::min(1.0, static_cast<double>(m.subtasks_completed()) / m.subtask_count());
    }
    if (e->spec().reference_path().points_size() > 0) {
      ++with_reference;
      ndtw += m.ndtw();
      sdtw += m.sdtw();
    }
  }
  s.set_completed_count(completed);
  if (completed > 0) {
    const double n = completed;
    s.set_success_rate(sr / n);
    s.set_spl(spl / n);
    s.set_soft_spl(soft_spl / n);
    s.set_distance_to_goal_m(dtg / n);
    s.set_oracle_success_rate(osr / n);
    s.set_path_length_m(pl / n);
    s.set_steps(steps / n);
    s.set_object_interactions(inter / n);
    s.set_false_negative_rate(fn / n);
    s.set_false_positive_rate(fp / n);
    s.set_not_encountered_rate(ne / n);
    s.set_sim_time_s(time / n);
    s.set_energy_j(energy / n);
    s.set_land_distance_m(land / n);
    s.set_air_distance_m(air / n);
    s.set_mode_switches(switches / n);
    s.set_vlm_calls(vlm / n);
    s.set_vlm_latency_s(latency / n);
    s.set_trigger_energy_j(trigger_energy / n);
    s.set_braked_time_s(braked / n);
    s.set_subtasks_completed(subtasks_done / n);
    s.set_subtask_count(subtasks / n);
  }
  if (with_plan > 0) s.set_subtask_completion(subtask_fraction / with_plan);
  if (with_reference > 0) {
    s.set_ndtw(ndtw / with_reference);
    s.set_sdtw(sdtw / with_reference);
  }
  return s;
}

v1::GetBenchmarkReportResponse BuildBenchmarkReport(const std::vector<v1::Episode>& runs,
                                                    const BenchmarkReportOptions& options) {
  v1::GetBenchmarkReportResponse report;
  auto agent = [](const v1::Episode& e) { return AgentLabel(e.agent()); };
  auto task_is = [](v1::TaskKind t) { return [t](const v1::Episode& e) { return e.spec().task() == t; }; };
  AddTable(runs, "by_category", "Object search by category: SR and SPL (seed 001 table 2)",
           [](const v1::Episode& e) { return IsObjectSearch(e.spec().task()); },
           [&](const v1::Episode& e) { return RowKey{agent(e), v1::TASK_KIND_UNSPECIFIED, Category(e.spec())}; }, report);
  AddTable(runs, "by_agent", "By agent and task: SR, SPL and failure modes FN, FP, NE (seed 001 table 3)",
           [](const v1::Episode&) { return true; },
           [&](const v1::Episode& e) { return RowKey{agent(e), e.spec().task(), ""}; }, report);
  AddTable(runs, "land_air", "Land-air point goal: time, energy, land and air distance (seed 002 table III)",
           task_is(v1::TASK_KIND_LAND_AIR_POINT_GOAL),
           [&](const v1::Episode& e) { return RowKey{agent(e), v1::TASK_KIND_LAND_AIR_POINT_GOAL, ""}; }, report);
  AddTable(runs, "inspection", "Inspection routes: SR, SPL, nDTW (seed 000)", task_is(v1::TASK_KIND_INSPECTION_ROUTE),
           [&](const v1::Episode& e) { return RowKey{agent(e), v1::TASK_KIND_INSPECTION_ROUTE, ""}; }, report);
  AddTable(runs, "overall", "All runs", [](const v1::Episode&) { return true; },
           [](const v1::Episode&) { return RowKey{"", v1::TASK_KIND_UNSPECIFIED, ""}; }, report);
  for (const v1::ReportTable& table : report.tables()) {
    if (table.name() == "overall") *report.mutable_overall() = table.rows(0).metrics();
  }
  if (options.csv) report.set_csv(ReportCsv(report));
  if (options.json) {
    v1::GetBenchmarkReportResponse tables;
    *tables.mutable_tables() = report.tables();
    *tables.mutable_overall() = report.overall();
    google::protobuf::util::JsonPrintOptions json;
    json.add_whitespace = true;
    json.always_print_primitive_fields = true;
    json.preserve_proto_field_names = true;
    (void)google::protobuf::util::MessageToJsonString(tables, report.mutable_json(), json);
  }
  return report;
}

std::string ReportCsv(const v1::GetBenchmarkReportResponse& report) {
  const std::vector<Column> columns = AllColumns();
  std::vector<std::string> header = {"table"};
  for (const Column& c : columns) header.push_back(c.header);
  std::string out = absl::StrJoin(header, ",") + "\n";
  for (const v1::ReportTable& table : report.tables()) {
    for (const v1::ReportRow& row : table.rows()) {
      std::vector<std::string> fields = {CsvField(table.name())};
      for (const Column& c : columns) fields.push_back(CsvField(c.value(row)));
      out += absl::StrJoin(fields, ",") + "\n";
    }
  }
  return out;
}

std::string FormatReportTable(const v1::ReportTable& table) {
  std::vector<Column> shown;
  for (const std::string& name : TableColumns(table.name())) {
    for (const Column& c : AllColumns()) {
      if (name == c.header) shown.push_back(c);
    }
  }
  std::vector<std::vector<std::string>> cells(1);
  for (const Column& c : shown) cells[0].push_back(c.header);
  for (const v1::ReportRow& row : table.rows()) {
    cells.emplace_back();
    for (const Column& c : shown) {
      std::string value = c.value(row);
      cells.back().push_back(value.empty() && c.not_applicable_when_empty ? "-" : std::move(value));
    }
  }
  std::vector<size_t> width(shown.size(), 0);
  for (const auto& line : cells) {
    for (size_t i = 0; i < line.size(); ++i) width[i] = std::max(width[i], line[i].size());
  }
  std::string out = table.title() + "\n";
  for (const auto& line : cells) {
    std::string text;
    for (size_t i = 0; i < line.size(); ++i) absl::StrAppend(&text, i ? "  " : "", absl::StrFormat("%-*s", width[i], line[i]));
    out += text.substr(0, text.find_last_not_of(' ') + 1) + "\n";
  }
  return out;
}

}  // namespace sitenav::orchestrator
