// A blendshape set: a neutral mesh and named expressions, as plain Eigen
// arrays laid out as numpy lays out (n, 3) and (k, n, 3) float64 arrays, so
// that the Python module hands them over without copying.
//
//   vertices   n x 3   neutral positions (row-major)
//   triangles  m x 3   vertex indices, counter-clockwise seen from outside
//   names      k       one unique, non-empty name per expression
//   deltas     k x 3n  expression k's displacement of vertex i is
//                      deltas(k, 3i .. 3i+2) (row-major: (k, n, 3) in numpy)
//
// A set loaded from a glTF file keeps where its mesh sat in the file (node
// and mesh names, extras, the node's transform), so that a result made on it
// is saved in place.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "keysmith/export.h"

namespace keysmith {

class KEYSMITH_API Blendshapes {
 public:
  using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
  using Triangles = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;
  using Deltas = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

  Blendshapes();
  // Checked as a file's contents are (finite positions, at least one
  // triangle, indices in range, one unique non-empty name per row of
  // `deltas`, which has 3n columns); InputError naming `label` and the cause
  // otherwise.
  Blendshapes(Vertices vertices, Triangles triangles, std::vector<std::string> names = {}, Deltas deltas = {},
              const std::string& label = "<memory>");
  // The same over a caller's array of shape_count x 3n doubles (row-major),
  // read in place: `owner` keeps it alive as long as this set and its copies
  // live (the Python module passes the numpy array).
  static Blendshapes borrow(Vertices vertices, Triangles triangles, std::vector<std::string> names,
                            const double* deltas, std::shared_ptr<const void> owner,
                            const std::string& label = "<memory>");

  // A .glb / .gltf file (its mesh `mesh` when it has several) or an OBJ
  // folder, as the command line reads them; InputError naming the file.
  static Blendshapes load(const std::string& path, const std::string& mesh = "");
  // A .glb file (smooth normals and morph normals, in place where the set
  // came from a glTF file), or, for a path without an extension, an OBJ
  // folder; written atomically. InputError naming the file when it cannot be.
  void save(const std::string& path, bool normals = true) const;

  const Vertices& vertices() const;
  const Triangles& triangles() const;
  const std::vector<std::string>& names() const;
  // shape_count() x 3n, row-major.
  Eigen::Map<const Deltas> deltas() const;
  // Absolute positions of expression k (n x 3); std::out_of_range outside 0..shape_count()-1.
  Vertices shape(int k) const;
  // Index of the expression called `name`, or -1.
  int find(const std::string& name) const;

  int vertex_count() const;
  int triangle_count() const;
  int shape_count() const;
  // The file it was loaded from, or the label it was given.
  const std::string& label() const;

  struct Data;  // the library's view (host/api)
  const Data& data() const { return *data_; }
  explicit Blendshapes(std::shared_ptr<const Data> data);

 private:
  std::shared_ptr<const Data> data_;
};

}  // namespace keysmith
