// keysmith: generates a target character's blendshapes from a source's, in
// that character's style. A thin front over the library: parse, call, report.
// Every error is one `error:` line naming the file and the cause, and the exit
// code says what kind it was (README, "Exit codes").
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "compute/kernels.h"
#include "compute/vulkan/vulkan_backend.h"
#include "host/atomic_file.h"
#include "host/blendshape_io.h"
#include "host/errors.h"
#include "host/evaluate.h"
#include "host/pairs.h"
#include "host/pipeline.h"
#include "host/regions.h"
#include "host/report.h"

namespace ks = keysmith;

namespace {

constexpr const char* kUsage =
    "usage: keysmith <command> [options]\n"
    "\n"
    "commands:\n"
    "  inspect FILE                      meshes, counts, morph target names, bounding box\n"
    "  transfer --source SRC --target TGT --out OUT.glb [options]\n"
    "                                    plain deformation transfer of every source expression\n"
    "  retarget --source SRC --target TGT --out OUT.glb [options] [--regions REG]\n"
    "                                    the full method: the target's own shapes are the\n"
    "                                    artist's training examples\n"
    "  evaluate --result OUT.glb --reference REF.glb [--baseline B.glb] [--training TGT]\n"
    "           [--pairs P.tsv] [--report R.json]\n"
    "                                    per-shape error against the artist's shapes, in % of\n"
    "                                    the reference's bounding-box diagonal\n"
    "\n"
    "SRC and TGT are .glb/.gltf files or OBJ folders (Neutral.obj + <name>.obj).\n"
    "options:\n"
    "  --pairs P.tsv          source_name<TAB>target_name per line (default: match names)\n"
    "  --markers M.txt        marker pairs for characters of different topology\n"
    "  --only a,b,c           produce only these source expressions\n"
    "  --backend auto|cpu|vulkan   where the per-triangle kernels run (default auto)\n"
    "  --device NAME          Vulkan device index or name substring (or $KEYSMITH_DEVICE)\n"
    "  --report R.json        per-shape status, residuals, weights; timings per stage\n"
    "  --batch N              shapes per kernel batch (default 32)\n"
    "  --weights bounded|clamped   region weight solve (retarget; default bounded)\n"
    "  --examples a,b,c       retarget: which target shapes are training examples\n"
    "                         (default: every target shape paired with a source expression)\n"
    "\n"
    "exit codes: 0 success, 1 usage error, 2 bad input, 3 numerical failure,\n"
    "            4 some shapes failed (the rest written), 5 compute device unavailable or failed\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// --name value options; flags are not needed yet.
struct Options {
  std::vector<std::string> positional;
  std::map<std::string, std::string> values;

