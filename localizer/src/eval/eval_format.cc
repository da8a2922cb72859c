// Text and JSON forms of an EvalReport (ugs/eval/pose_eval.h).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>

#include "ugs/eval/pose_eval.h"

namespace ugs {
namespace {

using OrderedJson = nlohmann::ordered_json;

constexpr std::size_t kWorstRows = 10;

std::string Fixed(double value, int decimals) {
  if (std::isinf(value)) return "inf";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

std::string Centimetres(double metres) { return Fixed(metres * 100.0, 2); }

std::string Percent(double fraction) { return Fixed(fraction * 100.0, 1); }

std::string PadRight(const std::string& text, std::size_t width) {
  return text.size() >= width ? text + " " : text + std::string(width - text.size(), ' ');
}

std::string PadLeft(const std::string& text, std::size_t width) {
  return text.size() >= width ? " " + text : std::string(width - text.size(), ' ') + text;
}

// A table: first column left-aligned, the others right-aligned.
std::string Table(const std::vector<std::vector<std::string>>& rows) {
  std::vector<std::size_t> widths;
  for (const auto& row : rows) {
    widths.resize(std::max(widths.size(), row.size()), 0);
    for (std::size_t c = 0; c < row.size(); ++c) widths[c] = std::max(widths[c], row[c].size());
  }
  std::string text;
  for (const auto& row : rows) {
    for (std::size_t c = 0; c < row.size(); ++c) {
      text += c == 0 ? PadRight(row[c], widths[c] + 1) : PadLeft(row[c], widths[c] + 2);
    }
    text += "\n";
  }
  return text;
}

// Rows of metric name + one value per stats column.
std::vector<std::vector<std::string>> StatsRows(const std::vector<std::string>& header,
                                                const std::vector<const EvalStats*>& columns,
                                                const std::vector<RecallThreshold>& thresholds) {
  std::vector<std::vector<std::string>> rows = {header};
  auto add = [&](const std::string& label, auto value) {
    std::vector<std::string> row = {label};
    for (const EvalStats* stats : columns) row.push_back(stats->evaluated == 0 ? "-" : value(*stats));
    rows.push_back(std::move(row));
  };
  add("evaluated", [](const EvalStats& s) { return std::to_string(s.evaluated); });
  add("median translation (cm)", [](const EvalStats& s) { return Centimetres(s.median_translation_m); });
  add("median rotation (deg)", [](const EvalStats& s) { return Fixed(s.median_rotation_deg, 3); });
  for (std::size_t i = 0; i < thresholds.size(); ++i) {
    add("recall " + thresholds[i].Label() + " (%)", [i](const EvalStats& s) { return Percent(s.recall[i]); });
  }
  return rows;
}

std::string CountsLine(const EvalCounts& c) {
  std::ostringstream text;
  text << c.queries << " queries (" << c.with_ground_truth << " with ground truth), " << c.results << " results: "
       << c.ok << " ok, " << c.low_confidence << " low_confidence, " << c.failed << " failed; " << c.results_missing
       << " queries without a result";
  if (c.from_photometric > 0 || c.from_retrieval > 0) {
    text << "; poses: " << c.from_pnp << " pnp, " << c.from_photometric << " photometric, " << c.from_prior << " prior";
    if (c.from_retrieval > 0) text << ", " << c.from_retrieval << " retrieval";
  }
  if (c.from_retrieved_view > 0)
    text << "; " << c.from_retrieved_view << " refined from a retrieved view (" << c.ok_from_retrieved_view << " ok)";
  if (c.results_unmatched > 0) text << ", " << c.results_unmatched << " results naming no query";
  return text.str();
}

// "2 of 13 (ok: 1)": refined poses farther from the truth than their prior.
std::string TrustLine(const EvalReport& report) {
  const EvalCounts& c = report.counts;
  std::ostringstream text;
  text << "trust: " << c.refined_farther_than_prior << " refined poses farther from the truth than their prior, "
       << c.ok_farther_than_prior << " of them ok";
  if (c.ok_from_retrieved_view_farther_than_prior > 0)
    text << " (" << c.ok_from_retrieved_view_farther_than_prior << " from a retrieved view)";
  const CovarianceCalibration& cal = report.calibration;
  text << "; covariance calibration over " << cal.poses << " ok poses:";
  if (cal.poses == 0) return text.str() + " -";
  for (std::size_t i = 0; i < cal.levels.size(); ++i)
    text << " " << Percent(cal.levels[i]) << " % ellipse " << Percent(cal.inside[i]) << " %"
         << (i + 1 < cal.levels.size() ? "," : "");
  text << " (median e'C^-1e " << Fixed(cal.median_mahalanobis_sq, 2) << ", calibrated 5.35)";
  return text.str();
}

// The share inside the 95 % ellipse, "-" without ok poses with a covariance.
std::string Inside95(const CovarianceCalibration& c) {
  for (std::size_t i = 0; i < c.levels.size(); ++i)
    if (c.levels[i] == 0.95 && c.poses > 0) return Percent(c.inside[i]) + " of " + std::to_string(c.poses);
  return "-";
}

std::string TimingLine(const EvalReport& report) {
  std::ostringstream text;
  text << "time: " << Fixed(report.seconds_per_result, 3) << " s per result (total "
       << Fixed(report.total_seconds, 2) << " s)";
  if (!report.median_stage_ms.empty()) {
    text << "; median ms per stage:";
    for (const StageTime& stage : report.median_stage_ms) text << " " << stage.stage << " " << Fixed(stage.ms, 1);
  }
  return text.str();
}

std::string WorstRows(const EvalReport& report) {
  std::vector<const EvalRow*> rows;
  for (const EvalRow& row : report.rows)
    if (row.has_ground_truth) rows.push_back(&row);
  std::stable_sort(rows.begin(), rows.end(), [](const EvalRow* a, const EvalRow* b) {
    return a->error.translation_m > b->error.translation_m;
  });
  if (rows.size() > kWorstRows) rows.resize(kWorstRows);
  std::vector<std::vector<std::string>> table = {
      {"query", "status", "t (cm)", "r (deg)", "prior t (cm)", "prior r (deg)", "inliers"}};
  for (const EvalRow* row : rows) {
    table.push_back({row->name, row->found ? QueryStatusName(row->status) : "missing",
                     Centimetres(row->error.translation_m), Fixed(row->error.rotation_deg, 3),
                     row->has_prior ? Centimetres(row->prior_error.translation_m) : "-",
                     row->has_prior ? Fixed(row->prior_error.rotation_deg, 3) : "-", std::to_string(row->num_inliers)});
  }
  return Table(table);
}

// JSON has no infinity: null stands for "no result".
OrderedJson Number(double value) { return std::isfinite(value) ? OrderedJson(value) : OrderedJson(nullptr); }

OrderedJson ErrorJson(const PoseError& error) {
  return {{"translation_m", Number(error.translation_m)}, {"rotation_deg", Number(error.rotation_deg)}};
}

OrderedJson StatsJson(const EvalStats& stats, const std::vector<RecallThreshold>& thresholds) {
  OrderedJson recall = OrderedJson::array();
  for (std::size_t i = 0; i < thresholds.size(); ++i) {
    recall.push_back({{"translation_m", thresholds[i].translation_m},
                      {"rotation_deg", thresholds[i].rotation_deg},
                      {"label", thresholds[i].Label()},
                      {"recall", stats.recall[i]}});
  }
  return {{"evaluated", stats.evaluated},
          {"median_translation_m", Number(stats.median_translation_m)},
          {"median_rotation_deg", Number(stats.median_rotation_deg)},
          {"recall", std::move(recall)}};
}

OrderedJson ReportJson(const EvalReport& report) {
  const EvalCounts& c = report.counts;
  OrderedJson stages = OrderedJson::object();
  for (const StageTime& stage : report.median_stage_ms) stages[stage.stage] = stage.ms;
  OrderedJson rows = OrderedJson::array();
  for (const EvalRow& row : report.rows) {
    OrderedJson entry = {{"name", row.name},
                         {"found", row.found},
                         {"status", row.found ? QueryStatusName(row.status) : "missing"},
                         {"has_ground_truth", row.has_ground_truth},
                         {"num_inliers", row.num_inliers}};
    entry["error"] = row.has_ground_truth ? ErrorJson(row.error) : OrderedJson(nullptr);
    entry["prior_error"] = row.has_prior ? ErrorJson(row.prior_error) : OrderedJson(nullptr);
    entry["farther_than_prior"] = row.farther_than_prior;
    entry["mahalanobis_sq"] = row.mahalanobis_sq >= 0 ? OrderedJson(row.mahalanobis_sq) : OrderedJson(nullptr);
    rows.push_back(std::move(entry));
  }
  return {{"format", "ugs-eval"},
          {"version", 1},
          {"config", report.config},
          {"map", report.map},
          {"counts",
           {{"queries", c.queries},
            {"with_ground_truth", c.with_ground_truth},
            {"results", c.results},
            {"results_missing", c.results_missing},
            {"results_unmatched", c.results_unmatched},
            {"ok", c.ok},
            {"low_confidence", c.low_confidence},
            {"failed", c.failed},
            {"pose_source",
             {{"pnp", c.from_pnp},
              {"photometric", c.from_photometric},
              {"prior", c.from_prior},
              {"retrieval", c.from_retrieval}}},
            {"from_retrieved_view", c.from_retrieved_view},
            {"ok_from_retrieved_view", c.ok_from_retrieved_view},
            {"with_prior", c.with_prior},
            {"refined_farther_than_prior", c.refined_farther_than_prior},
            {"ok_farther_than_prior", c.ok_farther_than_prior},
            {"ok_from_retrieved_view_farther_than_prior", c.ok_from_retrieved_view_farther_than_prior}}},
          {"refined", StatsJson(report.refined, report.thresholds)},
          {"calibration",
           {{"poses", report.calibration.poses},
            {"levels", report.calibration.levels},
            {"inside", report.calibration.inside},
            {"median_mahalanobis_sq", report.calibration.median_mahalanobis_sq}}},
          {"prior", StatsJson(report.prior, report.thresholds)},
          {"total_seconds", report.total_seconds},
          {"seconds_per_result", report.seconds_per_result},
          {"median_stage_ms", std::move(stages)},
          {"unmatched_results", report.unmatched_results},
          {"queries", std::move(rows)}};
}

}  // namespace

std::string FormatEvalTable(const EvalReport& report) {
  // Appended piece by piece: GCC 12 warns (-Wrestrict, falsely) on
  // "literal" + std::string temporaries.
  std::string text = "config: ";
  text += report.config.empty() ? std::string("(unnamed)") : report.config;
  if (!report.map.empty()) text += ", map: " + report.map;
  text += '\n';
  text += CountsLine(report.counts);
  text += "\n\n";
  text += Table(StatsRows({"", "prior (top-1)", "refined"}, {&report.prior, &report.refined}, report.thresholds));
  text += '\n';
  text += TimingLine(report);
  text += '\n';
  if (report.counts.with_ground_truth > 0) {
    text += TrustLine(report);
    text += '\n';
    text += "\nworst queries by translation error:\n";
    text += WorstRows(report);
  }
  return text;
}

std::string EvalReportJson(const EvalReport& report) { return ReportJson(report).dump(2); }

std::string FormatSideBySide(const std::vector<std::pair<std::string, EvalReport>>& labelled) {
  if (labelled.empty()) return "";
  const EvalReport& first = labelled.front().second;
  for (const auto& [label, report] : labelled) {
    bool same = report.thresholds.size() == first.thresholds.size();
    for (std::size_t i = 0; same && i < first.thresholds.size(); ++i) {
      same = report.thresholds[i].translation_m == first.thresholds[i].translation_m &&
             report.thresholds[i].rotation_deg == first.thresholds[i].rotation_deg;
    }
    if (!same) throw std::invalid_argument("FormatSideBySide: report \"" + label + "\" has other recall thresholds");
  }
  std::vector<std::string> header = {""};
  std::vector<const EvalStats*> columns;
  if (first.prior.evaluated > 0) {
    header.push_back("prior (top-1)");
    columns.push_back(&first.prior);
  }
  for (const auto& [label, report] : labelled) {
    header.push_back(label);
    columns.push_back(&report.refined);
  }
  std::vector<std::vector<std::string>> rows = StatsRows(header, columns, first.thresholds);
  auto add = [&](const std::string& label, auto value) {
    std::vector<std::string> row = {label};
    if (first.prior.evaluated > 0) row.push_back("-");
    for (const auto& entry : labelled) row.push_back(value(entry.second));
    rows.push_back(std::move(row));
  };
  add("ok / low / failed", [](const EvalReport& r) {
    return std::to_string(r.counts.ok) + "/" + std::to_string(r.counts.low_confidence) + "/" +
           std::to_string(r.counts.failed);
  });
  add("missing results", [](const EvalReport& r) { return std::to_string(r.counts.results_missing); });
  add("ok farther than prior", [](const EvalReport& r) { return std::to_string(r.counts.ok_farther_than_prior); });
  add("ok inside 95 % ellipse (%)", [](const EvalReport& r) { return Inside95(r.calibration); });
  add("seconds per result", [](const EvalReport& r) { return Fixed(r.seconds_per_result, 3); });
  return Table(rows);
}

}  // namespace ugs
