// keysmith transfer / retarget: the method's two jobs over a kernel backend.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>

#include "compute/backend_choice.h"
#include "host/analysis/report.h"
#include "host/core/atomic_file.h"
#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/io/markers.h"
#include "host/io/pairs.h"
#include "host/io/regions.h"
#include "host/method/correspondence/correspondence_cache.h"
#include "host/method/pipeline.h"
#include "tools/cli.h"
#include "tools/exit_code.h"

namespace keysmith::cli {

namespace ks = keysmith;

namespace {

int run_job(const std::string& command, int argc, char** argv) {
  std::set<std::string> allowed = {"source", "target",  "out",    "pairs",  "markers", "correspondence",
                                   "only",   "backend", "device", "report", "batch"};
  if (command == "retarget")
    allowed.insert({"regions", "region-count", "weights", "examples", "soft-border", "mirror"});
  const Options o = parse(argc, argv, 2, allowed,
                          command == "retarget" ? std::set<std::string>{"no-mirror"} : std::set<std::string>{});
  if (!o.positional.empty()) throw UsageError(command + " takes no positional argument '" + o.positional[0] + "'");
  const std::string source_path = o.require("source"), target_path = o.require("target"), out_path = o.require("out");
  if (std::filesystem::path(out_path).extension() != ".glb") throw UsageError("--out must name a .glb file");
  if (o.get("correspondence") && !o.get("markers"))
    throw UsageError("--correspondence needs --markers (the saved file is checked against them)");
  ks::JobOptions job;
  if (auto only = o.get("only")) job.only = split_list(*only);
  if (auto examples = o.get("examples")) job.examples = split_list(*examples);
  if (auto count = o.get_int("region-count", 1)) job.automatic_region_count = *count;
  if (auto soft = o.get_number("soft-border", 0.0)) job.soft_border = *soft;
  if (auto batch = o.get_int("batch", 1)) job.batch_size = *batch;
  if (o.has("no-mirror") && o.get("mirror")) throw UsageError("give --mirror or --no-mirror, not both");
  if (o.has("no-mirror")) job.mirror = ks::MirrorUse::off;
  if (auto m = o.get("mirror")) {
    try {
      job.mirror = ks::parse_mirror_use(*m);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }
  if (auto w = o.get("weights")) {
    try {
      job.weight_solve = ks::parse_weight_solve(*w);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }

  const CharacterPair pair = read_character_pair(o);
  const ks::BlendshapeSet &source = pair.source, &target = pair.target;
  const auto& names = pair.names;

  // Characters of different topology: the marker-driven correspondence,
  // loaded from --correspondence when it was saved for this pair, else solved
  // (and saved there).
  std::optional<ks::ResolvedCorrespondence> correspondence;
  if (auto markers_path = o.get("markers")) {
    const auto markers = ks::read_markers(*markers_path, source.vertex_count(), target.vertex_count());
    correspondence = ks::load_or_solve_correspondence(o.get("correspondence").value_or(""), source.neutral,
                                                      target.neutral, markers, *markers_path);
  }
  const ks::Correspondence* given = correspondence ? &correspondence->correspondence : nullptr;

  std::vector<std::string> backend_notes;
  ks::BackendChoice choice;
  try {
    choice = ks::parse_backend_choice(o.get("backend").value_or("auto"));
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  auto backend = ks::select_backend(choice, o.get("device").value_or(""), backend_notes);

  ks::JobResult result;
  if (command == "transfer") {
    result = ks::run_transfer(source, source_path, target, target_path, names, given, *backend, job);
  } else {
    // --regions FILE, --regions one (the whole mesh), or automatic regions.
    std::optional<ks::Regions> regions;
    if (auto r = o.get("regions"))
      regions = *r == "one" ? ks::single_region(target.triangle_count())
                            : ks::read_regions(*r, target.neutral.F, target.vertex_count());
    result = ks::run_retarget(source, source_path, target, target_path, names, regions ? &*regions : nullptr, given,
                              *backend, job);
  }
  result.notes.insert(result.notes.begin(), backend_notes.begin(), backend_notes.end());
  if (correspondence) {
    result.notes.push_back(correspondence->note);
    for (const std::string& line : ks::quality_notes(correspondence->quality)) result.notes.push_back(line);
  }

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
  return failed > 0 ? static_cast<int>(ExitCode::partial) : 0;
}

}  // namespace

int cmd_transfer(int argc, char** argv) { return run_job("transfer", argc, argv); }
int cmd_retarget(int argc, char** argv) { return run_job("retarget", argc, argv); }

}  // namespace keysmith::cli
