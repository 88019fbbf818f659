// The benchmark report's tables on hand-made episode results.
#include "services/orchestrator/benchmark_report.h"

#include <algorithm>
#include <string>
#include <vector>

#include "common/image_proto.h"
#include "google/protobuf/util/json_util.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "services/orchestrator/benchmark_plots.h"

namespace sitenav::orchestrator {
namespace {

v1::Episode Finished(const std::string& agent, v1::TaskKind task, const std::string& category, bool success, double spl,
                v1::FailureMode failure = v1::FAILURE_MODE_UNSPECIFIED) {
  v1::Episode e;
  e.set_state(v1::EPISODE_STATE_COMPLETED);
  e.mutable_agent()->set_name(agent);
  e.mutable_agent()->set_kind(v1::AGENT_KIND_EXPERT);
  e.mutable_spec()->set_task(task);
  e.mutable_spec()->set_object_category(category);
  v1::EpisodeMetrics* m = e.mutable_result()->mutable_metrics();
  m->set_success(success);
  m->set_spl(spl);
  m->set_path_length_m(10);
  e.mutable_result()->set_failure_mode(failure);
  return e;
}

const v1::ReportTable* Table(const v1::GetBenchmarkReportResponse& report, const std::string& name) {
  for (const v1::ReportTable& t : report.tables()) {
    if (t.name() == name) return &t;
  }
  return nullptr;
}

TEST(BenchmarkReportTest, ObjectSearchByCategoryAndAgentWithFailureModes) {
  std::vector<v1::Episode> runs = {
      Finished("P2", v1::TASK_KIND_OBJECT_NAV, "chair", true, 0.8),
      Finished("P2", v1::TASK_KIND_OBJECT_NAV, "chair", false, 0.0, v1::FAILURE_MODE_FALSE_POSITIVE),
      Finished("P2", v1::TASK_KIND_OBJECT_NAV, "toilet", false, 0.0, v1::FAILURE_MODE_NOT_ENCOUNTERED),
      Finished("P3", v1::TASK_KIND_OBJECT_NAV, "chair", true, 0.6),
  };
  v1::Episode failed = Finished("P3", v1::TASK_KIND_OBJECT_NAV, "toilet", false, 0);
  failed.set_state(v1::EPISODE_STATE_FAILED);  // could not run: out of the means
  runs.push_back(failed);
  v1::Episode running = Finished("P3", v1::TASK_KIND_OBJECT_NAV, "toilet", true, 1);
  running.set_state(v1::EPISODE_STATE_RUNNING);  // not finished: ignored
  runs.push_back(running);

  const v1::GetBenchmarkReportResponse report = BuildBenchmarkReport(runs, {.csv = true, .json = true});
  const v1::ReportTable* by_category = Table(report, "by_category");
  ASSERT_NE(by_category, nullptr);
  ASSERT_EQ(by_category->rows_size(), 4);  // (P2, chair), (P2, toilet), (P3, chair), (P3, toilet)
  EXPECT_EQ(by_category->rows(0).agent_name(), "P2");
  EXPECT_EQ(by_category->rows(0).object_category(), "chair");
  EXPECT_DOUBLE_EQ(by_category->rows(0).metrics().success_rate(), 0.5);
  EXPECT_DOUBLE_EQ(by_category->rows(0).metrics().spl(), 0.4);
  EXPECT_EQ(by_category->rows(0).dominant_failure_mode(), v1::FAILURE_MODE_FALSE_POSITIVE);
  EXPECT_EQ(by_category->rows(3).metrics().run_count(), 1u);
  EXPECT_EQ(by_category->rows(3).metrics().completed_count(), 0u);
  EXPECT_EQ(by_category->rows(3).metrics().failed_run_count(), 1u);

  const v1::ReportTable* by_agent = Table(report, "by_agent");
  ASSERT_NE(by_agent, nullptr);
  ASSERT_EQ(by_agent->rows_size(), 2);
  const v1::MetricsSummary& p2 = by_agent->rows(0).metrics();
  EXPECT_EQ(by_agent->rows(0).task(), v1::TASK_KIND_OBJECT_NAV);
  EXPECT_EQ(p2.completed_count(), 3u);
  EXPECT_NEAR(p2.success_rate(), 1.0 / 3, 1e-12);
  EXPECT_NEAR(p2.spl(), 0.8 / 3, 1e-12);
  EXPECT_NEAR(p2.false_positive_rate(), 1.0 / 3, 1e-12);
  EXPECT_NEAR(p2.not_encountered_rate(), 1.0 / 3, 1e-12);
  EXPECT_EQ(p2.false_negative_rate(), 0.0);
  EXPECT_DOUBLE_EQ(by_agent->rows(1).metrics().success_rate(), 1.0);  // P3: the failed run is not counted
  EXPECT_EQ(by_agent->rows(1).metrics().failed_run_count(), 1u);

  EXPECT_EQ(Table(report, "land_air"), nullptr) << "no land-air runs";
  EXPECT_EQ(report.overall().run_count(), 5u);
  EXPECT_EQ(report.overall().completed_count(), 4u);
  EXPECT_DOUBLE_EQ(report.overall().success_rate(), 0.5);

  // CSV: a header and one line per row of every table (4 + 2 + 1).
  EXPECT_EQ(std::count(report.csv().begin(), report.csv().end(), '\n'), 1 + 4 + 2 + 1);
  EXPECT_EQ(report.csv().rfind("table,agent,task,category,", 0), 0u);
  EXPECT_NE(report.csv().find("by_category,P2,,chair,2,2,0,0.500,0.400,"), std::string::npos) << report.csv();
  EXPECT_NE(report.json().find("\"by_agent\""), std::string::npos);
  auto plots = ReportPlots(report);
  ASSERT_TRUE(plots.ok()) << plots.status();
  ASSERT_EQ(plots->size(), 2u);  // by_category and by_agent; not overall
  EXPECT_EQ((*plots)[1].name(), "sr_spl_by_agent");
  auto png = ImageToMat((*plots)[1].png());
  ASSERT_TRUE(png.ok()) << png.status();
  EXPECT_GT(png->cols, 100);
  EXPECT_NE(FormatReportTable(*by_agent).find("P2     object_nav  3     0            0.333  0.267  0.000  0.333  0.333\n"), std::string::npos) << FormatReportTable(*by_agent);
}

TEST(BenchmarkReportTest, LandAirEnergyAndDistancesPerMode) {
  v1::Episode a = Finished("expert", v1::TASK_KIND_LAND_AIR_POINT_GOAL, "", true, 0.9);
  v1::EnergyAccount* energy = a.mutable_result()->mutable_metrics()->mutable_energy();
  energy->set_total_energy_j(300);
  energy->set_mode_switches(2);
  v1::ModeUsage* land = energy->add_modes();
  land->set_mode(v1::LOCOMOTION_MODE_LAND);
  land->set_distance_m(8);
  v1::ModeUsage* air = energy->add_modes();
  air->set_mode(v1::LOCOMOTION_MODE_AIR);
  air->set_distance_m(2);
  a.mutable_result()->mutable_metrics()->set_sim_time_s(20);
  a.mutable_result()->mutable_metrics()->mutable_trigger_energy()->set_total_energy_j(500);
  a.mutable_result()->mutable_metrics()->set_braked_time_s(6);
  v1::Episode b = Finished("expert", v1::TASK_KIND_LAND_AIR_POINT_GOAL, "", false, 0, v1::FAILURE_MODE_STEP_BUDGET_EXHAUSTED);
  b.mutable_result()->mutable_metrics()->mutable_energy()->set_total_energy_j(100);
  b.mutable_result()->mutable_metrics()->set_sim_time_s(40);
  b.mutable_result()->mutable_metrics()->mutable_trigger_energy()->set_total_energy_j(300);
  b.mutable_result()->mutable_metrics()->set_braked_time_s(2);

  const v1::GetBenchmarkReportResponse report = BuildBenchmarkReport({a, b});
  const v1::ReportTable* table = Table(report, "land_air");
  ASSERT_NE(table, nullptr);
  ASSERT_EQ(table->rows_size(), 1);
  const v1::MetricsSummary& s = table->rows(0).metrics();
  EXPECT_DOUBLE_EQ(s.energy_j(), 200);
  EXPECT_DOUBLE_EQ(s.sim_time_s(), 30);
  EXPECT_DOUBLE_EQ(s.land_distance_m(), 4);
  EXPECT_DOUBLE_EQ(s.air_distance_m(), 1);
  EXPECT_DOUBLE_EQ(s.mode_switches(), 1);
  EXPECT_DOUBLE_EQ(s.trigger_energy_j(), 400);
  EXPECT_DOUBLE_EQ(s.braked_time_s(), 4);
  const std::string text = FormatReportTable(*table);
  EXPECT_NE(text.find("trigger_energy_J  braked_s"), std::string::npos) << text;
  EXPECT_NE(text.find("200.0     400.0             4.0"), std::string::npos) << text;
  EXPECT_EQ(table->rows(0).dominant_failure_mode(), v1::FAILURE_MODE_STEP_BUDGET_EXHAUSTED);
  EXPECT_EQ(Table(report, "by_category"), nullptr);
  EXPECT_TRUE(report.csv().empty()) << "not asked for";
}

TEST(BenchmarkReportTest, InspectionNdtwOverRunsWithAReferencePath) {
  v1::Episode with_ref = Finished("vlm", v1::TASK_KIND_INSPECTION_ROUTE, "", true, 1.0);
  with_ref.mutable_spec()->mutable_reference_path()->add_points()->set_x_m(1);
  with_ref.mutable_result()->mutable_metrics()->set_ndtw(0.8);
  with_ref.mutable_result()->mutable_metrics()->set_sdtw(0.8);
  with_ref.mutable_result()->mutable_metrics()->set_subtasks_completed(4);
  with_ref.mutable_result()->mutable_metrics()->set_subtask_count(4);
  v1::Episode partway =
      Finished("vlm", v1::TASK_KIND_INSPECTION_ROUTE, "", false, 0, v1::FAILURE_MODE_STEP_BUDGET_EXHAUSTED);
  partway.mutable_result()->mutable_metrics()->set_subtasks_completed(1);
  partway.mutable_result()->mutable_metrics()->set_subtask_count(2);
  // No route: no plan, so out of the completion fraction (but in the means of the counts).
  v1::Episode without_ref = Finished("vlm", v1::TASK_KIND_INSPECTION_ROUTE, "", false, 0, v1::FAILURE_MODE_NO_ROUTE);
  const v1::GetBenchmarkReportResponse report = BuildBenchmarkReport({with_ref, partway, without_ref}, {.csv = true});
  const v1::ReportTable* table = Table(report, "inspection");
  ASSERT_NE(table, nullptr);
  const v1::MetricsSummary& s = table->rows(0).metrics();
  EXPECT_NEAR(s.success_rate(), 1.0 / 3, 1e-12);
  EXPECT_DOUBLE_EQ(s.ndtw(), 0.8);
  EXPECT_DOUBLE_EQ(s.sdtw(), 0.8);
  EXPECT_NEAR(s.subtasks_completed(), 5.0 / 3, 1e-12);
  EXPECT_DOUBLE_EQ(s.subtask_count(), 2);
  EXPECT_DOUBLE_EQ(s.subtask_completion(), 0.75);  // (4/4 + 1/2) / 2
  const std::string text = FormatReportTable(*table);
  EXPECT_NE(text.find("subtasks_done  subtasks  subtask_fraction"), std::string::npos) << text;
  EXPECT_NE(text.find("1.67           2.00      0.750"), std::string::npos) << text;
  EXPECT_NE(report.csv().find(",1.67,2.00,0.750,"), std::string::npos) << report.csv();
}

TEST(BenchmarkReportTest, NdtwIsNotApplicableWithoutAReferencePath) {
  v1::Episode with_ref = Finished("vlm", v1::TASK_KIND_INSPECTION_ROUTE, "", true, 1.0);
  with_ref.mutable_spec()->mutable_reference_path()->add_points()->set_x_m(1);
  with_ref.mutable_result()->mutable_metrics()->set_ndtw(0.8);
  with_ref.mutable_result()->mutable_metrics()->set_sdtw(0.6);
  const v1::Episode vlm_without_ref = Finished("vlm", v1::TASK_KIND_INSPECTION_ROUTE, "", true, 1.0);
  const v1::Episode expert = Finished("expert", v1::TASK_KIND_INSPECTION_ROUTE, "", true, 1.0);
  const v1::GetBenchmarkReportResponse report =
      BuildBenchmarkReport({with_ref, vlm_without_ref, expert}, {.csv = true, .json = true});
  const v1::ReportTable* table = Table(report, "inspection");
  ASSERT_NE(table, nullptr);
  ASSERT_EQ(table->rows_size(), 2);
  ASSERT_EQ(table->rows(0).agent_name(), "expert");
  EXPECT_FALSE(table->rows(0).metrics().has_ndtw());
  EXPECT_FALSE(table->rows(0).metrics().has_sdtw());
  // The vlm agent's mean is over its one run with a reference path.
  EXPECT_DOUBLE_EQ(table->rows(1).metrics().ndtw(), 0.8);
  EXPECT_DOUBLE_EQ(table->rows(1).metrics().sdtw(), 0.6);

  const std::string text = FormatReportTable(*table);
  EXPECT_NE(text.find("SPL    nDTW   PL_m"), std::string::npos) << text;
  EXPECT_NE(text.find("1.000  -      10.00"), std::string::npos) << text;
  EXPECT_NE(text.find("1.000  0.800  10.00"), std::string::npos) << text;
  // CSV columns ... OSR, nDTW, SDTW, PL_m ...: empty for the expert.
  EXPECT_NE(report.csv().find("inspection,expert,inspection_route,,1,1,0,1.000,1.000,0.000,0.00,0.000,,,10.00,"),
            std::string::npos)
      << report.csv();
  EXPECT_NE(report.csv().find("inspection,vlm,inspection_route,,2,2,0,1.000,1.000,0.000,0.00,0.000,0.800,0.600,10.00,"),
            std::string::npos)
      << report.csv();
  // JSON: no ndtw / sdtw key where they do not apply, and no NaN anywhere.
  EXPECT_EQ(report.json().find("NaN"), std::string::npos);
  v1::GetBenchmarkReportResponse parsed;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(report.json(), &parsed).ok()) << report.json();
  const v1::ReportTable* parsed_table = Table(parsed, "inspection");
  ASSERT_NE(parsed_table, nullptr);
  ASSERT_EQ(parsed_table->rows_size(), 2);
  EXPECT_FALSE(parsed_table->rows(0).metrics().has_ndtw()) << report.json();
  EXPECT_FALSE(parsed_table->rows(0).metrics().has_sdtw()) << report.json();
  EXPECT_DOUBLE_EQ(parsed_table->rows(1).metrics().ndtw(), 0.8);
}

TEST(BenchmarkReportTest, SubtaskFractionIsNotApplicableWithoutAPlan) {
  v1::Episode planned = Finished("vlm", v1::TASK_KIND_INSPECTION_ROUTE, "", true, 1.0);
  planned.mutable_result()->mutable_metrics()->set_subtask_count(4);
  planned.mutable_result()->mutable_metrics()->set_subtasks_completed(3);
  const v1::Episode unplanned = Finished("vlm", v1::TASK_KIND_INSPECTION_ROUTE, "", true, 1.0);
  const v1::Episode expert = Finished("expert", v1::TASK_KIND_INSPECTION_ROUTE, "", true, 1.0);
  const v1::GetBenchmarkReportResponse report = BuildBenchmarkReport({planned, unplanned, expert}, {.csv = true});
  const v1::ReportTable* table = Table(report, "inspection");
  ASSERT_NE(table, nullptr);
  ASSERT_EQ(table->rows_size(), 2);
  ASSERT_EQ(table->rows(0).agent_name(), "expert");
  EXPECT_FALSE(table->rows(0).metrics().has_subtask_completion());
  // The vlm agent's fraction is over its one run with a plan.
  ASSERT_TRUE(table->rows(1).metrics().has_subtask_completion());
  EXPECT_DOUBLE_EQ(table->rows(1).metrics().subtask_completion(), 0.75);
  const std::string text = FormatReportTable(*table);
  EXPECT_NE(text.find("subtask_fraction"), std::string::npos) << text;
  // One line per row: the expert's fraction reads "-", the vlm agent's 0.750.
  const std::string expert_line = text.substr(text.find("\nexpert"), text.find('\n', text.find("\nexpert") + 1) - text.find("\nexpert"));
  EXPECT_NE(expert_line.find(" - "), std::string::npos) << text;
  EXPECT_EQ(expert_line.find("0.000"), std::string::npos) << "a 0.000 fraction without a plan: " << text;
  EXPECT_NE(text.find("0.750"), std::string::npos) << text;
}

}  // namespace
}  // namespace sitenav::orchestrator
