// The Khronos glTF validator (tools/validator, run with node) on a written
// file: shared by the GLB tests of test_io.cpp and test_glb_writer.cpp.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace keysmith::testing {

inline const std::string kValidatorDir = KEYSMITH_SOURCE_DIR "/tools/validator";

// Why the Khronos validator cannot run here, or "" when it can.
inline std::string validator_missing() {
  if (std::system("node --version > /dev/null 2>&1") != 0) return "node is not installed";
  if (!std::filesystem::exists(kValidatorDir + "/node_modules/gltf-validator"))
    return "tools/validator/node_modules/gltf-validator is missing (npm install in tools/validator)";
  return "";
}

// Runs the validator on `glb` and returns its JSON report.
inline nlohmann::json validate(const std::string& glb) {
  const std::string report = glb + ".report.json";
  const std::string command = "node '" + kValidatorDir + "/validate.js' '" + glb + "' > '" + report + "' 2>&1";
  const int status = std::system(command.c_str());
  std::ifstream in(report, std::ios::binary);
  const std::vector<char> text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  nlohmann::json json = nlohmann::json::parse(text.begin(), text.end(), nullptr, false);
  EXPECT_FALSE(json.is_discarded()) << "validator output: " << std::string(text.begin(), text.end());
  EXPECT_EQ(status, 0) << std::string(text.begin(), text.end());
  return json;
}

// Expects the validator to report no error on `glb`.
inline void expect_valid_glb(const std::string& glb) {
  const nlohmann::json report = validate(glb);
  ASSERT_TRUE(report.contains("errors"));
  EXPECT_EQ(report["errors"].get<int>(), 0) << report.dump(1);
}

}  // namespace keysmith::testing
