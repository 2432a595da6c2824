#include "host/method/soft_borders.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "compute/math/parallel_for.h"

namespace keysmith {
namespace {

// exp(t) for t in [-4.5, 0], the Gaussian over the 3-sigma support, written
// so that the compiler vectorises a loop of it (std::exp does not): t = k ln2
// + r with |r| <= ln2 / 2, e^r by its Taylor series to degree 9 (truncation
// below 1e-11 relative, four orders under the mixing's tolerance; Estrin's
// scheme, for short dependency chains), times 2^k through the exponent bits.
inline double support_exp(double t) {
  constexpr double log2e = 1.4426950408889634, ln2_hi = 0.693147180369123816490, ln2_lo = 1.90821492927058770002e-10;
  constexpr double shifter = 0x1.8p52;  // adding it rounds to an integer held in the low mantissa bits
  const double shifted = t * log2e + shifter;
  const double k = shifted - shifter;
  const double r = (t - k * ln2_hi) - k * ln2_lo;
  const double r2 = r * r, r4 = r2 * r2;
  const double p01 = 1.0 + r, p23 = 1.0 / 2 + r * (1.0 / 6), p45 = 1.0 / 24 + r * (1.0 / 120),
               p67 = 1.0 / 720 + r * (1.0 / 5040), p89 = 1.0 / 40320 + r * (1.0 / 362880);
  const double p = (p01 + r2 * p23) + r4 * ((p45 + r2 * p67) + r4 * p89);
  // k sits in the low bits of `shifted` (two's complement for k < 0): moved
  // to the exponent field it multiplies p by 2^k.
  return std::bit_cast<double>(std::bit_cast<uint64_t>(p) + (std::bit_cast<uint64_t>(shifted) << 52));
}

// share[r] = sum over the samples s of region r (positions [begin[r],
// begin[r + 1])) within the cut-off (d2 <= cutoff2) of a[s] exp(-d2 inv),
// where d2 is the squared distance from c to sample s summed as
// (C.row(i) - C.row(j)).squaredNorm() is: the cut-off keeps exactly the
// samples it always kept. The Gaussian loop is branch-free (a value outside is
// computed clamped and multiplied by 0) so that it vectorises, and each
// region's run is summed four lanes at a time; compiled for AVX2 too, chosen
// when the processor has it (no FMA: the same roundings). `g` is scratch of
// begin[regions] entries.
#if defined(__GNUC__) && defined(__x86_64__) && defined(__ELF__)
__attribute__((target_clones("avx2", "default")))
#endif
void region_shares(const double* x, const double* y, const double* z, const double* a, const Eigen::Index* begin,
                   int regions, const double* c, double inv, double cutoff2, double* g, double* share) {
  const double cx = c[0], cy = c[1], cz = c[2];
  for (Eigen::Index s = 0; s < begin[regions]; ++s) {
    const double dx = cx - x[s], dy = cy - y[s], dz = cz - z[s];
    const double d2 = dx * dx + dy * dy + dz * dz;
    const double inside = d2 <= cutoff2;
    g[s] = inside * a[s] * support_exp(-std::min(d2, cutoff2) * inv);
  }
  for (int r = 0; r < regions; ++r) {
    double lane[4] = {0, 0, 0, 0};
    Eigen::Index s = begin[r];
    for (; s + 4 <= begin[r + 1]; s += 4)
      for (int l = 0; l < 4; ++l) lane[l] += g[s + l];
    for (; s < begin[r + 1]; ++s) lane[0] += g[s];
    share[r] = (lane[0] + lane[1]) + (lane[2] + lane[3]);
  }
}

// Asks for transparent huge pages for [p, p + bytes): the matrix is large
// (52,220 x 64 entries, 40 MB, on ICT's full head) and written once, and on
// virtual machines a first-touch page fault can cost 10 us: 0.1 s for 4 KiB
// pages, 2 ms for 2 MiB ones (measured). Only a hint; a no-op elsewhere.
void prefer_huge_pages([[maybe_unused]] const void* p, [[maybe_unused]] size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr uintptr_t huge = uintptr_t{2} << 20;
  const uintptr_t first = (reinterpret_cast<uintptr_t>(p) + huge - 1) & ~(huge - 1),
                  last = (reinterpret_cast<uintptr_t>(p) + bytes) & ~(huge - 1);
  if (last > first) madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
#endif
}

}  // namespace

Eigen::SparseMatrix<double, Eigen::RowMajor> region_mixing(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                                                           const Regions& regions, double radius, int samples) {
  const Eigen::Index m = F.rows();
  const int count = regions.count;
  Eigen::SparseMatrix<double, Eigen::RowMajor> A(m, count);
  // Hard borders, or one region (whose every weight row is its own): one-hot.
  if (!(radius > 0) || count == 1) {
    std::vector<Eigen::Triplet<double>> entries;
    for (Eigen::Index i = 0; i < m; ++i) entries.emplace_back(static_cast<int>(i), regions.triangle_region(i), 1.0);
    A.setFromTriplets(entries.begin(), entries.end());
    return A;
  }
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> C(m, 3);
  Eigen::VectorXd area(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const Eigen::RowVector3d a = V.row(F(i, 0)), b = V.row(F(i, 1)), c = V.row(F(i, 2));
    C.row(i) = (a + b + c) / 3.0;
    area(i) = 0.5 * (b - a).cross(c - a).norm();
  }
  // Every stride-th triangle stands for its neighbours; the stride keeps the
  // result deterministic and the sample spread evenly over the mesh order.
  // The samples are grouped by region (in mesh order within one), as arrays of
  // coordinates and areas: a region's share is the sum of one contiguous run.
  const Eigen::Index stride = std::max<Eigen::Index>(1, m / std::max(1, samples));
  std::vector<Eigen::Index> begin(static_cast<size_t>(count) + 1, 0);
  for (Eigen::Index j = 0; j < m; j += stride) ++begin[static_cast<size_t>(regions.triangle_region(j)) + 1];
  for (size_t r = 0; r < static_cast<size_t>(count); ++r) begin[r + 1] += begin[r];
  const Eigen::Index S = begin.back();
  Eigen::ArrayXd sx(S), sy(S), sz(S), sa(S);
  {
    std::vector<Eigen::Index> next(begin.begin(), begin.end() - 1);
    for (Eigen::Index j = 0; j < m; j += stride) {
      const Eigen::Index s = next[static_cast<size_t>(regions.triangle_region(j))]++;
      sx(s) = C(j, 0), sy(s) = C(j, 1), sz(s) = C(j, 2), sa(s) = area(j);
    }
  }
  const double inv = 1.0 / (2.0 * radius * radius), cutoff2 = 9.0 * radius * radius;  // 3 sigma

  // Row i is written straight into the matrix's storage, at a slot of `count`
  // entries (no dense #F x #regions copy, no triplets: on large meshes the
  // fresh memory costs more than the arithmetic), and the rows are then packed.
  const auto slot = static_cast<size_t>(count);
  A.data().resize(static_cast<Eigen::Index>(static_cast<size_t>(m) * slot));
  double* value = A.valuePtr();
  int* column = A.innerIndexPtr();
  prefer_huge_pages(value, static_cast<size_t>(m) * slot * sizeof(double));
  prefer_huge_pages(column, static_cast<size_t>(m) * slot * sizeof(int));
  std::vector<int> kept(static_cast<size_t>(m));
  const long block = 256, blocks = static_cast<long>((m + block - 1) / block);
  parallel_for(
      blocks,
      [&](long b) {
        std::vector<double> g(static_cast<size_t>(S)), row(slot);
        const Eigen::Index end = std::min<Eigen::Index>(m, (b + 1) * block);
        for (Eigen::Index i = b * block; i < end; ++i) {
          region_shares(sx.data(), sy.data(), sz.data(), sa.data(), begin.data(), count, C.row(i).data(), inv, cutoff2,
                        g.data(), row.data());
          double total = 0;
          for (double v : row) total += v;
          if (!(total > 0)) {  // nothing sampled nearby: keep its own region
            std::fill(row.begin(), row.end(), 0.0);
            row[static_cast<size_t>(regions.triangle_region(i))] = total = 1.0;
          }
          // Drop the negligible entries and renormalise the rest.
          double sum = 0;
          for (double& v : row) {
            v /= total;
            if (v > 1e-6) sum += v;
          }
          const size_t first = static_cast<size_t>(i) * slot;
          int n = 0;
          for (size_t r = 0; r < slot; ++r)
            if (row[r] > 1e-6) value[first + n] = row[r] / sum, column[first + n] = static_cast<int>(r), ++n;
          kept[static_cast<size_t>(i)] = n;
        }
      },
      1);
  int* outer = A.outerIndexPtr();
  size_t nnz = 0;
  for (size_t i = 0; i < static_cast<size_t>(m); ++i) {
    outer[i] = static_cast<int>(nnz);
    const size_t first = i * slot, n = static_cast<size_t>(kept[i]);
    if (first != nnz) {  // packing moves entries to lower addresses only
      std::copy(value + first, value + first + n, value + nnz);
      std::copy(column + first, column + first + n, column + nnz);
    }
    nnz += n;
  }
  outer[m] = static_cast<int>(nnz);
  A.data().resize(static_cast<Eigen::Index>(nnz));  // keeps the allocation
  return A;
}

}  // namespace keysmith
