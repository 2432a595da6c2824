#include "host/analysis/report.h"

#include <cmath>
#include <nlohmann/json.hpp>

namespace keysmith {

std::string report_json(const JobResult& result) {
  using nlohmann::json;
  json j;
  j["command"] = result.command;
  j["backend"] = result.backend;
  j["regions"] = result.region_count;
  j["examples"] = result.example_names;
  j["notes"] = result.notes;
  if (!result.mirrored.empty() || std::isfinite(result.mirror_residual_mean)) {
    json mirror;
    mirror["residual_mean"] = result.mirror_residual_mean;  // fractions of the bounding-box diagonal
    mirror["residual_p95"] = result.mirror_residual_p95;
    json made = json::array();
    for (const auto& [from, to] : result.mirrored) made.push_back({{"from", from}, {"example", to}});
    mirror["examples"] = made;
    j["mirror"] = mirror;
  }
  json timings = json::object();
  double total = 0;
  for (const auto& [stage, seconds] : result.timings) timings[stage] = seconds, total += seconds;
  j["timings_seconds"] = timings;
  j["total_seconds"] = total;
  json shapes = json::array();
  for (const ShapeResult& s : result.shapes) {
    json e;
    e["name"] = s.name;
    e["source"] = s.source_name;
    e["status"] = s.status == ShapeStatus::ok ? "ok" : "failed";
    if (!s.error.empty()) e["error"] = s.error;
    e["solve_residual"] = s.solve_residual;
    if (!s.mirrored_from.empty()) {
      e["mirrored_from"] = s.mirrored_from;
      e["training_reproduction_error"] = s.training_error;
    }
    if (s.training) {
      e["training"] = true;
      e["training_reproduction_error"] = s.training_error;  // fraction of the bounding-box diagonal
    }
    if (s.weights.size() > 0) {
      json w = json::array();
      for (Eigen::Index r = 0; r < s.weights.rows(); ++r) {
        json row = json::array();
        for (Eigen::Index m = 0; m < s.weights.cols(); ++m) row.push_back(s.weights(r, m));
        w.push_back(row);
      }
      e["region_weights"] = w;
      json fit = json::array();
      for (Eigen::Index r = 0; r < s.fit_residual.size(); ++r) fit.push_back(s.fit_residual(r));
      e["region_fit_residual"] = fit;
      e["far_from_examples"] = {{"regions", s.far_regions}, {"motion_share", s.far_motion_share}};
    }
    shapes.push_back(e);
  }
  j["shapes"] = shapes;
  j["failed"] = result.failed_count();
  return j.dump(2) + "\n";
}

}  // namespace keysmith
