#include "host/analysis/suggest.h"

#include <algorithm>
#include <limits>
#include <set>

#include "compute/math/parallel_for.h"
#include "host/core/errors.h"
#include "host/io/pairs.h"
#include "host/method/region_model.h"
#include "host/method/region_weights.h"

namespace keysmith {

namespace {

// Per region, the Gram matrix of every expression's displacement there:
// G_r(a, b) = sum over the region's vertices of D_a . D_b.
std::vector<Eigen::MatrixXd> region_grams(const BlendshapeSet& source, const std::vector<int>& moving,
                                          const Regions& regions) {
  const RegionVertices members = region_vertices(regions, source.neutral.F);
  const int N = static_cast<int>(moving.size());
  std::vector<Eigen::MatrixXd> grams(static_cast<size_t>(regions.count));
  parallel_for(
      regions.count,
      [&](long r) {
        const int first = members.offset[r], last = members.offset[r + 1];
        Eigen::MatrixXd M(3 * static_cast<Eigen::Index>(last - first), N);
        for (int k = 0; k < N; ++k) {
          const Eigen::MatrixXd& S = source.shapes[static_cast<size_t>(moving[static_cast<size_t>(k)])];
          Eigen::Index row = 0;
          for (int e = first; e < last; ++e)
            for (int c = 0; c < 3; ++c) M(row++, k) = S(members.vertex[e], c) - source.neutral.V(members.vertex[e], c);
        }
        grams[static_cast<size_t>(r)] = M.transpose() * M;
      },
      1);
  return grams;
}

// Share of each expression's displacement energy left unexplained by the
// examples `chosen` (indices into the moving expressions), averaged over the
// expressions: zero for an example itself, else the residual of retarget's
// bounded blend summed over regions, relative to the expression's own energy.
// Relative, so that a blink (small, local) counts as much as jawOpen (large).
double unexplained_share(const std::vector<Eigen::MatrixXd>& grams, const std::vector<int>& chosen, int N) {
  const int P = static_cast<int>(chosen.size());
  std::vector<bool> is_example(static_cast<size_t>(N), false);
  for (int m : chosen) is_example[static_cast<size_t>(m)] = true;
  Eigen::VectorXd left = Eigen::VectorXd::Zero(N), energy = Eigen::VectorXd::Zero(N);
  for (const Eigen::MatrixXd& G : grams) {
    Eigen::MatrixXd Gs(P, P);
    for (int a = 0; a < P; ++a)
      for (int b = 0; b < P; ++b) Gs(a, b) = G(chosen[static_cast<size_t>(a)], chosen[static_cast<size_t>(b)]);
    const double ridge = P > 0 ? kRegionWeightRidge * Gs.diagonal().mean() : 0.0;
    for (int k = 0; k < N; ++k) {
      energy(k) += G(k, k);
      if (is_example[static_cast<size_t>(k)] || G(k, k) == 0.0) continue;
      if (P == 0) {
        left(k) += G(k, k);
        continue;
      }
      Eigen::VectorXd btv(P);
      for (int a = 0; a < P; ++a) btv(a) = G(chosen[static_cast<size_t>(a)], k);
      const Eigen::VectorXd w = region_weights(Gs, btv, WeightSolve::bounded, ridge);
      left(k) += fit_residual(Gs, btv, G(k, k), w) * G(k, k);
    }
  }
  return (left.array() / energy.array()).mean();  // every expression here moves: energy > 0
}

}  // namespace

SuggestionRanking suggest_examples(const BlendshapeSet& source, const std::string& source_path, const Regions& regions,
                                   const SuggestOptions& options) {
  check_region_count(regions, source.triangle_count(), "source");
  // Expressions that move at all; one that does not needs no example.
  std::vector<int> moving;
  for (int k = 0; k < source.shape_count(); ++k)
    if ((source.shapes[static_cast<size_t>(k)] - source.neutral.V).cwiseAbs().maxCoeff() > 0) moving.push_back(k);
  if (moving.empty()) throw InputError(source_path + ": no expression moves any vertex; nothing to rank");
  const int N = static_cast<int>(moving.size());
  const auto require_expression = [&](const std::string& name, const char* what) {
    if (source.find(name) < 0)
      throw InputError(source_path + ": no expression '" + name + "' " + what + did_you_mean_shape(name, source.names));
  };
  for (const std::string& c : options.candidates) require_expression(c, "to suggest");
  for (const std::string& h : options.have) require_expression(h, "to start the ranking from");
  const auto grams = region_grams(source, moving, regions);
  const auto name_of = [&](int k) -> const std::string& {
    return source.names[static_cast<size_t>(moving[static_cast<size_t>(k)])];
  };
  const auto moving_index = [&](const std::string& name) {
    for (int k = 0; k < N; ++k)
      if (name_of(k) == name) return k;
    return -1;
  };
  std::vector<bool> candidate(static_cast<size_t>(N), options.candidates.empty());
  for (const std::string& c : options.candidates)
    if (const int k = moving_index(c); k >= 0) candidate[static_cast<size_t>(k)] = true;

  // The opposite-side partner of each moving expression (index into moving).
  std::vector<int> partner(static_cast<size_t>(N), -1);
  if (options.mirror)
    for (int k = 0; k < N; ++k)
      if (const auto other = opposite_side_name(name_of(k))) partner[static_cast<size_t>(k)] = moving_index(*other);

  SuggestionRanking out;
  std::vector<int> chosen;
  std::vector<bool> covered(static_cast<size_t>(N), false);
  // Takes expression k as an example, with its partner unless that is one
  // already; returns the partner taken, or -1.
  const auto take = [&](int k) {
    chosen.push_back(k);
    covered[static_cast<size_t>(k)] = true;
    const int p = partner[static_cast<size_t>(k)];
    if (p < 0 || covered[static_cast<size_t>(p)]) return -1;
    chosen.push_back(p);
    covered[static_cast<size_t>(p)] = true;
    return p;
  };
  out.have = options.have;  // a listed expression that moves nothing explains nothing, and needs no example
  for (const std::string& h : options.have) {
    const int k = moving_index(h);
    if (k < 0 || covered[static_cast<size_t>(k)]) continue;
    const int p = take(k);
    if (p >= 0 && std::find(options.have.begin(), options.have.end(), name_of(p)) == options.have.end())
      out.have.push_back(name_of(p));
  }
  if (!chosen.empty()) out.unexplained_by_have = unexplained_share(grams, chosen, N);

  while (static_cast<int>(out.picks.size()) < std::min(options.count, N)) {
    std::vector<double> score(static_cast<size_t>(N), std::numeric_limits<double>::infinity());
    parallel_for(
        N,
        [&](long c) {
          if (covered[static_cast<size_t>(c)] || !candidate[static_cast<size_t>(c)]) return;
          std::vector<int> with = chosen;
          with.push_back(static_cast<int>(c));
          const int p = partner[static_cast<size_t>(c)];
          if (p >= 0 && !covered[static_cast<size_t>(p)]) with.push_back(p);
          score[static_cast<size_t>(c)] = unexplained_share(grams, with, N);
        },
        1);
    // Ties go to the earlier expression, so the ranking is deterministic.
    const int best = static_cast<int>(std::min_element(score.begin(), score.end()) - score.begin());
    if (!std::isfinite(score[static_cast<size_t>(best)])) break;  // every expression is covered
    Suggestion s;
    s.name = name_of(best);
    if (const int p = take(best); p >= 0) s.mirrored = name_of(p);
    s.unexplained = score[static_cast<size_t>(best)];
    out.picks.push_back(s);
  }
  return out;
}

}  // namespace keysmith
