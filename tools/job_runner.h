// The jobs of `keysmith transfer` and `retarget`, and of `keysmith batch`,
// which runs many: a job's options checked before any file is touched
// (plan_job), then run with what jobs of one batch share (SharedWork: a target
// read and factored once, a correspondence solved once, the backend set up
// once). Internal to tools/.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "compute/backend_choice.h"
#include "compute/kernels.h"
#include "host/batch/fingerprint.h"
#include "host/batch/shards.h"
#include "host/core/mesh.h"
#include "host/io/scene_context.h"
#include "host/method/correspondence/correspondence_cache.h"
#include "host/method/pipeline.h"
#include "host/method/target_model.h"
#include "tools/cli.h"

namespace keysmith::cli {

// A job with its options checked (numbers, choices, combinations).
struct JobSpec {
  std::string command;  // "transfer" or "retarget"
  Options options;
  keysmith::JobOptions job;
  keysmith::CorrespondenceOptions correspondence;  // --keep-rest
  std::optional<keysmith::Shard> shard;
  std::optional<int> threads;
  keysmith::BackendChoice backend = keysmith::BackendChoice::automatic;
  bool quiet = false, resume = false;
  std::string source, target, out;
};
// Throws UsageError naming the option.
JobSpec plan_job(const std::string& command, const Options& options);

// What the jobs of one batch compute once.
class SharedWork {
 public:
  // The target `path` (its mesh `mesh` when the file has several), read and
  // prepared once for every job onto it.
  const keysmith::TargetModel& target(const std::string& path, const std::string& mesh = "");
  // Its names, extras and node transform (null for an OBJ folder).
  const keysmith::SceneContext* target_scene(const std::string& path, const std::string& mesh = "");
  const keysmith::ResolvedCorrespondence& correspondence(const std::string& cache_path, const keysmith::Mesh& source,
                                                         const std::string& source_path, const std::string& target_path,
                                                         const std::string& markers_path,
                                                         const std::string& source_mesh = "",
                                                         const std::string& target_mesh = "",
                                                         const keysmith::CorrespondenceOptions& options = {});
  keysmith::KernelBackend& backend(keysmith::BackendChoice choice, const std::string& device,
                                   std::vector<std::string>& notes);

 private:
  struct Target {
    keysmith::BlendshapeSet set;
    keysmith::TargetModel model;
    std::optional<keysmith::SceneContext> scene;
  };
  // The target `path` (`mesh`), read and prepared on first use.
  const Target& load_target(const std::string& path, const std::string& mesh);
  std::map<std::string, std::unique_ptr<Target>> targets_;
  std::map<std::string, std::unique_ptr<keysmith::ResolvedCorrespondence>> correspondences_;
  struct Backend {
    std::unique_ptr<keysmith::KernelBackend> backend;
    std::vector<std::string> notes;
  };
  std::map<std::string, Backend> backends_;
};

// What the job's output depends on (host/batch/fingerprint.h), computed by
// the backend named `backend`: the run (shared by its shards), and the
// state's, which adds the shard.
keysmith::Fingerprint job_fingerprint(const std::string& command, const Options& options, const std::string& backend);
keysmith::Fingerprint job_state_fingerprint(const JobSpec& spec, const std::string& backend);

// How a job ended, for a batch's summary.
struct JobOutcome {
  int shapes = 0, failed = 0;
  double seconds = 0;
  std::string fingerprint;  // job_state_fingerprint's id
};

// Runs the job; returns its exit code (0, or 4 when some shapes failed) and
// throws as the command does (InputError, NumericalError, DeviceError).
// `label` prefixes its progress lines.
int execute_job(const JobSpec& spec, SharedWork& shared, const std::string& label, JobOutcome* outcome = nullptr);

}  // namespace keysmith::cli
