// keysmith transfer / retarget: the options parsed by the job option table
// (host/api/job_options.h), then one job of the library's JobRunner
// (include/keysmith/job.h), its lines and progress on the terminal.
#include "host/api/job_options.h"
#include "tools/cli.h"
#include "tools/progress.h"

namespace keysmith::cli {

namespace {

int run_job(const std::string& command, int argc, char** argv) {
  const Options o = parse(argc, argv, 2, command_spec(command));
  if (!o.positional.empty()) throw UsageError(command + " takes no positional argument '" + o.positional[0] + "'");
  std::map<std::string, std::string> given = o.values;
  for (const std::string& flag : o.flags) given[flag] = "";
  const JobRequest request = plan_job(command, given);
  TerminalObserver observer(request.quiet);
  JobRunner runner;
  return runner.run(request, &observer).exit_code;
}

}  // namespace

int cmd_transfer(int argc, char** argv) { return run_job("transfer", argc, argv); }
int cmd_retarget(int argc, char** argv) { return run_job("retarget", argc, argv); }

}  // namespace keysmith::cli
