// The real characters of data/ (ICT-FaceKit, the MakeHuman head, Godette;
// data/README.md), at KEYSMITH_DATA_DIR (the CMake cache variable of that
// name, default data/ in the repository). They are part of the repository,
// so a test that needs them fails, naming the folder, where they are missing:
// it never skips.
#pragma once

#include <string>

namespace keysmith::testing {

inline const std::string kDataDir = KEYSMITH_DATA_DIR;

}  // namespace keysmith::testing

// Fails the test (returning from it) unless `condition` holds.
#define REQUIRE_TEST_DATA(condition) \
  if (!(condition)) FAIL() << "the test data is missing: " KEYSMITH_DATA_DIR " (data/ in the repository, or -DKEYSMITH_DATA_DIR)"
