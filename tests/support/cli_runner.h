// Runs the built `keysmith` binary as users' scripts do, capturing its exit
// code, stdout and stderr through files in a scratch folder.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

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

// `args` after the keysmith binary's name.
inline CliRun run_keysmith(const std::string& args, const std::filesystem::path& scratch) {
  return run_binary(KEYSMITH_BINARY, args, scratch);
}

}  // namespace keysmith::testing
