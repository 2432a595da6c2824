// What the invariance tests do to a character and how they compare results:
// a similarity applied to a blendshape set (and undone on a result), shape
// keys in another order, target shapes under other names, and the largest
// gap between two runs' results, shape by shape by source name.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <numeric>
#include <ostream>
#include <random>
#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/pairs.h"
#include "host/method/pipeline.h"

namespace keysmith::testing {

// x -> scale * rotation * x + translation.
struct Similarity {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::RowVector3d translation = Eigen::RowVector3d::Zero();
  std::string label = "identity";

  static Similarity moved(const Eigen::RowVector3d& t) {
    Similarity s;
    s.translation = t;
    s.label = "moved";
    return s;
  }
  static Similarity scaled(double factor) {
    Similarity s;
    s.scale = factor;
    s.label = "scaled " + std::to_string(factor);
    return s;
  }
  static Similarity turned(double degrees) {
    Similarity s;
    s.rotation = Eigen::AngleAxisd(degrees * std::numbers::pi / 180.0, Eigen::Vector3d(0.2, 1.0, 0.1).normalized())
                     .toRotationMatrix();
    s.label = "turned " + std::to_string(degrees) + " deg";
    return s;
  }
  // A random rotation, a scale from 0.01 to 100 and a translation of up to
  // a few times the ICT face's size.
  static Similarity random(std::mt19937& random) {
    std::normal_distribution<double> normal;
    std::uniform_real_distribution<double> uniform(-1.0, 1.0);
    Eigen::Quaterniond q(normal(random), normal(random), normal(random), normal(random));
    Similarity s;
    s.rotation = q.normalized().toRotationMatrix();
    s.scale = std::pow(10.0, 2.0 * uniform(random));
    s.translation = 50.0 * s.scale * Eigen::RowVector3d(uniform(random), uniform(random), uniform(random));
    s.label = "random similarity (scale " + std::to_string(s.scale) + ")";
    return s;
  }

  Eigen::MatrixXd apply(const Eigen::MatrixXd& V) const {
    return (scale * V * rotation.transpose()).rowwise() + translation;
  }
  Eigen::MatrixXd undo(const Eigen::MatrixXd& V) const {
    return ((V.rowwise() - translation) * rotation) / scale;
  }
  BlendshapeSet apply(const BlendshapeSet& set) const {
    BlendshapeSet out = set;
    out.neutral.V = apply(set.neutral.V);
    for (Eigen::MatrixXd& S : out.shapes) S = apply(S);
    return out;
  }
};

// The set with its shape keys in a random order.
inline BlendshapeSet shuffled(const BlendshapeSet& set, std::mt19937& random) {
  std::vector<size_t> order(set.names.size());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), random);
  BlendshapeSet out = set;
  for (size_t k = 0; k < order.size(); ++k) {
    out.names[k] = set.names[order[k]];
    out.shapes[k] = set.shapes[order[k]];
  }
  return out;
}

// Every target shape renamed `prefix + name`, and the pairs with it; a pair
// whose target the set lacks keeps its name.
inline void rename_target_shapes(BlendshapeSet& target, std::vector<NamePair>& pairs, const std::string& prefix) {
  std::map<std::string, std::string> renamed;
  for (std::string& name : target.names) name = renamed[name] = prefix + name;
  for (NamePair& pair : pairs)
    for (std::string& part : pair.target)
      if (renamed.count(part)) part = renamed[part];
}

// The largest vertex distance, over `diagonal`, between the results of `a`
// and `b` of each source expression, `b`'s mapped back through `b_motion`
// (the similarity its target was put under). Every shape of `a` must be in `b`.
struct Gap {
  double value = 0;
  std::string shape;  // where it is largest
};
inline std::ostream& operator<<(std::ostream& out, const Gap& g) {
  return out << "largest gap " << g.value << " of the diagonal (" << g.shape << ")";
}
inline Gap max_gap(const JobResult& a, const JobResult& b, const Similarity& b_motion, double diagonal) {
  std::map<std::string, const ShapeResult*> by_source;
  for (const ShapeResult& shape : b.shapes) by_source[shape.source_name] = &shape;
  EXPECT_EQ(a.shapes.size(), b.shapes.size());
  Gap worst;
  for (const ShapeResult& shape : a.shapes) {
    const auto it = by_source.find(shape.source_name);
    if (it == by_source.end()) {
      ADD_FAILURE() << shape.source_name << " is missing";
      continue;
    }
    EXPECT_EQ(shape.status, it->second->status) << shape.source_name;
    if (shape.status != ShapeStatus::ok || it->second->status != ShapeStatus::ok) continue;
    const double gap = (shape.X - b_motion.undo(it->second->X)).rowwise().norm().maxCoeff() / diagonal;
    if (gap > worst.value) worst = {gap, shape.source_name};
  }
  return worst;
}

}  // namespace keysmith::testing
