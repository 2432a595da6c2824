// Helpers of the Vulkan backend's tests (test_vulkan_kernels.cpp,
// test_vulkan_chains.cpp): one device for the process, the skip-or-fail rule
// of REQUIRE_VULKAN_DEVICE, error measures, seeded random input and the real
// ICT face.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <numbers>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "compute/kernels.h"
#include "compute/vulkan/vulkan_backend.h"
#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "tests/support/test_data.h"

namespace keysmith::vulkan_test {

// For RecordProperty: the measured errors, three significant digits.
inline std::string sci(double x) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", x);
  return text;
}

inline bool vulkan_required() {
  const char* v = std::getenv("KEYSMITH_REQUIRE_VULKAN");
  return v && std::string(v) == "1";
}

// One device and its pipelines for the whole test program (an inline
// function's static is one object across files): on lavapipe each backend
// costs a device and eight shader compilations.
struct Backends {
  std::unique_ptr<KernelBackend> cpu = make_reference_backend();
  std::unique_ptr<KernelBackend> gpu;
  std::string why_not;  // when gpu is null
};
inline Backends& backends() {
  static Backends b = [] {
    Backends out;
    try {
      out.gpu = make_vulkan_backend();
    } catch (const DeviceError& e) {
      out.why_not = e.what();
    }
    return out;
  }();
  return b;
}

// Skips (or, where CI requires a device, fails) the calling test.
#define REQUIRE_VULKAN_DEVICE()                                                                                  \
  do {                                                                                                           \
    if (!backends().gpu) {                                                                                       \
      if (vulkan_required()) FAIL() << "KEYSMITH_REQUIRE_VULKAN=1 but no Vulkan device: " << backends().why_not; \
      GTEST_SKIP() << "no Vulkan device: " << backends().why_not;                                                \
    }                                                                                                            \
  } while (0)

inline KernelBackend& cpu() { return *backends().cpu; }
inline KernelBackend& gpu() { return *backends().gpu; }

// ---- comparison ----------------------------------------------------------

// The larger of two errors, NaN if either is: a NaN result must fail.
inline double worse(double a, double b) { return std::isnan(a) || b <= a ? a : b; }

// max over entries of |a - b| / scale(row), scale(row) > 0.
template <class Scale>
inline double max_scaled_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, Scale&& scale) {
  EXPECT_EQ(a.rows(), b.rows());
  EXPECT_EQ(a.cols(), b.cols());
  if (a.rows() != b.rows() || a.cols() != b.cols()) return INFINITY;
  double worst = 0;
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    worst = worse(worst, (a.row(i) - b.row(i)).cwiseAbs().maxCoeff<Eigen::PropagateNaN>() / scale(i));
  }
  return worst;
}

inline double max_abs_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return max_scaled_error(a, b, [](Eigen::Index) { return 1.0; });
}

// ---- input ---------------------------------------------------------------

struct Shapes {
  Eigen::MatrixXd V;  // neutral
  Eigen::MatrixXi F;
  std::vector<Eigen::MatrixXd> X;  // shapes
};

inline Eigen::Matrix3d random_rotation(std::mt19937& rng, double max_angle) {
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> angle(-max_angle, max_angle);
  const Eigen::Vector3d axis = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
  return Eigen::AngleAxisd(angle(rng), axis).toRotationMatrix();
}

// A jittered (nx x ny) grid, off the origin (as a character placed in a
// scene), with one degenerate triangle, and `count` shapes: each a rotation,
// an anisotropic scale and a smooth wave of the neutral, plus noise; the last
// one collapses a vertex onto its neighbour (degenerate deformed triangles).
inline Shapes random_shapes(int nx, int ny, int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3), unit(-1.0, 1.0);
  Shapes s;
  s.V.resize(nx * ny, 3);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      s.V.row(j * nx + i) << 5.0 + i + jitter(rng), -3.0 + j + jitter(rng), 0.2 * std::sin(0.3 * i) + 0.1 * jitter(rng);
  s.F.resize(2 * (nx - 1) * (ny - 1) + 1, 3);
  int t = 0;
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = j * nx + i, b = a + 1, c = a + nx + 1, d = a + nx;
      s.F.row(t++) << a, b, c;
      s.F.row(t++) << a, c, d;
    }
  s.F.row(t) << 0, 0, 1;  // zero area at rest: RestFrames::valid = 0
  for (int k = 0; k < count; ++k) {
    const Eigen::Matrix3d A =
        random_rotation(rng, 1.5) *
        Eigen::Vector3d(1 + 0.3 * unit(rng), 1 + 0.3 * unit(rng), 1 + 0.3 * unit(rng)).asDiagonal();
    Eigen::MatrixXd X = s.V * A.transpose();
    for (Eigen::Index v = 0; v < X.rows(); ++v)
      X.row(v) += Eigen::RowVector3d(0.3 * std::sin(0.5 * s.V(v, 1) + k), 0.2 * std::cos(0.4 * s.V(v, 0)), 0.0) +
                  0.05 * Eigen::RowVector3d(unit(rng), unit(rng), unit(rng));
    s.X.push_back(std::move(X));
  }
  s.X.back().row(nx + 1) = s.X.back().row(nx);
  return s;
}

