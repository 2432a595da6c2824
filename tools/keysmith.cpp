// keysmith: generates a target character's blendshapes from a source's, in
// that character's style. A thin front over the library: parse, call, report.
// Every error is one `error:` line naming the file and the cause, and the exit
// code says what kind it was (README, "Exit codes").
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "host/core/errors.h"
#include "host/core/huge_pages.h"
#include "tools/cli.h"

namespace ks = keysmith;
namespace fs = std::filesystem;
using namespace keysmith::cli;

namespace {

constexpr const char* kUsage =
    "usage: keysmith <command> [options]       (keysmith --version: the version)\n"
    "\n"
    "commands:\n"
    "  inspect FILE                      meshes, counts, morph target names, bounding box\n"
    "  transfer --source SRC --target TGT --out OUT.glb [options]\n"
    "                                    plain deformation transfer of every source expression\n"
    "  retarget --source SRC --target TGT --out OUT.glb [options] [--regions REG]\n"
    "                                    the full method: the target's own shapes are the\n"
    "                                    artist's training examples\n"
    "  evaluate --result OUT.glb --reference REF.glb [--baseline B.glb] [--training TGT]\n"
    "           [--exclude a,b] [--pairs P.tsv] [--report R.json] [--regions REG]\n"
    "           [--blink-shapes a,b] [--closing-shapes a,b] [--contacts FILE]\n"
    "           [--combinations a+b,...|none] [--moving-threshold F]\n"
    "                                    per-shape error against the artist's shapes, in % of\n"
    "                                    the reference's bounding-box diagonal; flipped triangles,\n"
    "                                    per-region scores, eyelid and lip contact gaps; a vertex\n"
    "                                    counts as moving beyond F of the diagonal (default 1e-3)\n"
    "  markers --source SRC --target TGT --out M.txt [--markers SEED.txt] [--pairs P.tsv]\n"
    "                                    propose marker pairs from same-named expressions and\n"
    "                                    geometric extremes; prints the correspondence's quality\n"
    "  regions --target TGT --out REG [--count K] [--examples a,b] [--position-weight W] [--seed S]\n"
    "                                    automatic regions from the target's artist examples, as\n"
    "                                    retarget makes them (default 72 regions)\n"
    "  suggest --source SRC [--count 5] [--pairs P.tsv] [--regions REG|one] [--region-count K]\n"
    "          [--no-mirror] [--report R.json]\n"
    "                                    ranks source expressions by how much of the whole set\n"
    "                                    they explain as examples: which to sculpt first\n"
    "                                    (--pairs: only expressions the target will have)\n"
    "  render IN --out DIR [--shapes a,b] [--views front,three-quarter,side] [--size 512x512]\n"
    "         [--sheet] [--reference REF.glb [--heat-max PCT]] [--exr] [--facing +z|-z|+x|-x]\n"
    "         [--samples N]   (N x N rays per pixel, 1-8; --threads N for every render command)\n"
    "                                    ray-traced images of each shape (the neutral is 'neutral');\n"
    "                                    --reference: error heat maps; --sheet: DIR/sheet.png\n"
    "  diff A B [--out DIR] [--threshold PCT] [--tolerance LEVELS] [--shapes a,b] [--size 256x256]\n"
    "           [--views ...] [--facing +z|-z|+x|-x] [--samples N]\n"
    "                                    renders both sets shape by shape; exit 4 when a shape has\n"
    "                                    over PCT % of pixels (default 0.1) changed by over LEVELS/255\n"
    "                                    (default 3) in a view, or the sets' shapes differ\n"
    "  sheet --columns LABEL=FILE,... --out SHEET.png [--rows a,b] [--heat LABEL [--heat-max PCT]]\n"
    "        [--title TEXT] [--views front] [--size WxH] [--facing +z|-z|+x|-x] [--samples N]\n"
    "                                    comparison sheet: one row per expression, one column per file;\n"
    "                                    --heat: heat-map columns against that column's shapes\n"
    "  batch JOBS.json [--shard I/N] [--resume] [--report R.json] [--threads N] [--quiet]\n"
    "                                    runs the transfer and retarget jobs of a manifest\n"
    "                                    ({\"jobs\": [{\"command\": \"retarget\", \"source\": ..., ...}]},\n"
    "                                    keys are the commands' long options), the work they\n"
    "                                    share done once; --shard: the I-th of N parts of the jobs;\n"
    "                                    exit 4 when a job failed or had failed shapes\n"
    "  merge --out OUT.glb PART...       joins the shards of one run (--shard I/N), in any order,\n"
    "                                    into the file the unsharded run writes, byte for byte\n"
    "\n"
    "SRC and TGT are .glb/.gltf files or OBJ folders (Neutral.obj + <name>.obj, frames in\n"
    "natural order); OUT is a .glb, or a folder for OBJ files (sets too large for one file).\n"
    "options:\n"
    "  --pairs P.tsv          source_name<TAB>target_name per line (default: match names)\n"
    "  --markers M.txt        marker pairs for characters of different topology\n"
    "  --correspondence C.txt reuse the correspondence saved there for this pair and these\n"
    "                         markers, else compute it and save it there\n"
    "  --only a,b,c           produce only these source expressions\n"
    "  --source-mesh NAME, --target-mesh NAME\n"
    "                         which mesh of a glTF file with several (a mesh or node name;\n"
    "                         Blender's Face.001 matches Face); default: its only mesh, else\n"
    "                         its only mesh with morph targets\n"
    "  --backend auto|cpu|vulkan|reference\n"
    "                         where the per-triangle kernels run: auto (default) takes a\n"
    "                         Vulkan GPU, else cpu (float32 SIMD on every core); vulkan any\n"
    "                         Vulkan device, lavapipe included; reference the double-precision\n"
    "                         CPU code the others are tested against (slow)\n"
    "  --device NAME          Vulkan device index or name substring (or $KEYSMITH_DEVICE)\n"
    "  --report R.json        per-shape status, residuals, weights; timings per stage\n"
    "  --batch N              shapes per kernel batch (default 32)\n"
    "  --threads N            worker threads (default: every core, or $KEYSMITH_THREADS)\n"
    "  --weights bounded|clamped   region weight solve (retarget; default bounded)\n"
    "  --regions REG|one      retarget: region labels per triangle or vertex, or one region;\n"
    "                         default: automatic regions (--region-count, default 72)\n"
    "  --soft-border S        retarget: blend region weights across borders with a Gaussian of\n"
    "                         S times the bounding-box diagonal (default 0.3; 0: hard borders)\n"
    "  --examples a,b,c       retarget: which target shapes are training examples\n"
    "                         (default: every target shape paired with a source expression)\n"
    "  --mirror own|blend|off retarget: a one-sided example (eyeBlinkLeft) mirrored becomes the\n"
    "                         opposite expression's example: its result only (own, default), also\n"
    "                         in every other shape's blend (blend), or not made (off)\n"
    "  --no-mirror            retarget: the same as --mirror off\n"
    "  --no-normals           transfer, retarget: a GLB without normals (about half the size;\n"
    "                         viewers shade it flat). Normals are left out on their own, with\n"
    "                         a note, when the shapes could pass the 4 GiB a GLB holds with them\n"
    "  --shard I/N            transfer, retarget: only the I-th of N contiguous parts of the\n"
    "                         shapes, written as a part for `keysmith merge`\n"
    "  --resume               transfer, retarget: continue a killed run of the same command\n"
    "                         from the shapes it finished (kept in OUT.glb.partial/; any\n"
    "                         changed input or option starts afresh, saying why)\n"
    "  -v, --verbose          transfer, retarget: also the time of each stage, on stderr\n"
    "  -q, --quiet            transfer, retarget: no progress, notes or summary; errors only\n"
    "                         (progress: a bar on a terminal, else a line every\n"
    "                         $KEYSMITH_PROGRESS_SECONDS, default 10, and one at the end)\n"
    "\n"
    "exit codes: 0 success, 1 usage error, 2 bad input, 3 numerical failure,\n"
    "            4 some shapes failed (the rest written), 5 compute device unavailable or failed\n";

// Runs keysmith-render, which lives beside this program, with the same
// arguments: the render commands link OpenImageIO (about 265 shared
// libraries), which the commands that compute blendshapes should not load at
// start-up. exec replaces this process, so exit codes and output are the
// renderer's own.
int run_renderer(int argc, char** argv) {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  const fs::path renderer = (ec ? fs::path(argv[0]).parent_path() : self.parent_path()) / "keysmith-render";
  std::vector<char*> args(argv, argv + argc);
  const std::string program = renderer.string();
  args[0] = const_cast<char*>(program.c_str());
  args.push_back(nullptr);
  execv(program.c_str(), args.data());
  throw ks::InputError(program + ": cannot run the renderer (" + std::strerror(errno) +
                       "); it is built beside keysmith");
}

// One line per subcommand; each lives in tools/cmd_<name>.cpp.
const std::vector<Command> kCommands = {
    {"inspect", cmd_inspect}, {"transfer", cmd_transfer}, {"retarget", cmd_retarget}, {"evaluate", cmd_evaluate},
    {"markers", cmd_markers}, {"regions", cmd_regions},   {"suggest", cmd_suggest},   {"render", run_renderer},
    {"diff", run_renderer},   {"sheet", run_renderer},    {"merge", cmd_merge},       {"batch", cmd_batch},
};

}  // namespace

int main(int argc, char** argv) {
  // Every command but the usage text works on large arrays: once, before
  // anything else, restart with huge pages for them (host/core/huge_pages.h).
  if (argc >= 2 && argv[1][0] != '-' && std::string(argv[1]) != "help") ks::restart_with_huge_pages(argv);
  return run_command(argc, argv, kCommands, kUsage);
}
