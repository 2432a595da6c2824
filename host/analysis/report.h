// The JSON report of a job (`--report R.json`): per shape its name, status,
// solve residual and per-region weights; timings per stage; notes.
#pragma once

#include <string>

#include "host/method/pipeline.h"

namespace keysmith {

std::string report_json(const JobResult& result);

}  // namespace keysmith
