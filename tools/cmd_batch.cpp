// keysmith batch JOBS.json: the library's run_batch (include/keysmith/job.h),
// its lines and progress on the terminal.
#include "compute/math/parallel_for.h"
#include "tools/cli.h"
#include "tools/progress.h"

namespace keysmith::cli {

int cmd_batch(int argc, char** argv) {
  const Options o = parse(argc, argv, 2, command_spec("batch"));
  if (o.positional.size() != 1) throw UsageError("batch needs one manifest (keysmith batch JOBS.json)");
  BatchRequest request;
  request.manifest = o.positional[0];
  request.report = o.get("report").value_or("");
  request.shard = o.get("shard").value_or("");
  request.threads = o.get_int("threads", 1, static_cast<int>(max_threads())).value_or(0);
  request.resume = o.has("resume");
  request.quiet = o.has("quiet");
  TerminalObserver observer(request.quiet);
  return run_batch(request, &observer).exit_code;
}

}  // namespace keysmith::cli
