// keysmith merge: joins the shards of one run (--shard I/N) into the file the
// unsharded run writes.
#include <cstdio>
#include <filesystem>

#include "host/batch/output_writer.h"
#include "host/batch/shards.h"
#include "host/core/errors.h"
#include "tools/cli.h"

namespace keysmith::cli {

int cmd_merge(int argc, char** argv) {
  const Options o = parse(argc, argv, 2, command_spec("merge"));
  const std::string out = o.require("out");
  if (o.positional.empty())
    throw UsageError("merge needs the shard files to join (keysmith merge --out OUT.glb PART...)");
  // The merged file is a GLB, and never one of its own parts (compared as
  // files: a part reached through a symlink or another spelling too).
  if (!keysmith::is_glb_output(out)) throw UsageError("merge --out must name a .glb file, not '" + out + "'");
  std::error_code ec;
  for (const std::string& part : o.positional)
    if (std::filesystem::exists(out, ec) && std::filesystem::equivalent(out, part, ec))
      throw keysmith::InputError(out + ": merge --out names the part " + part +
                                 "; keysmith never overwrites its inputs");
  keysmith::merge_shards(out, o.positional);
  std::printf("merge: %zu shards joined into %s\n", o.positional.size(), out.c_str());
  return 0;
}

}  // namespace keysmith::cli
