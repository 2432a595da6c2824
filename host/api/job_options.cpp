// The table of job options (host/api/job_options.h).
#include "host/api/job_options.h"

#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "compute/backend_choice.h"
#include "compute/math/parallel_for.h"
#include "host/api/option_values.h"
#include "host/batch/output_writer.h"
#include "host/batch/shards.h"
#include "host/core/errors.h"
#include "host/method/amplitude.h"
#include "host/method/region_weights.h"
#include "host/method/training_set.h"

namespace keysmith {
namespace {

std::string number_text(double x) {
  std::ostringstream s;
  s << x;
  return s.str();
}

// Numbers in the fingerprint: every digit, so that two values that differ
// anywhere give two fingerprints.
std::string exact_text(double x) {
  std::ostringstream s;
  s.precision(17);
  s << x;
  return s.str();
}

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const std::string& item : items) out += (out.empty() ? "" : ",") + item;
  return out;
}

std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

// "(default 0.3; 0: hard borders)": help texts name their default through
// {default}, filled in from include/keysmith/options.h.
std::string with_default(std::string help, const std::string& value) {
  const std::string slot = "{default}";
  if (const size_t at = help.find(slot); at != std::string::npos) help.replace(at, slot.size(), value);
  return help;
}

template <class Parse>
auto choice(Parse parse, const std::string& text) {
  try {
    return parse(text);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
}

// The characters and the output.
std::vector<JobOption> character_options() {
  using R = JobRequest;
  using K = OptionKind;
  using Role = OptionRole;
  return {
      {"source", "SRC", "the source character: its neutral and the expressions to carry over", "", '\0', false, K::path,
       Role::result, [](R& r, const std::string& v) { r.source = v; }, [](const R& r) { return r.source; }},
      {"target", "TGT", "the target character's neutral",
       "the target character: its neutral and the artist's example shapes", '\0', false, K::path, Role::result,
       [](R& r, const std::string& v) { r.target = v; }, [](const R& r) { return r.target; }},
      {"out", "OUT.glb",
       "the transferred shapes: a .glb with a morph target per expression,\nor a folder for OBJ files",
       "the retargeted shapes: a .glb with a morph target per expression,\nor a folder for OBJ files", '\0', false,
       K::path, Role::output, [](R& r, const std::string& v) { r.out = v; }, [](const R& r) { return r.out; }},
  };
}

// retarget's own: the examples, the regions, the blend's weights, the mirror.
std::vector<JobOption> retarget_options(const RetargetOptions& d) {
  using R = JobRequest;
  using K = OptionKind;
  using Role = OptionRole;
  return {
      {"examples", "a,b,c",
       "which target shapes are training examples (default: every target\nshape paired with a source expression)", "",
       '\0', true, K::list, Role::result, [](R& r, const std::string& v) { r.options.examples = split(v); },
       [](const R& r) { return join(r.options.examples); }},
      {"correction", "amplitude|mapping|both",
       with_default("what the examples teach: each vertex's amplitude against plain\ntransfer (amplitude), the "
                    "paper's per-triangle mappings blended per\nregion (mapping: the options below are its), or "
                    "both (default {default})",
                    d.correction),
       "", '\0', true, K::text, Role::result,
       [](R& r, const std::string& v) {
         choice(parse_correction, v);
         r.options.correction = v;
       },
       [](const R& r) { return r.options.correction; }},
      {"regions", "REG|one|auto",
       "region labels per triangle or vertex, one region (the default), or\nautomatic regions from the examples (auto; "
       "--region-count or\n--soft-border without --regions also mean auto)",
       "", '\0', true, K::path, Role::result, [](R& r, const std::string& v) { r.options.regions = v; },
       [](const R& r) { return r.options.regions; }},
      {"region-count", "K",
       with_default("automatic regions to make (default {default}; means --regions auto)",
                    std::to_string(d.region_count)),
       "", '\0', true, K::count, Role::result,
       [](R& r, const std::string& v) { r.options.region_count = parse_int("region-count", v, 1); },
       [](const R& r) { return std::to_string(r.options.region_count); }},
      {"soft-border", "S",
       with_default("blend region weights across borders with a Gaussian of S times\nthe bounding-box diagonal "
                    "(default {default}; 0: hard borders)",
                    number_text(d.soft_border)),
       "", '\0', true, K::number, Role::result,
       [](R& r, const std::string& v) { r.options.soft_border = parse_number("soft-border", v, 0.0); },
       [](const R& r) { return exact_text(r.options.soft_border); }},
      {"pose-space", "S",
       with_default("share of each triangle's blend weights taken from how closely its\ntransferred gradient "
                    "matches each example's (default {default}; 0: region\nweights only, as the paper)",
                    number_text(d.pose_space)),
       "", '\0', true, K::number, Role::result,
       [](R& r, const std::string& v) { r.options.pose_space = parse_number("pose-space", v, 0.0, 1.0); },
       [](const R& r) { return exact_text(r.options.pose_space); }},
      {"weights", "bounded|clamped", with_default("the region weight solve (default {default})", d.weights), "", '\0',
       true, K::text, Role::result,
       [](R& r, const std::string& v) {
         choice(parse_weight_solve, v);
         r.options.weights = v;
       },
       [](const R& r) { return r.options.weights; }},
      {"mirror", "own|blend|off",
       "a one-sided example (eyeBlinkLeft) mirrored becomes the opposite\nexpression's example: for its result only "
       "(own, default), also in\nevery other shape's blend (blend), or not made (off)",
       "", '\0', true, K::text, Role::result,
       [](R& r, const std::string& v) {
         choice(parse_mirror_use, v);
         r.options.mirror = v;
       },
       [](const R& r) { return r.options.mirror; }},
      {"no-mirror", "", "the same as --mirror off", "", '\0', true, K::flag, Role::result,
       [](R& r, const std::string&) { r.options.mirror = "off"; }, nullptr},
  };
}

// How the characters pair: names, markers, the correspondence, which shapes and meshes.
std::vector<JobOption> pairing_options(const RetargetOptions& d) {
  using R = JobRequest;
  using K = OptionKind;
  using Role = OptionRole;
  return {
      {"pairs", "P.tsv",
       "source_name<TAB>target_name per line: which source expression makes\nwhich target shape (default: the same "
       "names, ARKit spellings matched)",
       "", '\0', false, K::path, Role::result, [](R& r, const std::string& v) { r.options.pairs = v; },
       [](const R& r) { return r.options.pairs; }},
      {"markers", "M.txt",
       "marker pairs (source_vertex target_vertex label per line) for\ncharacters of different topology", "", '\0',
       false, K::path, Role::result, [](R& r, const std::string& v) { r.options.markers = v; },
       [](const R& r) { return r.options.markers; }},
      // A cache whose numbers round-trip exactly: the result does not depend on it.
      {"correspondence", "C.txt",
       "reuse the correspondence saved there for this pair and these\nmarkers, else compute it and save it there "
       "(needs --markers)",
       "", '\0', false, K::path, Role::run, [](R& r, const std::string& v) { r.options.correspondence = v; },
       [](const R& r) { return r.options.correspondence; }},
      {"keep-rest", "F",
       with_default("with --markers: target triangles farther than F times the diagonal\nfrom the fitted source's "
                    "surface (a neck or mouth socket the source\nlacks) keep their rest shape and bend with their "
                    "neighbours instead\nof copying a far source triangle (default {default}; 0: off)",
                    number_text(d.keep_rest)),
       "", '\0', false, K::number, Role::result,
       [](R& r, const std::string& v) { r.options.keep_rest = parse_number("keep-rest", v, 0.0, 1.0); },
       [](const R& r) { return exact_text(r.options.keep_rest); }},
      {"only", "a,b,c", "produce only these source expressions", "", '\0', false, K::list, Role::result,
       [](R& r, const std::string& v) { r.options.only = split(v); }, [](const R& r) { return join(r.options.only); }},
      {"source-mesh", "NAME",
       "which mesh of a glTF source with several (a mesh or node name;\nBlender's Face.001 matches Face); default: "
       "its only mesh, else\nits only mesh with morph targets",
       "", '\0', false, K::text, Role::result, [](R& r, const std::string& v) { r.source_mesh = v; },
       [](const R& r) { return r.source_mesh; }},
      {"target-mesh", "NAME", "the same for the target", "", '\0', false, K::text, Role::result,
       [](R& r, const std::string& v) { r.target_mesh = v; }, [](const R& r) { return r.target_mesh; }},
      // The fingerprint names the backend that ran instead (job_fingerprint).
  };
}

// Where and how the job runs, and what it reports: never what it computes,
// except --no-normals.
std::vector<JobOption> run_options(const RetargetOptions& d) {
  using R = JobRequest;
  using K = OptionKind;
  using Role = OptionRole;
  return {
      {"backend", "auto|cpu|vulkan|reference",
       "where the per-triangle kernels run: auto (default) takes a Vulkan\nGPU, else cpu (float32 SIMD on every "
       "core); vulkan any Vulkan\ndevice, lavapipe included; reference the double-precision CPU\ncode the others are "
       "tested against (slow)",
       "", '\0', false, K::text, Role::run,
       [](R& r, const std::string& v) {
         choice(parse_backend_choice, v);
         r.options.backend = v;
       },
       [](const R& r) { return r.options.backend; }},
      {"device", "NAME", "Vulkan device index or name substring (or $KEYSMITH_DEVICE)", "", '\0', false, K::text,
       Role::run, [](R& r, const std::string& v) { r.options.device = v; },
       [](const R& r) { return r.options.device; }},
      {"report", "R.json",
       "per-shape status, residuals, weights; timings per stage; the\nversion, inputs and options of the run", "", '\0',
       false, K::path, Role::output, [](R& r, const std::string& v) { r.report = v; },
       [](const R& r) { return r.report; }},
      {"batch", "N",
       with_default("shapes per kernel batch (default {default}, at most " + std::to_string(defaults::max_batch) + ")",
                    std::to_string(d.batch)),
       "", '\0', false, K::count, Role::run,
       [](R& r, const std::string& v) { r.options.batch = parse_int("batch", v, 1, defaults::max_batch); },
       [](const R& r) { return std::to_string(r.options.batch); }},
      // At most max_threads(): a shared machine (parallel_for.h).
      {"threads", "N", "worker threads (default: every core, or $KEYSMITH_THREADS)", "", '\0', false, K::count,
       Role::run,
       [](R& r, const std::string& v) {
         r.options.threads = parse_int("threads", v, 1, static_cast<int>(max_threads()));
       },
       [](const R& r) { return r.options.threads ? std::to_string(r.options.threads) : std::string(); }},
      {"no-normals", "",
       "a GLB without normals (about half the size; viewers shade it\nflat). Normals are left out on their own, with "
       "a note, when the\nshapes could pass the 4 GiB a GLB holds with them",
       "", '\0', false, K::flag, Role::result, [](R& r, const std::string&) { r.normals = false; },
       [](const R& r) { return std::string(r.normals ? "no" : "yes"); }},
      {"shard", "I/N", "only the I-th of N contiguous parts of the shapes, written as a\npart for `keysmith merge`", "",
       '\0', false, K::text, Role::part,
       [](R& r, const std::string& v) {
         try {
           parse_shard(v);
         } catch (const std::invalid_argument& e) {
           throw UsageError(e.what());
         }
         r.shard = v;
       },
       [](const R& r) { return r.shard; }},
      {"resume", "",
       "continue a killed run of the same command from the shapes it\nfinished (kept in OUT.glb.partial/; any changed "
       "input or option\nstarts afresh, saying why)",
       "", '\0', false, K::flag, Role::run, [](R& r, const std::string&) { r.resume = true; },
       [](const R& r) { return std::string(r.resume ? "yes" : "no"); }},
      {"verbose", "", "also the time of each stage, on stderr", "", 'v', false, K::flag, Role::run,
       [](R& r, const std::string&) { r.verbose = true; },
       [](const R& r) { return std::string(r.verbose ? "yes" : "no"); }},
      {"quiet", "",
       "no progress, notes or summary; errors only (progress: a bar on a\nterminal, else a line every "
       "$KEYSMITH_PROGRESS_SECONDS, default 10)",
       "", 'q', false, K::flag, Role::run, [](R& r, const std::string&) { r.quiet = true; },
       [](const R& r) { return std::string(r.quiet ? "yes" : "no"); }},
  };
}

// The whole table, in the order the help lists it.
std::vector<JobOption> make_table() {
  const RetargetOptions d;
  std::vector<JobOption> t = character_options();
  for (std::vector<JobOption> part : {retarget_options(d), pairing_options(d), run_options(d)})
    t.insert(t.end(), std::make_move_iterator(part.begin()), std::make_move_iterator(part.end()));
  return t;
}

// The file the library's code is in: the executable it is linked into, or
// libkeysmith.so, or the Python module; what the fingerprint hashes as the
// program.
std::string library_file() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&library_file), &info) != 0 && info.dli_fname && *info.dli_fname) {
    std::error_code ec;
    const std::filesystem::path p = std::filesystem::canonical(info.dli_fname, ec);
    if (!ec) return p.string();
  }
  return "/proc/self/exe";
}

}  // namespace

