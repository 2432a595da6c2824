#include "host/analysis/report.h"

#include <cmath>
#include <nlohmann/json.hpp>

namespace keysmith {

namespace {

nlohmann::json to_json(const Evaluation& e, bool with_regions) {
  nlohmann::json j;
  j["diagonal"] = e.diagonal;
  j["moving_threshold"] = e.moving_threshold;
  j["mean_of_means_percent"] = e.mean_of_means();
  j["unmatched"] = e.unmatched;
  j["unmatched_combinations"] = e.unmatched_combinations;
  nlohmann::json shapes = nlohmann::json::array();
  for (const auto& s : e.shapes) {
    nlohmann::json js = {{"name", s.name},       {"reference", s.reference},
                         {"moving", s.moving},   {"mean_percent", s.mean},
                         {"p95_percent", s.p95}, {"max_percent", s.max},
                         {"flipped", s.flipped}, {"reference_flipped", s.reference_flipped}};
    if (s.combination) js["combination"] = true;
    if (with_regions) {
      nlohmann::json regions = nlohmann::json::array();
      for (const auto& r : s.regions)
        regions.push_back({{"region", r.region}, {"moving", r.moving}, {"mean_percent", r.mean}});
      js["regions"] = regions;
    }
    if (s.contact) {
      const ContactGap& c = *s.contact;
      nlohmann::json pairs = nlohmann::json::array();
      for (const auto& p : c.pairs) pairs.push_back({p[0], p[1]});
      js["contact"] = {{"kind", c.kind},
                       {"measured", c.measured},
                       {"pairs", pairs},
                       {"result_distance_percent", c.result},
                       {"reference_distance_percent", c.reference},
                       {"gap_percent", c.gap()}};
    }
    shapes.push_back(js);
  }
  j["shapes"] = shapes;
  if (with_regions) {
    nlohmann::json regions = nlohmann::json::array();
    for (const auto& r : e.regions)
      regions.push_back({{"region", r.region}, {"shapes", r.shapes}, {"mean_percent", r.mean}});
    j["regions"] = regions;
  }
  return j;
}

}  // namespace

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

std::string evaluation_json(const Evaluation& result, const Evaluation* baseline, const Regions* regions) {
  nlohmann::json j;
  j["result"] = to_json(result, regions != nullptr);
  if (baseline) j["baseline"] = to_json(*baseline, regions != nullptr);
  if (regions) j["regions_source"] = regions->source;
  return j.dump(2) + "\n";
}

std::string suggestion_json(const std::string& source_path, int region_count, bool mirror,
                            const std::vector<Suggestion>& ranking) {
  nlohmann::json j;
  j["source"] = source_path;
  j["regions"] = region_count;
  j["mirror"] = mirror;
  nlohmann::json picks = nlohmann::json::array();
  for (const Suggestion& s : ranking)
    picks.push_back({{"name", s.name}, {"mirrored", s.mirrored}, {"unexplained", s.unexplained}});
  j["ranking"] = picks;
  return j.dump(2) + "\n";
}

}  // namespace keysmith
