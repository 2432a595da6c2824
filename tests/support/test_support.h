// Helpers the unit tests share: a scratch folder per test, and the message of
// an expected InputError.
#pragma once

#include <gtest/gtest.h>

#include <sstream>

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>

#include "host/core/errors.h"

namespace keysmith::testing {

// A measured number for the test's record (gtest's XML, `ctest
// --output-junit`), not its output: the suite states facts, it does not print
// tables (the studies, label `study`, do).
template <class... Parts>
void record(const std::string& key, const Parts&... parts) {
  std::ostringstream text;
  (text << ... << parts);
  ::testing::Test::RecordProperty(key, text.str());
}

// A fresh folder per test (named after the suite, the test and the process),
// removed afterwards.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() / ("keysmith_" + std::string(info->test_suite_name()) + "_" +
                                                      info->name() + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// The message of the InputError `f` throws, or "(no InputError)".
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

}  // namespace keysmith::testing
