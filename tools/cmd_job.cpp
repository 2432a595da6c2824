// keysmith transfer / retarget: the method's two jobs over a kernel backend
// (tools/job_runner.h runs them).
#include "tools/cli.h"
#include "tools/job_runner.h"

namespace keysmith::cli {

namespace {

int run_job(const std::string& command, int argc, char** argv) {
  const JobSpec spec = plan_job(command, parse(argc, argv, 2, command_spec(command)));
  SharedWork shared;
  return execute_job(spec, shared, "");
}

}  // namespace

int cmd_transfer(int argc, char** argv) { return run_job("transfer", argc, argv); }
int cmd_retarget(int argc, char** argv) { return run_job("retarget", argc, argv); }

}  // namespace keysmith::cli
