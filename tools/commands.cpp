#include "tools/commands.h"

#include <stdexcept>
#include <string>

#include "host/api/job_options.h"
#include "host/method/auto_regions.h"

namespace keysmith::cli {

const char* const kExitCodesHelp =
    "exit codes: 0 success, 1 usage error, 2 bad input, 3 numerical failure,\n"
    "            4 some shapes failed (the rest written), 5 compute device unavailable or failed\n";

const OptionSpec* CommandSpec::find(const std::string& option) const {
  for (const OptionSpec& o : options)
    if (o.name == option) return &o;
  return nullptr;
}

namespace {

const char* const kCharacterFiles =
    "SRC and TGT are .glb/.gltf files or OBJ folders (Neutral.obj + <name>.obj, frames in\n"
    "natural order); OUT is a .glb, or a folder for OBJ files (sets too large for one file).\n";

// Options several commands share, defined once so their help reads the same.
const OptionSpec kPairs{"pairs", "P.tsv",
                        "source_name<TAB>target_name per line: which source expression makes\n"
                        "which target shape (default: the same names, ARKit spellings matched)"};
const OptionSpec kMarkers{"markers", "M.txt",
                          "marker pairs (source_vertex target_vertex label per line) for\n"
                          "characters of different topology"};
const OptionSpec kCorrespondence{"correspondence", "C.txt",
                                 "reuse the correspondence saved there for this pair and these\n"
                                 "markers, else compute it and save it there (needs --markers)"};
const OptionSpec kOnly{"only", "a,b,c", "produce only these source expressions"};
// The job table's option of that name, for commands that share it.
OptionSpec job_option(const std::string& name) {
  for (const JobOption& o : job_option_table())
    if (o.name == name) return {o.name, o.placeholder, o.help, o.short_name};
  throw std::logic_error("no option --" + name + " in the job option table");
}
const OptionSpec kVerbose = job_option("verbose");
const OptionSpec kQuiet = job_option("quiet");
// The options of transfer and retarget: the library's job option table
// (host/api/job_options.h), which also makes the fingerprint, the typed
// request and the manifest's keys.
std::vector<OptionSpec> job_options(const std::string& command) {
  std::vector<OptionSpec> out;
  for (const JobOption* o : job_options_of(command))
    out.push_back({o->name, o->placeholder,
                   command == "retarget" && !o->retarget_help.empty() ? o->retarget_help : o->help, o->short_name});
  return out;
}

CommandSpec transfer_spec() {
  CommandSpec c;
  c.name = "transfer";
  c.synopsis = "--source SRC --target TGT --out OUT.glb [options]";
  c.summary = "plain deformation transfer of every source expression onto the target";
  c.options = job_options("transfer");
  c.notes = kCharacterFiles;
  return c;
}

CommandSpec retarget_spec() {
  CommandSpec c;
  c.name = "retarget";
  c.synopsis = "--source SRC --target TGT --out OUT.glb [options]";
  c.summary =
      "the full method: deformation transfer corrected, per triangle and region, the way\n"
      "the target's own shapes (the artist's examples) differ from plain transfer";
  c.options = job_options("retarget");
  c.notes = kCharacterFiles;
  return c;
}

CommandSpec evaluate_spec() {
  CommandSpec c;
  c.name = "evaluate";
  c.synopsis = "--result OUT.glb --reference REF.glb [options]";
  c.summary =
      "per-shape error against the artist's shapes, in % of the reference's bounding-box\n"
      "diagonal: mean, p95 and max over the moving vertices, far vertices (short of the\n"
      "artist's motion or beyond it), flipped triangles, per-region scores, eyelid and lip\n"
      "contact gaps";
  c.options = {
      {"result", "OUT.glb", "the shapes to score (a result of transfer or retarget)"},
      {"reference", "REF.glb", "the artist's shapes of the same character"},
      {"baseline", "B.glb", "a second result scored on the same pairs, shown beside"},
      {"training", "TGT", "leave this file's shapes (the training examples) out of the score"},
      {"exclude", "a,b", "leave these shapes out of the score"},
      kPairs,
      {"regions", "REG", "also a score per region (labels per triangle or vertex)"},
      {"moving-threshold", "F",
       "a vertex counts as moving beyond F of the diagonal in the result or\n"
       "the reference (default 1e-3)"},
      {"blink-shapes", "a,b", "the shapes whose eyelid gap is measured (default: by name)"},
      {"closing-shapes", "a,b", "the shapes whose lip gap is measured (default: by name)"},
      {"contacts", "FILE",
       "contact pairs to measure (`shape a b` per line, 0-based vertices);\n"
       "only these shapes' gaps are measured"},
      {"combinations", "a+b,...|none",
       "sums of shapes scored together (default: jawOpen+mouthClose where\n"
       "both exist; none: no combinations)"},
      {"report", "R.json", "every number of the table, as JSON"},
  };
  return c;
}

CommandSpec markers_spec() {
  CommandSpec c;
  c.name = "markers";
  c.synopsis = "--source SRC --target TGT --out M.txt [options]";
  c.summary =
      "propose marker pairs from same-named expressions and geometric extremes, for the\n"
      "user to edit; prints the quality of the correspondence they give";
  c.options = {
      {"source", "SRC", "the source character"},
      {"target", "TGT", "the target character (other topology)"},
      {"out", "M.txt", "where the proposed markers are written"},
      {"markers", "SEED.txt", "markers to keep, first and unchanged; the rest is proposed around them"},
      kPairs,
  };
  c.notes = kCharacterFiles;
  return c;
}

CommandSpec regions_spec() {
  CommandSpec c;
  c.name = "regions";
  c.synopsis = "--target TGT --out REG [options]";
  c.summary = "automatic regions from the target's artist examples, as retarget --regions auto makes them";
  c.options = {
      {"target", "TGT", "the target character with its example shapes"},
      {"out", "REG", "where the region labels (one per triangle) are written"},
      {"count", "K", "regions to make (default " + std::to_string(kRetargetRegionCount) + ")"},
      {"examples", "a,b", "the shapes the regions follow (default: every shape of the target)"},
      {"position-weight", "W",
       "weight of position against motion in the triangle features\n"
       "(default 100: compact patches; 0: motion alone)"},
      {"seed", "S", "seed of the k-means restarts (default 1)"},
  };
  return c;
}

CommandSpec suggest_spec() {
  CommandSpec c;
  c.name = "suggest";
  c.synopsis = "--source SRC [options]";
  c.summary =
      "ranks source expressions by how much of the whole set they explain as examples:\n"
      "which to sculpt first for a new target";
  c.options = {
      {"source", "SRC", "the source character with its expressions"},
      {"count", "N", "how many expressions to pick (default 5)"},
      {"have", "A,B",
       "the examples already sculpted (source names, or --pairs target names):\n"
       "the ranking goes on from them: which to sculpt next"},
      {"pairs", "P.tsv", "rank only the source expressions this pairs file names"},
      {"regions", "REG|one", "region labels on the source, or one region (default: automatic)"},
      {"region-count", "K", "automatic regions to make (default " + std::to_string(kSuggestRegionCount) + ")"},
      {"no-mirror", "", "a one-sided pick does not also stand for its mirrored side"},
      {"report", "R.json", "the ranking as JSON"},
  };
  return c;
}

// --size, --views, --facing, --samples, --threads (tools/render_cli.h reads them).
std::vector<OptionSpec> render_options(const std::string& size, const std::string& views) {
  return {{"size", "WxH", "image size (default " + size + ")"},
          {"views", "a,b", "front, three-quarter, side (default " + views + ")"},
          {"facing", "+z|-z|+x|-x", "the axis the face looks along (default +z, glTF's)"},
          {"samples", "N", "N x N rays per pixel, 1-8 (default 1)"},
          {"threads", "N", "render threads (default: every core)"}};
}

CommandSpec render_spec() {
  CommandSpec c;
  c.name = "render";
  c.synopsis = "IN --out DIR [options]";
  c.summary = "ray-traced images of each shape of IN (a .glb/.gltf or OBJ folder)";
  c.options = {
      {"out", "DIR", "the folder for the images (SHAPE_VIEW.png)"},
      {"shapes", "a,b", "only these shapes; the neutral is 'neutral' (default: all and the neutral)"},
      {"reference", "REF.glb", "error heat maps: each shape's distance to REF's shape of that name"},
      {"pairs", "P.tsv",
       "REF's shapes also under the result names of this pairs file (a split\n"
       "pair's halves added up, as retarget names that result)"},
      {"heat-max", "PCT", "the heat scale's top, in % of the diagonal (default: from the data)"},
      {"heat-split", "",
       "heat maps in two scales: cool where the shape moves a vertex less than\n"
       "REF does (motion it lacks), warm where it moves it farther"},
      {"sheet", "", "also DIR/sheet.png, every image on one contact sheet"},
      {"exr", "", "also each image as a half-float OpenEXR (linear RGB, alpha: coverage)"},
  };
  const auto shared = render_options("512x512", "front");
  c.options.insert(c.options.end(), shared.begin(), shared.end());
  return c;
}

CommandSpec diff_spec() {
  CommandSpec c;
  c.name = "diff";
  c.synopsis = "A B [options]";
  c.summary =
      "renders two sets shape by shape and says which shapes changed; exit 4 when a shape\n"
      "changed in a view or the sets' shapes differ";
  c.options = {
      {"out", "DIR", "images A | B | difference of every changed shape and view"},
      {"threshold", "PCT", "a shape changed when over PCT % of its pixels did (default 0.1)"},
      {"tolerance", "LEVELS", "a pixel changed when a channel moved over LEVELS/255 (default 3)"},
      {"shapes", "a,b", "only these shapes"},
  };
  const auto shared = render_options("256x256", "front,three-quarter");
  c.options.insert(c.options.end(), shared.begin(), shared.end());
  return c;
}

CommandSpec sheet_spec() {
  CommandSpec c;
  c.name = "sheet";
  c.synopsis = "--columns LABEL=FILE,... --out SHEET.png [options]";
  c.summary = "comparison sheet: one row per expression, one column per file";
  c.options = {
      {"columns", "LABEL=FILE,...", "the files to compare, each under its label"},
      {"out", "SHEET.png", "the sheet"},
      {"rows", "a,b",
       "the expressions to show (default: every one of any column; with\n"
       "--pairs, every result name of the pairs that a column has)"},
      {"pairs", "P.tsv",
       "each file's shapes also under the result names of this pairs file: a\n"
       "source's expressions by their target names, a split pair's halves\n"
       "added up under the source's name, as retarget names that result"},
      {"heat", "LABEL", "heat-map columns: each file's distance to that column's shapes"},
      {"heat-max", "PCT", "the heat scale's top, in % of the diagonal (default: from the data)"},
      {"heat-split", "",
       "heat maps in two scales: cool where a file moves a vertex less than\n"
       "the --heat column does, warm where it moves it farther"},
      {"title", "TEXT", "a title over the sheet"},
  };
  const auto shared = render_options("256x256", "front (one view)");
  c.options.insert(c.options.end(), shared.begin(), shared.end());
  return c;
}

CommandSpec batch_spec() {
  CommandSpec c;
  c.name = "batch";
  c.synopsis = "JOBS.json [options]";
  c.summary =
      "runs the transfer and retarget jobs of a manifest, the work they share done once;\n"
      "exit 4 when a job failed or had failed shapes";
  c.options = {
      {"shard", "I/N", "only the I-th of N parts of the jobs"},
      {"resume", "", "skip the jobs a killed batch finished, continue the one it was in"},
      {"report", "R.json", "every job's summary, as JSON"},
      {"threads", "N", "worker threads of every job (default: every core)"},
      kQuiet,
  };
  c.notes =
      "JOBS.json: {\"jobs\": [{\"command\": \"retarget\", \"source\": \"SRC\", \"target\": \"TGT\",\n"
      "\"out\": \"OUT.glb\", \"examples\": [\"jawOpen\"], ...}]}: every key but \"command\" is a long\n"
      "option of that command; true for a flag; paths relative to the manifest's folder.\n";
  return c;
}

CommandSpec merge_spec() {
  CommandSpec c;
  c.name = "merge";
  c.synopsis = "--out OUT.glb PART...";
  c.summary =
      "joins the shards of one run (--shard I/N), in any order, into the file the\n"
      "unsharded run writes, byte for byte";
  c.options = {{"out", "OUT.glb", "the joined file"}};
  return c;
}

CommandSpec inspect_spec() {
  CommandSpec c;
  c.name = "inspect";
  c.synopsis = "FILE";
  c.summary = "meshes, counts, morph target names, bounding box of a .glb/.gltf or OBJ folder";
  return c;
}

}  // namespace

const std::vector<CommandSpec>& command_specs() {
  static const std::vector<CommandSpec> specs = {
      inspect_spec(), transfer_spec(), retarget_spec(), evaluate_spec(), markers_spec(), regions_spec(),
      suggest_spec(), render_spec(),   diff_spec(),     sheet_spec(),    batch_spec(),   merge_spec(),
  };
  return specs;
}

const CommandSpec& command_spec(const std::string& name) {
  for (const CommandSpec& c : command_specs())
    if (c.name == name) return c;
  throw std::logic_error("no command '" + name + "' in the command table");
}

std::string program_usage() {
  std::string usage =
      "usage: keysmith <command> [options]       (keysmith --version: the version)\n"
      "\n"
      "commands:\n";
  for (const CommandSpec& c : command_specs()) {
    usage += "  " + c.name + " " + c.synopsis + "\n";
    std::string line;
    for (const char ch : c.summary + "\n") {
      if (ch != '\n') {
        line += ch;
        continue;
      }
      usage += "      " + line + "\n";
      line.clear();
    }
  }
  return usage + "\nkeysmith COMMAND --help: that command's options.\n" + kCharacterFiles + "\n" + kExitCodesHelp;
}

}  // namespace keysmith::cli
