#include "host/analysis/evaluate.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <set>
#include <sstream>
#include <string_view>

#include <Eigen/Geometry>

#include "host/core/errors.h"
#include "host/core/text_lines.h"
#include "host/method/region_model.h"

namespace keysmith {

double Evaluation::mean_over_scored(double ShapeScore::*field) const {
  double sum = 0;
  for (const ShapeScore& s : shapes)
    if (!s.combination) sum += s.*field;
  const int n = scored_count();
  return n > 0 ? sum / n : 0.0;
}

double Evaluation::mean_of_means() const { return mean_over_scored(&ShapeScore::mean); }

double Evaluation::mean_drift() const { return mean_over_scored(&ShapeScore::drift); }

double Evaluation::mean_of_reference_moving_means() const {
  return mean_over_scored(&ShapeScore::reference_moving_mean);
}

namespace {

// The mean of `field` over the scored shapes whose reference moves.
double mean_over_moving_references(const std::vector<ShapeScore>& shapes, double ShapeScore::*field) {
  double sum = 0;
  int n = 0;
  for (const ShapeScore& s : shapes)
    if (!s.combination && s.reference_norm > 0) sum += s.*field, ++n;
  return n > 0 ? sum / n : 0.0;
}

}  // namespace

double Evaluation::mean_relative_l2() const { return mean_over_moving_references(shapes, &ShapeScore::relative_l2); }
double Evaluation::mean_best_scale() const { return mean_over_moving_references(shapes, &ShapeScore::best_scale); }
double Evaluation::mean_scaled_relative_l2() const {
  return mean_over_moving_references(shapes, &ShapeScore::scaled_relative_l2);
}

double Evaluation::pooled_relative_l2() const {
  double error = 0, reference_sq = 0;
  for (const ShapeScore& s : shapes)
    if (!s.combination && s.reference_norm > 0)
      error += s.error_norm * s.error_norm, reference_sq += s.reference_norm * s.reference_norm;
  return reference_sq > 0 ? 100.0 * std::sqrt(error / reference_sq) : 0.0;
}

std::vector<std::pair<std::string, double>> shapes_worse_than(const Evaluation& result, const Evaluation& baseline,
                                                              double factor, double ShapeScore::*score) {
  std::vector<std::pair<std::string, double>> worse;
  for (const ShapeScore& s : result.shapes) {
    if (s.combination) continue;
    const auto b = std::find_if(baseline.shapes.begin(), baseline.shapes.end(),
                                [&](const ShapeScore& t) { return !t.combination && t.name == s.name; });
    if (b != baseline.shapes.end() && (*b).*score > 0 && s.*score > factor * (*b).*score)
      worse.emplace_back(s.name, s.*score / (*b).*score);
  }
  std::stable_sort(worse.begin(), worse.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  return worse;
}

double Evaluation::worst_vertex() const {
  double worst = 0;
  for (const ShapeScore& s : shapes)
    if (!s.combination) worst = std::max(worst, s.max);
  return worst;
}

std::string Evaluation::worst_shape() const {
  const ShapeScore* worst = nullptr;
  for (const ShapeScore& s : shapes)
    if (!s.combination && (!worst || s.max > worst->max)) worst = &s;
  return worst ? worst->name : "";
}

int Evaluation::far_shape_count() const {
  return static_cast<int>(
      std::count_if(shapes.begin(), shapes.end(), [](const ShapeScore& s) { return !s.combination && s.far > 0; }));
}

int Evaluation::sum_over_scored(int ShapeScore::*field) const {
  int sum = 0;
  for (const ShapeScore& s : shapes)
    if (!s.combination) sum += s.*field;
  return sum;
}

int Evaluation::far_vertex_count() const { return sum_over_scored(&ShapeScore::far); }

int Evaluation::far_short_count() const { return sum_over_scored(&ShapeScore::far_short); }

int Evaluation::scored_count() const {
  return static_cast<int>(
      std::count_if(shapes.begin(), shapes.end(), [](const ShapeScore& s) { return !s.combination; }));
}

namespace {

// Automatic contact pairs (find_contact_pairs). A vertex is a candidate when
// the shape moves it by more than this fraction of the shape's largest
// displacement: the lid or lip that travels, not the skin dragged along.
constexpr double kContactMovingFraction = 0.2;
// The artist "brought a and b together" when their neutral distance is at
// least this many times their distance in the shape.
constexpr double kContactClosingRatio = 3.0;
// ...and they were apart to begin with: more than this fraction of the
// diagonal (0.3 mm on a 30 cm head would be mesh noise, not an open eye).
constexpr double kContactMinNeutralFraction = 0.01;
// Pairs kept per shape: enough to span a lid or a lip line, few enough that
// they stay on the line rather than on skin that merely comes closer.
constexpr size_t kContactMaxPairs = 24;

// Closed-lips visemes matched whole (lower case); other mouth-closing shapes
// are matched by the substrings in is_closing_name.
constexpr std::array<std::string_view, 9> kClosedVisemes = {"pp",  "mm",  "m",     "b",        "p",
                                                            "mbp", "bmp", "b_m_p", "viseme_pp"};

// ARKit's mouthClose is a corrective made to be added to jawOpen (alone it
// pushes the lips through each other): its lip gap means something only in
// the combination, which is scored when both exist.
std::vector<std::string> default_combinations() { return {"jawOpen+mouthClose"}; }

std::vector<std::string> split_plus(const std::string& combination) {
  std::vector<std::string> parts;
  size_t start = 0;
  while (start <= combination.size()) {
    const size_t end = std::min(combination.find('+', start), combination.size());
    if (end > start) parts.push_back(combination.substr(start, end - start));
    start = end + 1;
  }
  return parts;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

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

bool contains(const std::vector<std::string>& list, const std::string& name) {
  return std::find(list.begin(), list.end(), name) != list.end();
}

// Whether `list` names the shape by its result name, its reference name or
// one of the reference's parts.
bool names_shape(const std::vector<std::string>& list, const ShapeScore& s, const std::vector<std::string>& parts) {
  if (contains(list, s.name) || contains(list, s.reference)) return true;
  return std::any_of(parts.begin(), parts.end(), [&](const std::string& p) { return contains(list, p); });
}

// Per-vertex region membership: a vertex belongs to every region one of its
// triangles is in.
std::vector<std::vector<int>> vertex_regions(const Regions& regions, const Eigen::MatrixXi& F, int vertex_count,
                                             const std::string& reference_path) {
  check_region_count(regions, F.rows(), reference_path);
  const RegionVertices rv = region_vertices(regions, F);
  std::vector<std::vector<int>> out(static_cast<size_t>(vertex_count));
  for (int r = 0; r < rv.regions(); ++r)
    for (int e = rv.offset[r]; e < rv.offset[r + 1]; ++e) out[static_cast<size_t>(rv.vertex[e])].push_back(r);
  return out;
}

// Mean distance between the pairs' vertices in V.
double mean_pair_distance(const Eigen::MatrixXd& V, const ContactPairs& pairs) {
  if (pairs.empty()) return 0.0;
  double sum = 0;
  for (const auto& [a, b] : pairs) sum += (V.row(a) - V.row(b)).norm();
  return sum / static_cast<double>(pairs.size());
}

}  // namespace

bool is_blink_name(const std::string& name) { return lower(name).find("blink") != std::string::npos; }

bool is_closing_name(const std::string& name) {
  const std::string n = lower(name);
  if (n.find("mouthclose") != std::string::npos || n.find("mouthpress") != std::string::npos) return true;
  return std::find(kClosedVisemes.begin(), kClosedVisemes.end(), n) != kClosedVisemes.end();
}

ContactPairs find_contact_pairs(const Eigen::MatrixXd& neutral, const Eigen::MatrixXd& shape, double diagonal) {
  const Eigen::VectorXd moved = (shape - neutral).rowwise().norm();
  const Eigen::Index n = neutral.rows();
  if (n == 0 || !(moved.maxCoeff() > 0)) return {};
  const double moving = kContactMovingFraction * moved.maxCoeff();
  const double min_neutral2 = std::pow(kContactMinNeutralFraction * diagonal, 2);
  const double ratio2 = kContactClosingRatio * kContactClosingRatio;
  struct Candidate {
    int a, b;
    double score;  // shape distance over neutral distance
  };
  std::vector<Candidate> candidates;
  for (Eigen::Index a = 0; a < n; ++a) {
    if (!(moved(a) > moving)) continue;
    const Eigen::RowVector3d na = neutral.row(a), sa = shape.row(a);
    Eigen::Index best = -1;
    double best2 = 0;
    for (Eigen::Index b = 0; b < n; ++b) {
      if (b == a) continue;
      const double s2 = (shape.row(b) - sa).squaredNorm();
      if (best >= 0 && s2 >= best2) continue;
      const double n2 = (neutral.row(b) - na).squaredNorm();
      if (n2 > min_neutral2 && n2 >= ratio2 * s2) {
        best = b;
        best2 = s2;
      }
    }
    if (best < 0) continue;
    const double score = std::sqrt(best2) / (neutral.row(best) - na).norm();
    candidates.push_back({static_cast<int>(a), static_cast<int>(best), score});
  }
  // Most nearly closed first (shape distance over neutral distance): the lid
  // and lip margins, which meet, before skin beside them that only comes
  // closer. Ties by vertex index so the choice is reproducible.
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& x, const Candidate& y) {
    if (x.score != y.score) return x.score < y.score;
    return x.a != y.a ? x.a < y.a : x.b < y.b;
  });
  ContactPairs pairs;
  std::set<std::pair<int, int>> used;  // unordered: (a, b) and (b, a) measure one gap
  for (const Candidate& c : candidates) {
    if (pairs.size() == kContactMaxPairs) break;
    if (!used.insert({std::min(c.a, c.b), std::max(c.a, c.b)}).second) continue;
    pairs.push_back({c.a, c.b});
  }
  return pairs;
}

int flipped_triangles(const Eigen::MatrixXd& V0, const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  // Degenerate: twice the area below this fraction of the squared diagonal;
  // a normal of no length has no direction to compare.
  const double tiny = 1e-14 * std::pow(bounding_box_diagonal(V0), 2);
  auto normal = [&](const Eigen::MatrixXd& X, Eigen::Index f) -> Eigen::Vector3d {
    const Eigen::Vector3d p = X.row(F(f, 0)).transpose(), q = X.row(F(f, 1)).transpose(),
                          r = X.row(F(f, 2)).transpose();
    return (q - p).cross(r - p);
  };
  int count = 0;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d n0 = normal(V0, f), n = normal(V, f);
    if (n0.norm() <= tiny || n.norm() <= tiny) continue;
    if (n0.dot(n) < 0) ++count;
  }
  return count;
}

