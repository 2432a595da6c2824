#include "host/evaluate.h"

#include <algorithm>
#include <cmath>

#include "host/errors.h"

namespace keysmith {

double Evaluation::mean_of_means() const {
  if (shapes.empty()) return 0.0;
  double sum = 0;
  for (const ShapeScore& s : shapes) sum += s.mean;
  return sum / static_cast<double>(shapes.size());
}

namespace {

// Reference parts for one result name, empty when there is none.
std::vector<std::string> reference_parts(const std::string& name, const BlendshapeSet& reference,
                                         const std::optional<std::vector<NamePair>>& pairs) {
  if (reference.find(name) >= 0) return {name};
  if (pairs)
    for (const NamePair& p : *pairs)
      if (p.source == name) return p.target;
  const auto matched = match_names({name}, reference.names, std::nullopt);
  return matched.empty() ? std::vector<std::string>{} : matched.front().target;
}

}  // namespace

Evaluation evaluate(const BlendshapeSet& result, const std::string& result_path, const BlendshapeSet& reference,
                    const std::string& reference_path, const std::optional<std::vector<NamePair>>& pairs,
                    const EvaluateOptions& options) {
  if (result.vertex_count() != reference.vertex_count())
    throw InputError(result_path + ": " + std::to_string(result.vertex_count()) + " vertices, but " +
                     reference_path + " has " + std::to_string(reference.vertex_count()));
  Evaluation ev;
  ev.diagonal = bounding_box_diagonal(reference.neutral.V);
  ev.moving_threshold = options.moving_threshold;
  const double threshold = options.moving_threshold * ev.diagonal;
  for (int k = 0; k < result.shape_count(); ++k) {
    const std::string& name = result.names[static_cast<size_t>(k)];
    if (std::find(options.exclude.begin(), options.exclude.end(), name) != options.exclude.end()) continue;
    const std::vector<std::string> parts = reference_parts(name, reference, pairs);
    if (parts.empty()) {
      ev.unmatched.push_back(name);
      continue;
    }
    const bool all_excluded = std::all_of(parts.begin(), parts.end(), [&](const std::string& part) {
      return std::find(options.exclude.begin(), options.exclude.end(), part) != options.exclude.end();
    });
    if (all_excluded) continue;
    Eigen::MatrixXd truth = reference.neutral.V;
    for (const std::string& part : parts) truth += reference.shapes[static_cast<size_t>(reference.find(part))] - reference.neutral.V;
    const Eigen::MatrixXd& X = result.shapes[static_cast<size_t>(k)];
    const Eigen::VectorXd moved_result = (X - result.neutral.V).rowwise().norm();
    const Eigen::VectorXd moved_truth = (truth - reference.neutral.V).rowwise().norm();
    const Eigen::VectorXd error = (X - truth).rowwise().norm();
    std::vector<double> e;
    for (Eigen::Index v = 0; v < error.size(); ++v)
      if (moved_result(v) > threshold || moved_truth(v) > threshold) e.push_back(error(v));
    ShapeScore s;
    s.name = name;
    s.reference = parts.front();
    for (size_t p = 1; p < parts.size(); ++p) s.reference += "+" + parts[p];
    s.moving = static_cast<int>(e.size());
    if (!e.empty()) {
      const double to_percent = 100.0 / ev.diagonal;
      double sum = 0;
      for (double x : e) sum += x;
      s.mean = sum / static_cast<double>(e.size()) * to_percent;
      std::sort(e.begin(), e.end());
      s.p95 = e[std::min(e.size() - 1, static_cast<size_t>(std::ceil(0.95 * static_cast<double>(e.size()))) - 1)] * to_percent;
      s.max = e.back() * to_percent;
    }
    ev.shapes.push_back(s);
  }
  return ev;
}

}  // namespace keysmith
