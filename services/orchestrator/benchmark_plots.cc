#include "services/orchestrator/benchmark_plots.h"

#include <algorithm>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/image_proto.h"
#include "common/status.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"

namespace sitenav::orchestrator {
namespace {

constexpr int kBarWidth = 28, kGroupGap = 24, kPlotHeight = 300, kMargin = 50, kLabelHeight = 90;

std::string RowLabel(const v1::ReportRow& row) {
  std::string label = row.agent_name();
  if (!row.object_category().empty()) absl::StrAppend(&label, label.empty() ? "" : " / ", row.object_category());
  if (row.task() != v1::TASK_KIND_UNSPECIFIED && row.object_category().empty()) {
    std::string task = v1::TaskKind_Name(row.task()).substr(sizeof("TASK_KIND_") - 1);
    std::transform(task.begin(), task.end(), task.begin(), [](unsigned char c) { return std::tolower(c); });
    absl::StrAppend(&label, label.empty() ? "" : " / ", task);
  }
  return label.empty() ? std::string("all") : label;
}

absl::StatusOr<v1::Image> SrSplPlot(const v1::ReportTable& table) {
  const int groups = table.rows_size();
  const int width = 2 * kMargin + groups * (2 * kBarWidth + kGroupGap);
  cv::Mat canvas(kMargin + kPlotHeight + kLabelHeight, std::max(width, 360), CV_8UC3, cv::Scalar(255, 255, 255));
  const int base = kMargin + kPlotHeight;
  cv::putText(canvas, table.name() + ": SR (blue), SPL (orange)", {10, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {0, 0, 0}, 1,
              cv::LINE_AA);
  for (double tick : {0.0, 0.5, 1.0}) {
    const int y = base - static_cast<int>(tick * kPlotHeight);
    cv::line(canvas, {kMargin - 5, y}, {canvas.cols - 10, y}, {210, 210, 210}, 1);
    cv::putText(canvas, absl::StrFormat("%.1f", tick), {8, y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
  }
  for (int i = 0; i < groups; ++i) {
    const v1::ReportRow& row = table.rows(i);
    const int x = kMargin + i * (2 * kBarWidth + kGroupGap);
    const double values[2] = {row.metrics().success_rate(), row.metrics().spl()};
    const cv::Scalar colours[2] = {{180, 110, 30}, {30, 140, 240}};  // BGR
    for (int b = 0; b < 2; ++b) {
      const int h = static_cast<int>(std::clamp(values[b], 0.0, 1.0) * kPlotHeight);
      cv::rectangle(canvas, {x + b * kBarWidth, base - h}, {x + (b + 1) * kBarWidth - 2, base}, colours[b], cv::FILLED);
    }
    cv::putText(canvas, RowLabel(row).substr(0, 18), {x, base + 18 + 14 * (i % 3)}, cv::FONT_HERSHEY_SIMPLEX, 0.38,
                {0, 0, 0}, 1, cv::LINE_AA);
  }
  return MatToImage(canvas, v1::IMAGE_ENCODING_PNG);
}

}  // namespace

absl::StatusOr<std::vector<v1::ReportPlot>> ReportPlots(const v1::GetBenchmarkReportResponse& report) {
  std::vector<v1::ReportPlot> plots;
  for (const v1::ReportTable& table : report.tables()) {
    if (table.name() == "overall" || table.rows().empty()) continue;
    v1::ReportPlot plot;
    plot.set_name("sr_spl_" + table.name());
    SITENAV_ASSIGN_OR_RETURN(*plot.mutable_png(), SrSplPlot(table));
    plots.push_back(std::move(plot));
  }
  return plots;
}

}  // namespace sitenav::orchestrator
