// keysmith evaluate: error of a result against the artist's shapes.
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>

#include "host/atomic_file.h"
#include "host/blendshape_io.h"
#include "host/evaluate.h"
#include "host/pairs.h"
#include "tools/cli.h"

namespace keysmith::cli {

namespace ks = keysmith;

int cmd_evaluate(int argc, char** argv) {
  const Options o =
      parse(argc, argv, 2, {"result", "reference", "baseline", "training", "exclude", "pairs", "report",
                            "moving-threshold"});
  if (!o.positional.empty()) throw UsageError("evaluate takes no positional argument '" + o.positional[0] + "'");
  const std::string result_path = o.require("result"), reference_path = o.require("reference");
  const ks::BlendshapeSet reference = ks::read_blendshape_set(reference_path);
  std::optional<std::vector<ks::NamePair>> pairs;
  if (auto p = o.get("pairs")) pairs = ks::read_pairs(*p);
  ks::EvaluateOptions options;
  if (auto training = o.get("training")) options.exclude = ks::read_blendshape_set(*training).names;
  if (auto exclude = o.get("exclude"))
    for (const std::string& name : split_list(*exclude)) options.exclude.push_back(name);
  if (auto t = o.get_number("moving-threshold", 0.0)) options.moving_threshold = *t;
  auto score = [&](const std::string& path) {
    return ks::evaluate(ks::read_blendshape_set(path), path, reference, reference_path, pairs, options);
  };
  const ks::Evaluation ev = score(result_path);
  std::optional<ks::Evaluation> base;
  if (auto b = o.get("baseline")) base = score(*b);
  auto baseline_of = [&](const std::string& name) -> const ks::ShapeScore* {
    if (!base) return nullptr;
    for (const auto& s : base->shapes)
      if (s.name == name) return &s;
    return nullptr;
  };

  std::printf("error against %s, %% of its bounding-box diagonal (%.6g), over vertices moving > %.3g%%\n",
              reference_path.c_str(), ev.diagonal, 100 * ev.moving_threshold);
  std::printf("%-24s %7s %8s %8s %8s%s\n", "shape", "moving", "mean", "p95", "max", base ? "  baseline mean" : "");
  for (const ks::ShapeScore& s : ev.shapes) {
    std::printf("%-24s %7d %8.4f %8.4f %8.4f", s.name.c_str(), s.moving, s.mean, s.p95, s.max);
    if (const ks::ShapeScore* b = baseline_of(s.name)) std::printf("  %13.4f", b->mean);
    std::printf("\n");
  }
  std::printf("%-24s %7zu %8.4f", "mean over shapes", ev.shapes.size(), ev.mean_of_means());
  if (base) std::printf("  %31.4f", base->mean_of_means());
  std::printf("\n");
  for (const std::string& name : ev.unmatched) std::printf("  note: no reference shape for '%s'\n", name.c_str());

  if (auto report = o.get("report")) {
    auto to_json = [](const ks::Evaluation& e) {
      nlohmann::json j;
      j["diagonal"] = e.diagonal;
      j["moving_threshold"] = e.moving_threshold;
      j["mean_of_means_percent"] = e.mean_of_means();
      j["unmatched"] = e.unmatched;
      nlohmann::json shapes = nlohmann::json::array();
      for (const auto& s : e.shapes)
        shapes.push_back({{"name", s.name}, {"reference", s.reference}, {"moving", s.moving},
                          {"mean_percent", s.mean}, {"p95_percent", s.p95}, {"max_percent", s.max}});
      j["shapes"] = shapes;
      return j;
    };
    nlohmann::json j;
    j["result"] = to_json(ev);
    if (base) j["baseline"] = to_json(*base);
    ks::write_text_atomically(*report, j.dump(2) + "\n");
  }
  return 0;
}

}  // namespace keysmith::cli
