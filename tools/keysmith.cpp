// keysmith: generates a target character's blendshapes from a source's, in
// that character's style. A thin front over the library: parse, call, report.
// Every error is one `error:` line naming the file and the cause, and the exit
// code says what kind it was (README, "Exit codes").
#include <cstdio>
#include <new>
#include <string>

#include "host/errors.h"
#include "tools/cli.h"

namespace ks = keysmith;
using namespace keysmith::cli;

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

struct Command {
  const char* name;
  int (*run)(int argc, char** argv);
};

// One line per subcommand; each lives in tools/cmd_<name>.cpp.
constexpr Command kCommands[] = {
    {"inspect", cmd_inspect},
    {"transfer", cmd_transfer},
    {"retarget", cmd_retarget},
    {"evaluate", cmd_evaluate},
};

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
    for (const Command& c : kCommands)
      if (command == c.name) return c.run(argc, argv);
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