  std::optional<std::string> get(const std::string& name) const {
    auto it = values.find(name);
    if (it == values.end()) return std::nullopt;
    return it->second;
  }
  std::string require(const std::string& name) const {
    auto v = get(name);
    if (!v) throw UsageError("missing --" + name);
    return *v;
  }
};

Options parse(int argc, char** argv, int first, const std::set<std::string>& allowed) {
  Options o;
  for (int i = first; i < argc; ++i) {
    std::string a = argv[i];
    if (a.rfind("--", 0) == 0) {
      std::string name = a.substr(2), value;
      const auto eq = name.find('=');
      if (eq != std::string::npos) {
        value = name.substr(eq + 1);
        name = name.substr(0, eq);
      } else {
        if (i + 1 >= argc) throw UsageError("--" + name + " needs a value");
        value = argv[++i];
      }
      if (!allowed.count(name)) throw UsageError("unknown option --" + name);
      if (o.values.count(name)) throw UsageError("--" + name + " given twice");
      o.values[name] = value;
    } else {
      o.positional.push_back(a);
    }
  }
  return o;
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

int inspect(const Options& o) {
  if (o.positional.size() != 1) throw UsageError("inspect takes one FILE");
  const std::string& path = o.positional[0];
  const ks::BlendshapeSet set = ks::read_blendshape_set(path);
  const Eigen::RowVector3d lo = set.neutral.V.colwise().minCoeff(), hi = set.neutral.V.colwise().maxCoeff();
  std::printf("%s\n", path.c_str());
  std::printf("  vertices   %d\n  triangles  %d\n", set.vertex_count(), set.triangle_count());
  std::printf("  bounding box  min (%.6g, %.6g, %.6g)  max (%.6g, %.6g, %.6g)  diagonal %.6g\n", lo(0), lo(1), lo(2),
              hi(0), hi(1), hi(2), ks::bounding_box_diagonal(set.neutral.V));
  std::printf("  morph targets %d\n", set.shape_count());
  for (int k = 0; k < set.shape_count(); ++k) {
    const double moved = (set.shapes[static_cast<size_t>(k)] - set.neutral.V).rowwise().norm().maxCoeff();
    std::printf("    %3d  %-32s max displacement %.6g\n", k, set.names[static_cast<size_t>(k)].c_str(), moved);
  }
  return 0;
}

std::unique_ptr<ks::KernelBackend> select_backend(const std::string& choice, const std::string& device,
                                                  std::vector<std::string>& notes) {
  if (choice == "cpu") return ks::make_cpu_backend();
  if (choice != "vulkan" && choice != "auto") throw UsageError("--backend must be auto, cpu or vulkan");
  try {
    ks::VulkanOptions vo;
    vo.device = device;
    return ks::make_vulkan_backend(vo);
  } catch (const ks::DeviceError& e) {
    if (choice == "vulkan") throw;
    notes.push_back(std::string("no usable Vulkan device, using the CPU backend: ") + e.what());
    return ks::make_cpu_backend();
  }
}

int run_job(const std::string& command, const Options& o) {
  if (!o.positional.empty()) throw UsageError(command + " takes no positional argument '" + o.positional[0] + "'");
  const std::string source_path = o.require("source"), target_path = o.require("target"), out_path = o.require("out");
  if (std::filesystem::path(out_path).extension() != ".glb") throw UsageError("--out must name a .glb file");
  if (o.get("markers"))
    throw UsageError("--markers: marker-driven correspondence between different topologies is not available in this "
                     "version; source and target must share their triangles");
  ks::JobOptions job;
  if (auto only = o.get("only")) job.only = split_list(*only);
  if (auto examples = o.get("examples")) job.examples = split_list(*examples);
  if (auto batch = o.get("batch")) {
    try {
      job.batch_size = std::stoi(*batch);
    } catch (const std::exception&) {
      throw UsageError("--batch needs a positive integer");
    }
    if (job.batch_size < 1) throw UsageError("--batch needs a positive integer");
  }
  if (auto w = o.get("weights")) {
    try {
      job.weight_solve = ks::parse_weight_solve(*w);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }

  const ks::BlendshapeSet source = ks::read_blendshape_set(source_path);
  const ks::BlendshapeSet target = ks::read_blendshape_set(target_path);
  std::optional<std::vector<ks::NamePair>> explicit_pairs;
  const std::string pairs_path = o.get("pairs").value_or("");
  if (!pairs_path.empty()) explicit_pairs = ks::read_pairs(pairs_path);
  const auto names = ks::match_names(source.names, target.names, explicit_pairs, pairs_path);

  std::vector<std::string> backend_notes;
  auto backend = select_backend(o.get("backend").value_or("auto"), o.get("device").value_or(""), backend_notes);

  ks::JobResult result;
  if (command == "transfer") {
    result = ks::run_transfer(source, source_path, target, target_path, names, *backend, job);
  } else {
    const ks::Regions regions = o.get("regions")
                                    ? ks::read_regions(*o.get("regions"), target.neutral.F, target.vertex_count())
                                    : ks::single_region(target.triangle_count());
    result = ks::run_retarget(source, source_path, target, target_path, names, regions, *backend, job);
  }
  result.notes.insert(result.notes.begin(), backend_notes.begin(), backend_notes.end());

  const int failed = result.failed_count();
  for (const ks::ShapeResult& s : result.shapes)
    if (s.status == ks::ShapeStatus::failed)
      std::fprintf(stderr, "error: %s: shape '%s' failed: %s\n", source_path.c_str(), s.source_name.c_str(),
                   s.error.c_str());
  if (!result.shapes.empty() && failed == static_cast<int>(result.shapes.size()))
    throw ks::NumericalError("every shape failed; nothing written");

  const auto start = std::chrono::steady_clock::now();
  ks::write_glb(ks::result_set(target, result), out_path);
  result.timings.emplace_back("write", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  if (auto report = o.get("report")) ks::write_text_atomically(*report, ks::report_json(result));

  std::printf("%s: %zu shapes written to %s (%d failed) with the %s backend\n", command.c_str(),
              result.shapes.size() - static_cast<size_t>(failed), out_path.c_str(), failed, result.backend.c_str());
  for (const std::string& note : result.notes) std::printf("  note: %s\n", note.c_str());
  return failed > 0 ? static_cast<int>(ks::ExitCode::partial) : 0;
}

int evaluate(const Options& o) {
  if (!o.positional.empty()) throw UsageError("evaluate takes no positional argument '" + o.positional[0] + "'");
  const std::string result_path = o.require("result"), reference_path = o.require("reference");
  const ks::BlendshapeSet reference = ks::read_blendshape_set(reference_path);
  std::optional<std::vector<ks::NamePair>> pairs;
  if (auto p = o.get("pairs")) pairs = ks::read_pairs(*p);
  ks::EvaluateOptions options;
  if (auto training = o.get("training")) options.exclude = ks::read_blendshape_set(*training).names;
  if (auto t = o.get("moving-threshold")) {
    try {
      options.moving_threshold = std::stod(*t);
    } catch (const std::exception&) {
      throw UsageError("--moving-threshold needs a number (a fraction of the diagonal)");
    }
  }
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

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs(kUsage, stderr);
    return static_cast<int>(ks::ExitCode::usage);
  }
  const std::string command = argv[1];
  try {
    if (command == "--help" || command == "-h" || command == "help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (command == "inspect") return inspect(parse(argc, argv, 2, {}));
    if (command == "evaluate")
      return evaluate(parse(argc, argv, 2, {"result", "reference", "baseline", "training", "pairs", "report",
                                            "moving-threshold"}));
    if (command == "transfer" || command == "retarget") {
      std::set<std::string> allowed = {"source", "target", "out", "pairs", "markers", "only",
                                       "backend", "device", "report", "batch"};
      if (command == "retarget") allowed.insert({"regions", "weights", "examples"});
      return run_job(command, parse(argc, argv, 2, allowed));
    }
    throw UsageError("unknown command '" + command + "'");
  } catch (const UsageError& e) {
    std::fprintf(stderr, "error: %s\n%s", e.what(), "run `keysmith --help` for usage\n");
    return static_cast<int>(ks::ExitCode::usage);
  } catch (const ks::InputError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return static_cast<int>(ks::ExitCode::bad_input);
  } catch (const ks::NumericalError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return static_cast<int>(ks::ExitCode::numerical);
  } catch (const ks::DeviceError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return static_cast<int>(ks::ExitCode::device);
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "error: out of memory\n");
    return static_cast<int>(ks::ExitCode::numerical);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return static_cast<int>(ks::ExitCode::numerical);
  }
}