const std::vector<JobOption>& job_option_table() {
  static const std::vector<JobOption> table = make_table();
  return table;
}

std::vector<const JobOption*> job_options_of(const std::string& command) {
  std::vector<const JobOption*> out;
  for (const JobOption& o : job_option_table())
    if (command == "retarget" || !o.retarget_only) out.push_back(&o);
  return out;
}

JobOptions method_options(const RetargetOptions& o, bool retarget) {
  JobOptions job;
  job.only = o.only;
  job.batch_size = o.batch;
  if (retarget) {
    job.examples = o.examples;
    job.correction = choice(parse_correction, o.correction);
    job.automatic_regions = o.regions == "auto";
    job.automatic_region_count = o.region_count;
    job.soft_border = o.soft_border;
    job.pose_space_share = o.pose_space;
    job.mirror = choice(parse_mirror_use, o.mirror);
    job.weight_solve = choice(parse_weight_solve, o.weights);
  }
  return job;
}

void check_options(const RetargetOptions& o, bool retarget, OptionNames names) {
  const bool cli = names == OptionNames::command_line;
  // "--pose-space" / "pose_space"; "'2'" / "2".
  const auto named = [cli](std::string option) {
    if (cli) return "--" + option;
    std::replace(option.begin(), option.end(), '-', '_');
    return option;
  };
  const auto got = [cli](const std::string& value) { return cli ? "'" + value + "'" : value; };
  const auto whole = [&](const char* option, int value, int lo, int hi, const std::string& range) {
    if (value < lo || value > hi)
      throw UsageError(named(option) + " needs a whole number " + range + ", got " + got(std::to_string(value)));
  };
  // The command line refuses infinities whatever the range, as parse_number does.
  const auto number = [&](const char* option, double value, double lo, double hi) {
    if (value >= lo && value <= hi && (!cli || std::isfinite(value))) return;
    std::ostringstream message;
    message << named(option) << " needs " << (cli ? "a finite number" : "a number");
    if (cli && hi == HUGE_VAL)
      message << " of at least " << lo;
    else
      message << " from " << lo << " to " << hi;
    message << ", got " << got(number_text(value));
    throw UsageError(message.str());
  };
  const int threads = static_cast<int>(max_threads());
  whole("batch", o.batch, 1, defaults::max_batch, "from 1 to " + std::to_string(defaults::max_batch));
  whole("threads", o.threads, 0, threads, (cli ? "from 1 to " : "from 0 (every core) to ") + std::to_string(threads));
  number("keep-rest", o.keep_rest, 0.0, 1.0);
  if (!o.correspondence.empty() && o.markers.empty())
    throw UsageError(named("correspondence") + " needs " + named("markers") +
                     " (the saved file is checked against them)");
  if (retarget) {
    whole("region-count", o.region_count, 1, std::numeric_limits<int>::max(), "of at least 1");
    number("soft-border", o.soft_border, 0.0, HUGE_VAL);
    number("pose-space", o.pose_space, 0.0, 1.0);
    choice(parse_correction, o.correction);
    choice(parse_mirror_use, o.mirror);
    choice(parse_weight_solve, o.weights);
  }
  choice(parse_backend_choice, o.backend);
}

