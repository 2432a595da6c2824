// The library's side of JobRunner (include/keysmith/job.h): what the jobs of
// one runner (or one batch) compute once, and one job run with it. The
// public JobRunner and run_batch are made of these.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "compute/backend_choice.h"
#include "compute/kernels.h"
#include "host/core/mesh.h"
#include "host/io/scene_context.h"
#include "host/method/correspondence/correspondence_cache.h"
#include "host/method/target_model.h"
#include "keysmith/job.h"

namespace keysmith {

class SharedWork {
 public:
  // The target `path` (its mesh `mesh` when the file has several), read and
  // prepared once for every job onto it.
  const TargetModel& target(const std::string& path, const std::string& mesh = "");
  // Its names, extras and node transform (null for an OBJ folder).
  const SceneContext* target_scene(const std::string& path, const std::string& mesh = "");
  const ResolvedCorrespondence& correspondence(const std::string& cache_path, const Mesh& source,
                                               const std::string& source_path, const std::string& target_path,
                                               const std::string& markers_path, const std::string& source_mesh = "",
                                               const std::string& target_mesh = "",
                                               const CorrespondenceOptions& options = {});
  KernelBackend& backend(BackendChoice choice, const std::string& device, std::vector<std::string>& notes);

 private:
  struct Target {
    BlendshapeSet set;
    TargetModel model;
    std::optional<SceneContext> scene;
  };
  // The target `path` (`mesh`), read and prepared on first use.
  const Target& load_target(const std::string& path, const std::string& mesh);
  std::map<std::string, std::unique_ptr<Target>> targets_;
  std::map<std::string, std::unique_ptr<ResolvedCorrespondence>> correspondences_;
  struct Backend {
    std::unique_ptr<KernelBackend> backend;
    std::vector<std::string> notes;
  };
  std::map<std::string, Backend> backends_;
};

struct JobRunner::Shared {
  SharedWork work;
};

// Runs a checked request (check_job); `label` prefixes its progress label
// (a batch's "job 2/5: "). Returns its exit code in the summary (0, or 4
// when some shapes failed) and throws as the command does.
JobSummary execute_job(const JobRequest& request, SharedWork& shared, JobObserver& observer,
                       const std::string& label = "");

// The resumable state's fingerprint id of `request` computed by `shared`'s
// backend for it (a batch compares it with the run it resumes).
std::string job_state_id(const JobRequest& request, SharedWork& shared);

}  // namespace keysmith
