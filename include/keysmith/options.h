// How transfer and retarget are asked for: one typed struct per call, with
// the defaults the command line documents (`keysmith retarget --help`), and
// the same checks: a value out of range, an unknown choice or a combination
// the command refuses is a UsageError with the command's wording.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

namespace keysmith {

// The documented defaults, in one place: the options below, the library's
// own constants (host/method: kPoseSpaceShare, kRetargetRegionCount,
// kKeepRestDistance, JobOptions), the command line's help text and the Python
// module's keywords are all made from these. Each was chosen on validation
// halves of the shared pairs (EVALUATION.md, "How the defaults were chosen").
namespace defaults {
inline constexpr double keep_rest = 0.01;               // --keep-rest
inline constexpr int batch = 32;                        // --batch
inline constexpr int max_batch = 1024;                  // --batch at most (memory grows with it)
inline constexpr int region_count = 18;                 // --region-count
inline constexpr double soft_border = 0.3;              // --soft-border
inline constexpr double pose_space = 0.5;               // --pose-space (with --correction mapping or both)
inline constexpr const char* correction = "amplitude";  // --correction
}  // namespace defaults

// How far a call has got: shapes done (failed ones included) of total.
struct Progress {
  std::size_t done = 0, failed = 0, total = 0;
};

struct TransferOptions {
  // Characters of different topology: marker pairs (`source_vertex
  // target_vertex label` per line; --markers), and a file caching the
  // correspondence for the next call on the same pair (--correspondence).
  std::string markers, correspondence;
  // With markers: target triangles farther than this (times the diagonal)
  // from the fitted source keep their rest shape (--keep-rest); 0 off.
  double keep_rest = defaults::keep_rest;
  // `source_name<TAB>target_name` per line (--pairs); empty: names match
  // exactly or through ARKit spellings.
  std::string pairs;
  // Only these source expressions (--only); empty: all.
  std::vector<std::string> only;
  // "auto", "cpu", "vulkan" or "reference" (--backend); a Vulkan device by
  // index or name (--device).
  std::string backend = "auto", device;
  // Shapes per batch, 1..1024 (--batch); worker threads, 0: every core or
  // $KEYSMITH_THREADS (--threads).
  int batch = defaults::batch;
  int threads = 0;
  // Called after each batch, on the library's writer thread. It may throw
  // (keysmith::Cancelled, say) to stop the call.
  std::function<void(const Progress&)> progress;
  // Polled after each batch; returning true stops the call with Cancelled.
  std::function<bool()> cancelled;
};

struct RetargetOptions : TransferOptions {
  // Which target shapes are training examples (--examples); empty: every
  // target shape paired with a source expression.
  std::vector<std::string> examples;
  // What the examples teach (--correction): "amplitude" (each vertex's
  // amplitude against plain transfer), "mapping" (the paper's per-triangle
  // mappings; regions, region_count, soft_border, pose_space and weights
  // below are its options) or "both".
  std::string correction = defaults::correction;
  // A region-label file, "one" (the whole face) or "auto" (--regions).
  std::string regions = "one";
  // Automatic regions: how many (--region-count), and for several regions
  // the soft borders' Gaussian width times the diagonal (--soft-border, 0:
  // hard borders). (On the command line either option alone also means
  // --regions auto.)
  int region_count = defaults::region_count;
  double soft_border = defaults::soft_border;
  // Share of each triangle's blend weights from pose-space weights, 0..1 (--pose-space).
  double pose_space = defaults::pose_space;
  // "own", "blend" or "off" (--mirror); "bounded" or "clamped" (--weights).
  std::string mirror = "own", weights = "bounded";
};

}  // namespace keysmith