ContactMap read_contacts(const std::string& path, int vertex_count) {
  ContactMap contacts;
  read_text_lines(path, Comments::trailing, [&](int line_number, std::string_view line) {
    std::istringstream fields{std::string(line)};
    std::vector<std::string> words;
    for (std::string w; fields >> w;) words.push_back(w);
    const std::string where = path + ": line " + std::to_string(line_number) + ": ";
    if (words.size() != 3)
      throw InputError(where + "expected 'shape_name a b' (two vertex indices), got " + std::to_string(words.size()) +
                       " fields");
    std::array<int, 2> pair{};
    for (int i = 0; i < 2; ++i) {
      const std::string& w = words[static_cast<size_t>(i + 1)];
      const auto [ptr, ec] = std::from_chars(w.data(), w.data() + w.size(), pair[static_cast<size_t>(i)]);
      if (ec != std::errc() || ptr != w.data() + w.size())
        throw InputError(where + "'" + w + "' is not a vertex index");
      if (pair[static_cast<size_t>(i)] < 0 || pair[static_cast<size_t>(i)] >= vertex_count)
        throw InputError(where + "vertex " + w + " is outside 0.." + std::to_string(vertex_count - 1));
    }
    if (pair[0] == pair[1]) throw InputError(where + "a pair needs two different vertices, got " + words[1] + " twice");
    contacts[words[0]].push_back(pair);
  });
  return contacts;
}

