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

// One line per subcommand; each lives in tools/cmd_<name>.cpp, and its
// synopsis, summary and options in tools/commands.cpp.
const std::vector<Command> kCommands = {
    {"inspect", cmd_inspect}, {"transfer", cmd_transfer}, {"retarget", cmd_retarget}, {"evaluate", cmd_evaluate},
    {"markers", cmd_markers}, {"regions", cmd_regions},   {"suggest", cmd_suggest},   {"render", run_renderer},
    {"diff", run_renderer},   {"sheet", run_renderer},    {"merge", cmd_merge},       {"batch", cmd_batch},
};

}  // namespace

int main(int argc, char** argv) {
  // Every command but the usage text works on large arrays: once, before
  // anything else, restart with huge pages for them and keep freed blocks for
  // reuse (host/core/huge_pages.h).
  if (argc >= 2 && argv[1][0] != '-' && std::string(argv[1]) != "help") {
    ks::restart_with_huge_pages(argv);
    ks::keep_freed_memory();
  }
  return run_command(argc, argv, kCommands, program_usage());
}