// A random R Y: R a rotation up to `max_angle` about a random axis, Y
// symmetric positive definite with eigenvalues in [0.5, 2] (so its polar
// rotation is R and its condition number at most 4).
inline Eigen::Matrix3d random_mapping(std::mt19937& rng, double max_angle) {
  std::uniform_real_distribution<double> eigenvalue(0.5, 2.0);
  const Eigen::Matrix3d W = random_rotation(rng, std::numbers::pi);
  const Eigen::Vector3d lambda(eigenvalue(rng), eigenvalue(rng), eigenvalue(rng));
  return random_rotation(rng, max_angle) * W * lambda.asDiagonal() * W.transpose();
}

inline Eigen::MatrixXd pack_rows(const std::vector<Eigen::Matrix3d>& Ms) {
  Eigen::MatrixXd out(static_cast<Eigen::Index>(Ms.size()), 9);
  for (size_t i = 0; i < Ms.size(); ++i)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) out(static_cast<Eigen::Index>(i), 3 * r + c) = Ms[i](r, c);
  return out;
}

// P examples of m triangles: S, T = f S with f = T S^-1 a random mapping whose
// rotation stays below 160 degrees (so q's real part is clearly positive and
// the sign convention w >= 0 is unambiguous in float). The first rows are the
// cases that must be flagged: det S = 0, det f < 0, and a NaN.
inline void random_training(int P, int m, unsigned seed, std::vector<Eigen::MatrixXd>& S,
                            std::vector<Eigen::MatrixXd>& T) {
  std::mt19937 rng(seed);
  for (int e = 0; e < P; ++e) {
    std::vector<Eigen::Matrix3d> s, t;
    for (int i = 0; i < m; ++i) {
      const Eigen::Matrix3d Si = random_mapping(rng, std::numbers::pi), f = random_mapping(rng, 2.79);
      s.push_back(Si);
      t.push_back(f * Si);
    }
    s[0].row(2).setZero();
    t[1] = Eigen::Vector3d(1, 1, -1).asDiagonal() * t[1];
    t[2](1, 1) = NAN;
    S.push_back(pack_rows(s));
    T.push_back(pack_rows(t));
  }
}

// Vertex lists of regions given per-triangle labels, as the §3 sums need them.
inline RegionVertices region_vertices(const Eigen::MatrixXi& F, const Eigen::VectorXi& label, int regions) {
  std::vector<std::set<int>> members(static_cast<size_t>(regions));
  for (Eigen::Index i = 0; i < F.rows(); ++i)
    for (int c = 0; c < 3; ++c) members[static_cast<size_t>(label(i))].insert(F(i, c));
  RegionVertices rv;
  rv.offset.push_back(0);
  for (const auto& m : members) {
    rv.vertex.insert(rv.vertex.end(), m.begin(), m.end());
    rv.offset.push_back(static_cast<int>(rv.vertex.size()));
  }
  return rv;
}

// Region weights (#regions x P per shape) as the weights each triangle blends
// with (#F x P per shape): its region's row, the hard-border case.
inline std::vector<Eigen::MatrixXd> per_triangle(const std::vector<Eigen::MatrixXd>& weights,
                                                 const Eigen::VectorXi& triangle_region) {
  std::vector<Eigen::MatrixXd> out;
  for (const Eigen::MatrixXd& W : weights) {
    Eigen::MatrixXd Wt(triangle_region.size(), W.cols());
    for (Eigen::Index i = 0; i < triangle_region.size(); ++i) Wt.row(i) = W.row(triangle_region(i));
    out.push_back(std::move(Wt));
  }
  return out;
}

inline std::vector<Eigen::MatrixXd> random_weights(int count, int regions, int P, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> w(0.0, 1.0);
  std::vector<Eigen::MatrixXd> out;
  for (int k = 0; k < count; ++k) out.push_back(Eigen::MatrixXd::NullaryExpr(regions, P, [&] { return w(rng); }));
  return out;
}

inline const BlendshapeSet* ict_face() {
  static const std::optional<BlendshapeSet> set = []() -> std::optional<BlendshapeSet> {
    const std::string path = KEYSMITH_DATA_DIR "/ict/ict_face.glb";
    if (!std::filesystem::exists(path)) return std::nullopt;
    return read_gltf(path);
  }();
  return set ? &*set : nullptr;
}

#define REQUIRE_ICT_FACE()                                                                                        \
  do {                                                                                                            \
    REQUIRE_TEST_DATA(ict_face()); \
  } while (0)

}  // namespace keysmith::vulkan_test
