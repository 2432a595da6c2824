// keysmith merge: joins the shards of one run (--shard I/N) into the file the
// unsharded run writes.
#include <cstdio>

#include "host/batch/shards.h"
#include "tools/cli.h"

namespace keysmith::cli {

int cmd_merge(int argc, char** argv) {
  const Options o = parse(argc, argv, 2, command_spec("merge"));
  const std::string out = o.require("out");
  if (o.positional.empty())
    throw UsageError("merge needs the shard files to join (keysmith merge --out OUT.glb PART...)");
  keysmith::merge_shards(out, o.positional);
  std::printf("merge: %zu shards joined into %s\n", o.positional.size(), out.c_str());
  return 0;
}

}  // namespace keysmith::cli