namespace {

// A shape's per-vertex error statistics from the errors `e` of its moving
// vertices (distances): their count, mean, 95th percentile, largest and the
// far ones, in % of the diagonal (`to_percent` = 100 / diagonal).
void score_errors(std::vector<double> e, double to_percent, ShapeScore& s) {
  s.moving = static_cast<int>(e.size());
  if (e.empty()) return;
  double total = 0;
  for (double x : e) total += x;
  s.mean = total / static_cast<double>(e.size()) * to_percent;
  std::sort(e.begin(), e.end());
  s.p95 =
      e[std::min(e.size() - 1, static_cast<size_t>(std::ceil(0.95 * static_cast<double>(e.size()))) - 1)] * to_percent;
  s.max = e.back() * to_percent;
  const auto far = std::find_if(e.begin(), e.end(), [&](double x) { return x * to_percent > kFarVertexPercent; });
  s.far = static_cast<int>(e.end() - far);
}

// The contact gap of shape `s` (result X, artist's `truth`), if it has one:
// given pairs win (their key goes into `used`); otherwise the shape's kind
// decides whether pairs are looked for in the artist's shape.
std::optional<ContactGap> contact_gap(const ShapeScore& s, const std::vector<std::string>& parts,
                                      const Eigen::MatrixXd& X, const Eigen::MatrixXd& truth,
                                      const Eigen::MatrixXd& neutral, const EvaluateOptions& options, double diagonal,
                                      std::set<std::string>& used) {
  const ContactPairs* given = nullptr;
  for (const std::string& key : {s.name, s.reference}) {
    auto it = options.contacts.find(key);
    if (it != options.contacts.end()) {
      given = &it->second;
      used.insert(key);
      break;
    }
  }
  const bool blink = options.blink_shapes ? names_shape(*options.blink_shapes, s, parts) : is_blink_name(s.reference);
  const bool closing =
      options.closing_shapes ? names_shape(*options.closing_shapes, s, parts) : is_closing_name(s.reference);
  if (!given && (options.contacts_only || !(blink || closing))) return std::nullopt;
  const double to_percent = diagonal > 0 ? 100.0 / diagonal : 0.0;
  ContactGap c;
  c.kind = blink ? "blink" : closing ? "closing" : "given";
  c.pairs = given ? *given : find_contact_pairs(neutral, truth, diagonal);
  c.measured = !c.pairs.empty();
  if (c.measured) {
    c.result = mean_pair_distance(X, c.pairs) * to_percent;
    c.reference = mean_pair_distance(truth, c.pairs) * to_percent;
  }
  return c;
}

// The parts `names` of a combination added up: their displacements in the
// result (X) and in the reference (truth, whose parts go to `parts`); false
// when a part is missing from either.
bool combine(const std::vector<std::string>& names, const BlendshapeSet& result, const BlendshapeSet& reference,
             const std::optional<std::vector<NamePair>>& pairs, Eigen::MatrixXd& X, Eigen::MatrixXd& truth,
             std::vector<std::string>& parts) {
  X = result.neutral.V;
  truth = reference.neutral.V;
  for (const std::string& part : names) {
    const int k = result.find(part);
    const std::vector<std::string> of_part = reference_parts(part, reference, pairs);
    if (k < 0 || of_part.empty()) return false;
    X += result.shapes[static_cast<size_t>(k)] - result.neutral.V;
    for (const std::string& r : of_part) {
      truth += reference.shapes[static_cast<size_t>(reference.find(r))] - reference.neutral.V;
      parts.push_back(r);
    }
  }
  return true;
}

// One shape's vertices by the sets its score is taken over: the errors of the
// vertices that move in the result or the reference (with each region's sum
// and count of them), the far ones the result moves less than the reference,
// and the mean error, % of the diagonal, of the vertices the reference holds
// still (the drift) and of those it moves.
struct VertexSets {
  std::vector<double> moving;
  int far_short = 0;  // ShapeScore::far_short
  std::vector<double> region_sum;
  std::vector<int> region_count;
  double drift = 0, reference_moving_mean = 0;
};

VertexSets split_vertices(const Eigen::VectorXd& error, const Eigen::VectorXd& moved_result,
                          const Eigen::VectorXd& moved_truth, double threshold, double to_percent,
                          const std::vector<std::vector<int>>& membership, size_t regions) {
  VertexSets sets;
  sets.region_sum.assign(regions, 0.0);
  sets.region_count.assign(regions, 0);
  double still_error = 0, reference_moving_error = 0;
  int still = 0;
  for (Eigen::Index v = 0; v < error.size(); ++v) {
    if (!(moved_truth(v) > threshold))
      still_error += error(v), ++still;
    else
      reference_moving_error += error(v);
    if (!(moved_result(v) > threshold || moved_truth(v) > threshold)) continue;
    sets.moving.push_back(error(v));
    if (error(v) * to_percent > kFarVertexPercent && moved_result(v) < moved_truth(v)) ++sets.far_short;
    if (regions > 0)
      for (int r : membership[static_cast<size_t>(v)]) {
        sets.region_sum[static_cast<size_t>(r)] += error(v);
        ++sets.region_count[static_cast<size_t>(r)];
      }
  }
  const double reference_moving = static_cast<double>(error.size() - still);
  sets.drift = still > 0 ? still_error / still * to_percent : 0.0;
  sets.reference_moving_mean = reference_moving > 0 ? reference_moving_error / reference_moving * to_percent : 0.0;
  return sets;
}

// ShapeScore's relative L2 error, best scale and the error after it, from the
// result's and the reference's displacements R and A (#V x 3).
void relative_errors(const Eigen::MatrixXd& R, const Eigen::MatrixXd& A, double diagonal, ShapeScore& s) {
  const double unit = diagonal > 0 ? diagonal : 1.0;
  s.error_norm = (R - A).norm() / unit;
  s.reference_norm = A.norm() / unit;
  const double rr = R.squaredNorm(), ra = (R.array() * A.array()).sum();
  s.best_scale = rr > 0 ? ra / rr : 1.0;
  if (s.reference_norm > 0) {
    s.relative_l2 = 100.0 * s.error_norm / s.reference_norm;
    s.scaled_relative_l2 = 100.0 * (s.best_scale * R - A).norm() / A.norm();
  }
}

}  // namespace

