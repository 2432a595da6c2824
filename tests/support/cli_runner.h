// Runs the built `keysmith` binary as users' scripts do, capturing its exit
// code, stdout and stderr through files in a scratch folder.
#pragma once

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace keysmith::testing {

struct CliRun {
  int code;
  std::string out, err;
};

inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Runs `binary` with `args`; stdout.txt and stderr.txt land in `scratch`.
inline CliRun run_binary(const std::string& binary, const std::string& args, const std::filesystem::path& scratch) {
  const std::string out = (scratch / "stdout.txt").string(), err = (scratch / "stderr.txt").string();
  const int status = std::system((binary + " " + args + " >" + out + " 2>" + err).c_str());
  return {WEXITSTATUS(status), slurp(out), slurp(err)};
}

// The report a run of `args` wrote (the value of --report, its quotes
// removed), with the schema kind of its command (docs/schemas/KIND-report),
// or {"", ""}.
inline std::pair<std::string, std::string> written_report(const std::string& args) {
  std::vector<std::string> words;
  std::istringstream in(args);
  for (std::string w; in >> w;) words.push_back(w);
  if (words.empty()) return {};
  const std::string& command = words[0];
  const std::string kind = command == "transfer" || command == "retarget" ? "job"
                           : command == "batch" || command == "evaluate" || command == "suggest" ? command
                                                                                                  : "";
  for (size_t k = 0; k + 1 < words.size(); ++k)
    if (words[k] == "--report" && !kind.empty()) {
      std::string path = words[k + 1];
      if (path.size() >= 2 && (path.front() == '\'' || path.front() == '"')) path = path.substr(1, path.size() - 2);
      return {kind, path};
    }
  return {};
}

// `args` after the keysmith binary's name. A report the run wrote is
// validated against its JSON Schema (docs/schemas/, tests/validate_reports.py):
// every report a test writes conforms.
inline CliRun run_keysmith(const std::string& args, const std::filesystem::path& scratch) {
  CliRun run = run_binary(KEYSMITH_BINARY, args, scratch);
  if (const auto [kind, path] = written_report(args); !kind.empty() && std::filesystem::exists(path)) {
    // The check's output goes beside the scratch folder, not into it: tests count what a run leaves there.
    const std::string log = (std::filesystem::temp_directory_path() /
                             ("keysmith_schema_check_" + std::to_string(::getpid()) + ".txt"))
                                .string();
    const int status = std::system(("/usr/bin/python3 " KEYSMITH_SOURCE_DIR "/tests/validate_reports.py " + kind +
                                    " '" + path + "' >'" + log + "' 2>&1")
                                       .c_str());
    EXPECT_EQ(WEXITSTATUS(status), 0) << slurp(log);
    std::filesystem::remove(log);
  }
  return run;
}

}  // namespace keysmith::testing
