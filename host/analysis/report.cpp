#include "host/analysis/report.h"

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "host/core/atomic_file.h"
#include "host/core/errors.h"
#include "host/core/huge_pages.h"

namespace keysmith {

namespace {

nlohmann::json to_json(const Evaluation& e, bool with_regions) {
  nlohmann::json j;
  j["diagonal"] = e.diagonal;
  j["moving_threshold"] = e.moving_threshold;
  j["mean_of_means_percent"] = e.mean_of_means();
  j["mean_drift_percent"] = e.mean_drift();
  j["mean_of_reference_moving_means_percent"] = e.mean_of_reference_moving_means();
  // Over all vertices (ShapeScore::relative_l2, best_scale, scaled_relative_l2).
  j["mean_relative_l2_percent"] = e.mean_relative_l2();
  j["pooled_relative_l2_percent"] = e.pooled_relative_l2();
  j["mean_best_scale"] = e.mean_best_scale();
  j["mean_scaled_relative_l2_percent"] = e.mean_scaled_relative_l2();
  // Spikes: the worst vertex of any scored shape, and the shapes with
  // vertices more than far_vertex_percent off.
  j["worst_vertex_percent"] = e.worst_vertex();
  j["worst_vertex_shape"] = e.worst_shape();
  j["far_vertex_percent"] = kFarVertexPercent;
  j["shapes_with_far_vertices"] = e.far_shape_count();
  // Of the far vertices, those the result moves less than the artist does
  // (ShapeScore::far_short): short of the artist's motion, not beyond it.
  j["far_vertices"] = e.far_vertex_count();
  j["far_vertices_short"] = e.far_short_count();
  j["unmatched"] = e.unmatched;
  j["unmatched_combinations"] = e.unmatched_combinations;
  nlohmann::json shapes = nlohmann::json::array();
  for (const auto& s : e.shapes) {
    nlohmann::json js = {{"name", s.name},
                         {"reference", s.reference},
                         {"moving", s.moving},
                         {"mean_percent", s.mean},
                         {"p95_percent", s.p95},
                         {"max_percent", s.max},
                         {"far_vertices", s.far},
                         {"drift_percent", s.drift},
                         {"reference_moving_mean_percent", s.reference_moving_mean},
                         {"relative_l2_percent", s.relative_l2},
                         {"best_scale", s.best_scale},
                         {"scaled_relative_l2_percent", s.scaled_relative_l2},
                         {"flipped", s.flipped},
                         {"reference_flipped", s.reference_flipped}};
    js["far_vertices_short"] = s.far_short;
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

namespace {

nlohmann::json job_summary(const JobResult& result) {
  using nlohmann::json;
  json j;
  j["format_version"] = kReportFormatVersion;
  j["keysmith_version"] = KEYSMITH_VERSION;
  j["command"] = result.command;
  if (!result.options_json.empty()) j["options"] = json::parse(result.options_json);
  if (!result.inputs_json.empty()) j["inputs"] = json::parse(result.inputs_json);
  j["backend"] = result.backend;
  j["huge_pages"] = transparent_huge_pages();  // explains timings (host/core/huge_pages.h)
  j["regions"] = result.region_count;
  j["examples"] = result.example_names;
  j["notes"] = result.notes;
  j["warnings"] = result.warnings;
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
  j["shape_count"] = result.shape_count;
  j["failed"] = result.failed_count();
  if (result.shape_total >= 0) {
    // Progress counts: of shapes_total, shape_count are done; `resumed` of
    // them (and resumed_failed of the failures) by the run this one resumed.
    j["shapes_total"] = result.shape_total;
    j["resumed"] = result.resumed;
    j["resumed_failed"] = result.resumed_failed;
    j["computed"] = result.shape_count - result.resumed;
  }
  return j;
}

nlohmann::json shape_entry(const ShapeResult& s) {
  using nlohmann::json;
  json e;
  e["name"] = s.name;
  e["source"] = s.source_name;
  e["status"] = s.status == ShapeStatus::ok ? "ok" : "failed";
  if (!s.error.empty()) e["error"] = s.error;
  e["solve_residual"] = s.solve_residual;
  e["overshoot"] = s.overshoot;
  if (!s.mirrored_from.empty()) {
    e["mirrored_from"] = s.mirrored_from;
    if (std::isfinite(s.training_error)) e["training_reproduction_error"] = s.training_error;
  }
  if (s.training) {
    e["training"] = true;
    // A fraction of the bounding-box diagonal; absent where no mapping chain ran.
    if (std::isfinite(s.training_error)) e["training_reproduction_error"] = s.training_error;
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
  return e;
}

// `text` with every line but the first indented by `spaces`.
std::string indented(const std::string& text, int spaces) {
  std::string out;
  const std::string pad(static_cast<size_t>(spaces), ' ');
  for (char c : text) {
    out += c;
    if (c == '\n') out += pad;
  }
  return out;
}

}  // namespace

std::string report_json(const JobResult& result) {
  nlohmann::json j = job_summary(result);
  nlohmann::json shapes = nlohmann::json::array();
  for (const ShapeResult& s : result.shapes) shapes.push_back(shape_entry(s));
  j["shapes"] = shapes;
  return j.dump(2) + "\n";
}

JobReportWriter::JobReportWriter(std::string path, std::string entries_path)
    : path_(std::move(path)),
      entries_path_(entries_path.empty() ? path_ + ".tmp-" + std::to_string(::getpid()) + ".shapes"
                                         : std::move(entries_path)) {
  remove_stale_temporaries(path_);
  entries_ = std::fopen(entries_path_.c_str(), "wb");
  if (!entries_) throw InputError(path_ + ": cannot write: " + std::strerror(errno));
}

JobReportWriter::~JobReportWriter() {
  if (entries_) std::fclose(entries_);
  std::remove(entries_path_.c_str());
}

std::string shape_report_entry(const ShapeResult& shape) { return shape_entry(shape).dump(2); }

void JobReportWriter::add_entry(const std::string& text) {
  const std::string entry = (count_++ ? ",\n    " : "    ") + indented(text, 4);
  if (std::fwrite(entry.data(), 1, entry.size(), entries_) != entry.size())
    throw InputError(path_ + ": cannot write: disk full or I/O error");
}

void JobReportWriter::finish(const JobResult& summary) {
  if (std::fflush(entries_) != 0) throw InputError(path_ + ": cannot write: disk full or I/O error");
  std::fclose(entries_);
  entries_ = nullptr;
  // {summary..., "shapes": [entries]}: the summary's closing brace is replaced
  // by the array, streamed from the entries file.
  std::string head = job_summary(summary).dump(2);
  head.erase(head.rfind('}'));
  while (!head.empty() && (head.back() == '\n' || head.back() == ' ')) head.pop_back();
  head += ",\n  \"shapes\": [" + std::string(count_ ? "\n" : "");
  const std::string tail = std::string(count_ ? "\n  " : "") + "]\n}\n";
  const std::string temp = path_ + ".tmp-" + std::to_string(::getpid());
  std::FILE* out = std::fopen(temp.c_str(), "wb");
  if (!out) throw InputError(path_ + ": cannot write: " + std::strerror(errno));
  bool ok = std::fwrite(head.data(), 1, head.size(), out) == head.size();
  if (std::FILE* in = std::fopen(entries_path_.c_str(), "rb")) {
    char buffer[1 << 16];
    for (size_t n; ok && (n = std::fread(buffer, 1, sizeof buffer, in)) > 0;) ok = std::fwrite(buffer, 1, n, out) == n;
    std::fclose(in);
  } else {
    ok = false;
  }
  ok = ok && std::fwrite(tail.data(), 1, tail.size(), out) == tail.size();
  ok = (std::fclose(out) == 0) && ok;
  if (!ok || std::rename(temp.c_str(), path_.c_str()) != 0) {
    std::remove(temp.c_str());
    throw InputError(path_ + ": cannot write: disk full or I/O error");
  }
}

std::string evaluation_json(const Evaluation& result, const Evaluation* baseline, const Regions* regions) {
  nlohmann::json j;
  j["format_version"] = kReportFormatVersion;
  j["keysmith_version"] = KEYSMITH_VERSION;
  j["result"] = to_json(result, regions != nullptr);
  if (baseline) j["baseline"] = to_json(*baseline, regions != nullptr);
  if (regions) j["regions_source"] = regions->source;
  return j.dump(2) + "\n";
}

std::string suggestion_json(const std::string& source_path, int region_count, bool mirror,
                            const SuggestionRanking& ranking) {
  nlohmann::json j;
  j["format_version"] = kReportFormatVersion;
  j["keysmith_version"] = KEYSMITH_VERSION;
  j["source"] = source_path;
  j["regions"] = region_count;
  j["mirror"] = mirror;
  j["have"] = ranking.have;
  j["unexplained_by_have"] = ranking.unexplained_by_have;
  nlohmann::json picks = nlohmann::json::array();
  for (const Suggestion& s : ranking.picks)
    picks.push_back({{"name", s.name}, {"mirrored", s.mirrored}, {"unexplained", s.unexplained}});
  j["ranking"] = picks;
  return j.dump(2) + "\n";
}

}  // namespace keysmith
