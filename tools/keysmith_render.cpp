// keysmith-render: the render, diff and sheet commands, in a program of their
// own because they link OpenImageIO; `keysmith render|diff|sheet` runs it
// (tools/keysmith.cpp), so users only ever call `keysmith`.
#include "tools/cli.h"

using namespace keysmith::cli;

namespace {

constexpr const char* kUsage = "usage: keysmith render|diff|sheet [options]   (see `keysmith --help`)\n";

const std::vector<Command> kCommands = {{"render", cmd_render}, {"diff", cmd_diff}, {"sheet", cmd_sheet}};

}  // namespace

int main(int argc, char** argv) { return run_command(argc, argv, kCommands, kUsage); }
