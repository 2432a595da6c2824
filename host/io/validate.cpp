// The validation shared by all blendshape readers (host/io/validate.h).
#include "host/io/validate.h"

#include <Eigen/Geometry>
#include <sstream>
#include <string>
#include <unordered_map>

#include "host/core/errors.h"
#include "host/core/mesh.h"

namespace keysmith {

namespace {

std::string in_quotes(const std::string& s) { return "'" + s + "'"; }

// Index of the first row of V holding a NaN or infinity, or -1.
Eigen::Index first_non_finite_row(const Eigen::MatrixXd& V) {
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    if (!V.row(i).allFinite()) return i;
  return -1;
}

// Names seen so far, so that a duplicate names both of its shapes.
class NameCheck {
 public:
  explicit NameCheck(const std::string& path) : path_(path) {}
  void add(const std::string& name, size_t k) {
    if (name.empty()) throw InputError(path_ + ": shape " + std::to_string(k) + " has an empty name");
    if (const auto [it, inserted] = first_index_.emplace(name, k); !inserted)
      throw InputError(path_ + ": duplicate target name " + in_quotes(name) + " (shapes " + std::to_string(it->second) +
                       " and " + std::to_string(k) + ")");
  }

 private:
  const std::string& path_;
  std::unordered_map<std::string, size_t> first_index_;
};

}  // namespace

void validate_neutral(const Mesh& mesh, const std::string& path) {
  const auto fail = [&](const std::string& cause) { throw InputError(path + ": " + cause); };
  if (mesh.V.cols() != 3) fail("vertex positions have " + std::to_string(mesh.V.cols()) + " columns, expected 3");
  if (mesh.F.cols() != 3) fail("triangles have " + std::to_string(mesh.F.cols()) + " columns, expected 3");
  if (mesh.F.rows() == 0) fail("the mesh has no triangles");
  const Eigen::Index vertex_count = mesh.V.rows();
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int c = 0; c < 3; ++c)
      if (mesh.F(f, c) < 0 || mesh.F(f, c) >= vertex_count)
        fail("triangle " + std::to_string(f) + " references vertex " + std::to_string(mesh.F(f, c)) +
             ", the mesh has " + std::to_string(vertex_count) + " vertices");
  if (const Eigen::Index i = first_non_finite_row(mesh.V); i >= 0)
    fail("neutral vertex " + std::to_string(i) + " has a non-finite coordinate");
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i)
    if (const double m = mesh.V.row(i).cwiseAbs().maxCoeff(); m > kMaxCoordinate) {
      std::ostringstream cause;
      cause << "neutral vertex " << i << " has a coordinate of magnitude " << m << ", beyond the " << kMaxCoordinate
            << " keysmith accepts";
      fail(cause.str());
    }
  // A mesh whose every triangle has no area (all vertices on one point or
  // one line) has no gradients to transfer; some degenerate triangles among
  // good ones are common and are left out of the solve instead.
  bool any_area = false;
  for (Eigen::Index f = 0; f < mesh.F.rows() && !any_area; ++f) {
    const Eigen::RowVector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    any_area = (b - a).cross(c - a).squaredNorm() > 0.0;
  }
  if (!any_area)
    fail("the mesh is degenerate: every one of its " + std::to_string(mesh.F.rows()) +
         " triangles has zero area (its vertices lie on one point or line)");
}

void validate_shape_names(const std::vector<std::string>& names, const std::string& path) {
  NameCheck check(path);
  for (size_t k = 0; k < names.size(); ++k) check.add(names[k], k);
}

void validate_shape(const Eigen::MatrixXd& S, Eigen::Index vertex_count, int k, const std::string& name,
                    const std::string& path) {
  const std::string label = path + ": shape " + std::to_string(k) + " " + in_quotes(name);
  if (S.rows() != vertex_count || S.cols() != 3)
    throw InputError(label + " has " + std::to_string(S.rows()) + " vertices, neutral has " +
                     std::to_string(vertex_count));
  if (const Eigen::Index i = first_non_finite_row(S); i >= 0)
    throw InputError(label + " vertex " + std::to_string(i) + " has a non-finite coordinate");
}

void validate_expression(const Eigen::MatrixXd& S, const Mesh& neutral, double neutral_diagonal, int k,
                         const std::string& name, const std::string& path) {
  validate_shape(S, neutral.V.rows(), k, name, path);
  const double limit = kMaxMotion * neutral_diagonal;
  for (Eigen::Index i = 0; i < S.rows(); ++i)
    if (const double d = (S.row(i) - neutral.V.row(i)).norm(); !(d <= limit)) {
      std::ostringstream cause;
      cause << path << ": shape " << k << " " << in_quotes(name) << " vertex " << i << " moves " << d << ", beyond "
            << kMaxMotion << " times the neutral's diagonal (a magnitude no expression has)";
      throw InputError(cause.str());
    }
}

void validate_blendshape_set(const BlendshapeSet& set, const std::string& path) {
  if (set.names.size() != set.shapes.size())
    throw InputError(path + ": " + std::to_string(set.names.size()) + " names for " +
                     std::to_string(set.shapes.size()) + " shapes");
  validate_neutral(set.neutral, path);
  // Shape by shape, name first, so that the first problem in file order is
  // the one reported.
  NameCheck names(path);
  for (size_t k = 0; k < set.shapes.size(); ++k) {
    names.add(set.names[k], k);
    validate_shape(set.shapes[k], set.neutral.V.rows(), static_cast<int>(k), set.names[k], path);
  }
}

}  // namespace keysmith