void check_job(const JobRequest& r) {
  if (r.command != "transfer" && r.command != "retarget")
    throw UsageError("command '" + r.command + "' is not transfer or retarget");
  check_options(r.options, r.command == "retarget", OptionNames::command_line);
  if (r.source.empty()) throw UsageError("missing --source");
  if (r.target.empty()) throw UsageError("missing --target");
  if (r.out.empty()) throw UsageError("missing --out");
  // A .glb, or an OBJ folder for sets too large to be useful as one file.
  if (!is_glb_output(r.out) && !std::filesystem::path(r.out).extension().empty())
    throw UsageError("--out must name a .glb file or a folder (for OBJ files), not '" + r.out + "'");
  if (!r.shard.empty()) {
    try {
      parse_shard(r.shard);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    if (!is_glb_output(r.out)) throw UsageError("--shard writes GLB parts for `keysmith merge`: give a .glb --out");
  }
  if (r.quiet && r.verbose) throw UsageError("give --quiet or --verbose, not both");
}

JobRequest plan_job(const std::string& command, const std::map<std::string, std::string>& given) {
  JobRequest r;
  r.command = command;
  for (const JobOption* option : job_options_of(command))
    if (const auto it = given.find(option->name); it != given.end()) option->apply(r, it->second);
  // "objs/" is the OBJ folder objs: its staging folder and state go beside it.
  while (r.out.size() > 1 && r.out.back() == '/') r.out.pop_back();
  // Without --regions, one region; a count or border width of automatic
  // regions asks for automatic regions.
  if (command == "retarget" && !given.count("regions") && (given.count("region-count") || given.count("soft-border")))
    r.options.regions = "auto";
  if (given.count("no-mirror") && given.count("mirror")) throw UsageError("give --mirror or --no-mirror, not both");
  check_job(r);
  return r;
}

Fingerprint job_fingerprint(const JobRequest& r, const std::string& backend, bool state) {
  Fingerprint f;
  f.add_value("command", r.command);
  f.add_file("keysmith program", library_file());
  f.add_value("backend", backend);
  for (const JobOption* option : job_options_of(r.command)) {
    if (!option->value || !(option->role == OptionRole::result || (state && option->role == OptionRole::part)))
      continue;
    const std::string role = option->kind == OptionKind::path && (option->name == "source" || option->name == "target")
                                 ? option->name
                                 : "--" + option->name;
    const std::string value = option->value(r);
    const bool file =
        option->kind == OptionKind::path && !value.empty() && !(option->name == "regions" && is_region_keyword(value));
    if (file)
      f.add_file(role, value);
    else
      f.add_value(role, value);
  }
  return f;
}

std::string job_options_json(const JobRequest& r) {
  JobRequest plain;
  plain.command = r.command;
  nlohmann::json options = nlohmann::json::object();
  for (const JobOption* option : job_options_of(r.command)) {
    if (!option->value) continue;
    const std::string value = option->value(r);
    if (value == option->value(plain)) continue;
    if (option->kind == OptionKind::flag)
      options[option->name] = true;
    else
      options[option->name] = value;
  }
  return options.dump();
}

}  // namespace keysmith