Evaluation evaluate(const BlendshapeSet& result, const std::string& result_path, const BlendshapeSet& reference,
                    const std::string& reference_path, const std::optional<std::vector<NamePair>>& pairs,
                    const EvaluateOptions& options) {
  if (result.vertex_count() != reference.vertex_count())
    throw InputError(result_path + ": " + std::to_string(result.vertex_count()) + " vertices, but " + reference_path +
                     " has " + std::to_string(reference.vertex_count()));
  Evaluation ev;
  ev.diagonal = bounding_box_diagonal(reference.neutral.V);
  ev.moving_threshold = options.moving_threshold;
  const double threshold = options.moving_threshold * ev.diagonal;
  const double to_percent = ev.diagonal > 0 ? 100.0 / ev.diagonal : 0.0;
  const Eigen::MatrixXi& F = reference.neutral.F;
  for (const auto& [key, list] : options.contacts)
    for (const auto& [a, b] : list)
      if (a < 0 || b < 0 || a >= reference.vertex_count() || b >= reference.vertex_count())
        throw InputError(reference_path + ": contact pair " + std::to_string(a) + " " + std::to_string(b) + " for '" +
                         key + "' names a vertex outside 0.." + std::to_string(reference.vertex_count() - 1));

  std::vector<std::vector<int>> membership;
  std::vector<double> region_sum;
  std::vector<int> region_shapes;
  if (options.regions) {
    membership = vertex_regions(*options.regions, F, reference.vertex_count(), reference_path);
    region_sum.assign(static_cast<size_t>(options.regions->count), 0.0);
    region_shapes.assign(static_cast<size_t>(options.regions->count), 0);
  }
  std::set<std::string> contacts_used;

  // Scores one result shape X against the artist's `truth` (the parts
  // `parts` of the reference).
  auto score_shape = [&](const std::string& name, const std::vector<std::string>& parts, const Eigen::MatrixXd& X,
                         const Eigen::MatrixXd& truth, bool combination) {
    const Eigen::VectorXd moved_result = (X - result.neutral.V).rowwise().norm();
    const Eigen::VectorXd moved_truth = (truth - reference.neutral.V).rowwise().norm();
    const Eigen::VectorXd error = (X - truth).rowwise().norm();
    ShapeScore s;
    s.name = name;
    s.combination = combination;
    s.reference = parts.front();
    for (size_t p = 1; p < parts.size(); ++p) s.reference += "+" + parts[p];

    VertexSets sets = split_vertices(error, moved_result, moved_truth, threshold, to_percent, membership,
                                     membership.empty() ? 0 : region_sum.size());
    score_errors(std::move(sets.moving), to_percent, s);
    s.far_short = sets.far_short;
    s.drift = sets.drift;
    s.reference_moving_mean = sets.reference_moving_mean;
    for (size_t r = 0; r < sets.region_sum.size(); ++r) {
      const int count = sets.region_count[r];
      if (count == 0) continue;
      const RegionScore rs{static_cast<int>(r), count, sets.region_sum[r] / count * to_percent};
      s.regions.push_back(rs);
      if (combination) continue;  // the region summary is over the shapes themselves
      region_sum[r] += rs.mean;
      ++region_shapes[r];
    }

    // Orientation is judged against the reference neutral in both, so the
    // result's count can be set beside the artist's own (a shape that really
    // folds skin over has flipped triangles in the reference too).
    relative_errors(X - result.neutral.V, truth - reference.neutral.V, ev.diagonal, s);
    s.flipped = flipped_triangles(reference.neutral.V, X, F);
    s.reference_flipped = flipped_triangles(reference.neutral.V, truth, F);

    s.contact = contact_gap(s, parts, X, truth, reference.neutral.V, options, ev.diagonal, contacts_used);
    ev.shapes.push_back(std::move(s));
  };

  for (int k = 0; k < result.shape_count(); ++k) {
    const std::string& name = result.names[static_cast<size_t>(k)];
    if (contains(options.exclude, name)) continue;
    const std::vector<std::string> parts = reference_parts(name, reference, pairs);
    if (parts.empty()) {
      ev.unmatched.push_back(name);
      continue;
    }
    const bool all_excluded = std::all_of(parts.begin(), parts.end(),
                                          [&](const std::string& part) { return contains(options.exclude, part); });
    if (all_excluded) continue;
    Eigen::MatrixXd truth = reference.neutral.V;
    for (const std::string& part : parts)
      truth += reference.shapes[static_cast<size_t>(reference.find(part))] - reference.neutral.V;
    score_shape(name, parts, result.shapes[static_cast<size_t>(k)], truth, false);
  }

  // Combinations (jawOpen+mouthClose): the sum of the parts' displacements in
  // the result and in the reference, scored like a shape but kept out of the
  // mean over shapes.
  for (const std::string& combination : options.combinations ? *options.combinations : default_combinations()) {
    std::vector<std::string> names, parts;
    for (const auto& part : split_plus(combination)) names.push_back(part);
    Eigen::MatrixXd X, truth;
    const bool resolved = names.size() > 1 && combine(names, result, reference, pairs, X, truth, parts);
    const bool all_excluded = std::all_of(names.begin(), names.end(),
                                          [&](const std::string& part) { return contains(options.exclude, part); });
    if (!resolved) {
      if (options.combinations) ev.unmatched_combinations.push_back(combination);
      continue;
    }
    if (!all_excluded) score_shape(combination, parts, X, truth, true);
  }

  for (size_t r = 0; r < region_sum.size(); ++r)
    ev.regions.push_back(
        {static_cast<int>(r), region_shapes[r], region_shapes[r] > 0 ? region_sum[r] / region_shapes[r] : 0.0});
  for (const auto& [key, list] : options.contacts)
    if (!contacts_used.count(key)) ev.unused_contacts.push_back(key);
  return ev;
}

}  // namespace keysmith
