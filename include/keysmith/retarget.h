// The calls: plain deformation transfer, the retarget with a character's
// style, and the evaluation against an artist's shapes (docs/method.md,
// docs/evaluate.md), on blendshape sets in memory.
//
//   keysmith::Blendshapes source = keysmith::Blendshapes::load("source.glb");
//   keysmith::Blendshapes target = keysmith::Blendshapes::load("target.glb");
//   keysmith::RetargetOptions options;
//   options.markers = "markers.txt";
//   keysmith::Result result = keysmith::retarget(source, target, options);
//   result.shapes.save("out.glb");
//
// A RetargetModel keeps what a retarget learns from the target's examples,
// so that many batches of source expressions (capture takes on one source
// face) are retargeted without learning it again.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "keysmith/blendshapes.h"
#include "keysmith/export.h"
#include "keysmith/options.h"

namespace keysmith {

// How one source expression ended.
struct ShapeOutcome {
  std::string name;         // the output name (the target's where a pair names it)
  std::string source_name;  // the source expression
  bool ok = true;
  std::string error;        // why it failed ("" when ok)
  bool training = false;    // an artist's example, given back as sculpted
  std::string mirrored_from;  // a mirrored example: the example it reflects
  double overshoot = 0;     // largest motion over the source's or examples' (README, --report)
};

struct KEYSMITH_API Result {
  // The target neutral and one expression per successful shape, in the
  // source's order, placed where the target sat in its file.
  Blendshapes shapes;
  // Every selected source expression, failed ones included, in order.
  std::vector<ShapeOutcome> outcomes;
  std::vector<std::string> notes, warnings;  // one line each, as the command prints them
  std::string backend;                       // the backend that ran
  // The job report (`--report`), a JSON object with format_version
  // (docs/schemas/job-report.schema.json).
  std::string report_json;
  int failed_count() const;
};

// Where each target triangle's source triangles lie, for characters of
// different topology: solved from marker pairs (docs/correspondence.md),
// optionally cached in a file that a later call reuses when it was made for
// the same pair, markers and settings.
class KEYSMITH_API CorrespondenceModel {
 public:
  // `cache` empty: always solved, never saved.
  static CorrespondenceModel solve(const Blendshapes& source, const Blendshapes& target, const std::string& markers,
                                   double keep_rest = 0.01, const std::string& cache = "");
  // The solve's quality report and whether it came from the cache, one line each.
  const std::vector<std::string>& notes() const;
  bool loaded() const;
  void save(const std::string& path) const;

  struct Data;
  const Data& data() const { return *data_; }

 private:
  explicit CorrespondenceModel(std::shared_ptr<const Data> data);
  std::shared_ptr<const Data> data_;
};

// What a retarget learns from the target's examples (training set, mappings,
// regions, region and pose-space models, the backend's chains), built once.
class KEYSMITH_API RetargetModel {
 public:
  // `options.markers` (or `correspondence`, solved already) for characters of
  // different topology; `source`'s expressions that pair with the target's
  // shapes are the examples' source expressions.
  RetargetModel(const Blendshapes& source, const Blendshapes& target, const RetargetOptions& options = {},
                const CorrespondenceModel* correspondence = nullptr);
  ~RetargetModel();
  RetargetModel(RetargetModel&&) noexcept;
  RetargetModel& operator=(RetargetModel&&) noexcept;

  // Retargets `shapes` (expressions on the source's neutral; the source
  // itself, or any other set on the same neutral). A shape named as an
  // example's source expression comes back as the artist's example. Uses
  // `options`' only, batch, threads, progress and cancelled; the rest are the
  // model's. InputError when `shapes` has another neutral. Not to be called
  // from two threads at once.
  Result apply(const Blendshapes& shapes, const TransferOptions& options) const;
  Result apply(const Blendshapes& shapes) const;

  // The examples in blend order (output names), mirrored ones after the artist's.
  const std::vector<std::string>& example_names() const;
  const std::vector<std::string>& notes() const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

// Plain deformation transfer of every (or options.only) source expression
// onto the target's neutral.
KEYSMITH_API Result transfer(const Blendshapes& source, const Blendshapes& target, const TransferOptions& options = {});
// The full method: the target's own shapes paired with source expressions are
// the artist's examples. The same as RetargetModel(source, target,
// options).apply(source).
KEYSMITH_API Result retarget(const Blendshapes& source, const Blendshapes& target, const RetargetOptions& options = {});

struct EvaluationOptions {
  std::string pairs;                   // as TransferOptions::pairs
  std::vector<std::string> exclude;    // reference shapes left out of the score
  const Blendshapes* training = nullptr;  // its shapes are left out too (the training examples)
  const Blendshapes* baseline = nullptr;  // another result to compare with (plain transfer, say)
};
// The error of `result`'s shapes against the artist's `reference` shapes of
// the same name (docs/evaluate.md), as the JSON report `keysmith evaluate
// --report` writes (format_version; docs/schemas/evaluate-report.schema.json).
KEYSMITH_API std::string evaluate(const Blendshapes& result, const Blendshapes& reference,
                                  const EvaluationOptions& options = {});

// The library's version, as `keysmith --version` prints it.
KEYSMITH_API const char* version();

}  // namespace keysmith
