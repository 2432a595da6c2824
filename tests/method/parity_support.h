// Shared by the whole-job parity tests: how far two backends' results of the
// same job lie apart.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>

#include "host/method/pipeline.h"

namespace keysmith::testing {

// The largest vertex distance between the results of a shape, over the
// diagonal; each shape is also expected under `bar`.
inline double max_result_gap(const JobResult& a, const JobResult& b, double diagonal, double bar, const char* what) {
  EXPECT_EQ(a.shapes.size(), b.shapes.size());
  double worst = 0;
  for (size_t k = 0; k < std::min(a.shapes.size(), b.shapes.size()); ++k) {
    EXPECT_EQ(a.shapes[k].name, b.shapes[k].name);
    const double gap = (a.shapes[k].X - b.shapes[k].X).rowwise().norm().maxCoeff() / diagonal;
    EXPECT_LT(gap, bar) << what << " " << a.shapes[k].name;
    worst = std::max(worst, gap);
  }
  return worst;
}

}  // namespace keysmith::testing
