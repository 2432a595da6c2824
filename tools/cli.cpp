#include "tools/cli.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <new>
#include <sstream>
#include <vector>

#include "host/core/edit_distance.h"
#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "tools/exit_code.h"

namespace keysmith::cli {

std::optional<std::string> Options::get(const std::string& name) const {
  auto it = values.find(name);
  if (it == values.end()) return std::nullopt;
  return it->second;
}

std::string Options::require(const std::string& name) const {
  auto v = get(name);
  if (!v) throw UsageError("missing --" + name);
  return *v;
}

std::optional<int> Options::get_int(const std::string& name, int min, int max) const {
  const auto v = get(name);
  if (!v) return std::nullopt;
  return parse_int(name, *v, min, max);
}

std::optional<double> Options::get_number(const std::string& name, double min, double max) const {
  const auto v = get(name);
  if (!v) return std::nullopt;
  return parse_number(name, *v, min, max);
}

namespace {

// "--option needs <what> from lo to hi, got 'text'", or "of at least lo"
// when there is no upper bound.
template <class T>
UsageError out_of_range(const std::string& option, const std::string& text, const char* what, T lo, T hi,
                        bool bounded) {
  std::ostringstream message;
  message << "--" << option << " needs " << what;
  if (bounded)
    message << " from " << lo << " to " << hi;
  else
    message << " of at least " << lo;
  message << ", got '" << text << "'";
  return UsageError(message.str());
}

}  // namespace

std::string one_line(const std::string& text) {
  static const char* hex = "0123456789abcdef";
  std::string out;
  out.reserve(text.size());
  for (const char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '\n')
      out += "\\n";
    else if (c == '\r')
      out += "\\r";
    else if (c == '\t')
      out += "\\t";
    else if (c < 0x20 || c == 0x7f)
      out += std::string("\\x") + hex[c >> 4] + hex[c & 15];
    else
      out += ch;
  }
  return out;
}

int parse_int(const std::string& option, const std::string& text, int lo, int hi) {
  size_t used = 0;
  int x = 0;
  try {
    x = std::stoi(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || x < lo || x > hi)
    throw out_of_range(option, text, "a whole number", lo, hi, hi < std::numeric_limits<int>::max());
  return x;
}

double parse_number(const std::string& option, const std::string& text, double lo, double hi) {
  size_t used = 0;
  double x = 0;
  try {
    x = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  // inf and nan are refused whatever the range: no option means anything by them.
  if (used == 0 || used != text.size() || !std::isfinite(x) || !(x >= lo && x <= hi))
    throw out_of_range(option, text, "a finite number", lo, hi, hi < std::numeric_limits<double>::infinity());
  return x;
}

namespace {}  // namespace

std::string did_you_mean(const std::string& name, const std::set<std::string>& options,
                         const std::set<std::string>& flags) {
  std::string best;
  size_t best_distance = suggestion_distance(name) + 1;
  for (const std::set<std::string>* list : {&options, &flags})
    for (const std::string& candidate : *list)
      if (const size_t d = edit_distance(name, candidate); d < best_distance) best_distance = d, best = candidate;
  return best.empty() ? "" : " (did you mean --" + best + "?)";
}

Options parse(int argc, char** argv, int first, const std::set<std::string>& allowed,
              const std::set<std::string>& allowed_flags) {
  for (int i = first; i < argc; ++i)
    if (std::string(argv[i]) == "--list-options") throw OptionList{allowed, allowed_flags};
  Options o;
  for (int i = first; i < argc; ++i) {
    std::string a = argv[i];
    // Short spellings of the two common flags, where the command has them.
    if (a == "-q" && allowed_flags.count("quiet")) a = "--quiet";
    if (a == "-v" && allowed_flags.count("verbose")) a = "--verbose";
    if (a.rfind("--", 0) != 0) {
      o.positional.push_back(a);
      continue;
    }
    std::string name = a.substr(2), value;
    if (allowed_flags.count(name)) {
      if (!o.flags.insert(name).second) throw UsageError("--" + name + " given twice");
      continue;
    }
    const auto eq = name.find('=');
    if (eq != std::string::npos) name = name.substr(0, eq);
    if (allowed_flags.count(name)) throw UsageError("--" + name + " takes no value");
    // Before its value is looked for: a misspelt flag at the end of the line
    // is unknown, not an option without a value.
    if (!allowed.count(name)) throw UsageError("unknown option --" + name + did_you_mean(name, allowed, allowed_flags));
    if (eq != std::string::npos) {
      value = a.substr(2 + eq + 1);
    } else {
      if (i + 1 >= argc) throw UsageError("--" + name + " needs a value");
      value = argv[++i];
    }
    if (o.values.count(name)) throw UsageError("--" + name + " given twice");
    o.values[name] = value;
  }
  return o;
}

CharacterPair read_character_pair(const Options& o) {
  CharacterPair pair;
  pair.source_path = o.require("source");
  pair.target_path = o.require("target");
  pair.source = read_blendshape_set(pair.source_path);
  pair.target = read_blendshape_set(pair.target_path);
  std::optional<std::vector<NamePair>> explicit_pairs;
  const std::string pairs_path = o.get("pairs").value_or("");
  if (!pairs_path.empty()) explicit_pairs = read_pairs(pairs_path);
  pair.names = pairs_in_target(match_names(pair.source.names, pair.target.names, explicit_pairs, pairs_path));
  return pair;
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

std::string command_help(const std::string& usage, const std::string& name) {
  // The command's own lines: its synopsis ("  name ...") and the lines
  // indented under it, up to the next command or the end of the list.
  std::istringstream in(usage);
  std::string line, own, common;
  bool in_command = false, after_commands = false;
  while (std::getline(in, line)) {
    if (after_commands) {
      common += line + "\n";
      continue;
    }
    const bool synopsis = line.size() > 2 && line.compare(0, 2, "  ") == 0 && line[2] != ' ';
    if (synopsis)
      in_command = line.compare(2, name.size() + 1, name + " ") == 0;
    else if (line.empty() && !own.empty())
      after_commands = true;
    if (in_command && (synopsis || line.compare(0, 3, "   ") == 0)) own += line.substr(2) + "\n";
  }
  if (own.empty()) return usage;
  return "usage: keysmith " + own + "\n" + common;
}

int run_command(int argc, char** argv, const std::vector<Command>& commands, const char* usage) {
  auto code = [](ExitCode c) { return static_cast<int>(c); };
  if (argc < 2) {
    std::fputs(usage, stderr);
    return code(ExitCode::usage);
  }
  const std::string command = argv[1];
  try {
    if (command == "--help" || command == "-h" || command == "help") {
      std::fputs(usage, stdout);
      return code(ExitCode::success);
    }
    if (command == "--version") {
      std::printf("%s %s\n", std::filesystem::path(argv[0]).filename().c_str(), KEYSMITH_VERSION);
      return code(ExitCode::success);
    }
    for (const Command& c : commands) {
      if (command != c.name) continue;
      // `keysmith retarget --help`: that command's part of the usage.
      for (int i = 2; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--help" || a == "-h") {
          std::fputs(command_help(usage, command).c_str(), stdout);
          return code(ExitCode::success);
        }
      }
      return c.run(argc, argv);
    }
    throw UsageError("unknown command '" + command + "'");
  } catch (const OptionList& list) {
    // Every option the command's parser accepts, as `--name VALUE` or
    // `--name` (flags), one per line: for shell completion and for the test
    // that --help lists them all.
    for (const std::string& name : list.values) std::printf("--%s VALUE\n", name.c_str());
    for (const std::string& name : list.flags) std::printf("--%s\n", name.c_str());
    return code(ExitCode::success);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "error: %s\n%s", one_line(e.what()).c_str(), "run `keysmith --help` for usage\n");
    return code(ExitCode::usage);
  } catch (const InputError& e) {
    std::fprintf(stderr, "error: %s\n", one_line(e.what()).c_str());
    return code(ExitCode::bad_input);
  } catch (const NumericalError& e) {
    std::fprintf(stderr, "error: %s\n", one_line(e.what()).c_str());
    return code(ExitCode::numerical);
  } catch (const DeviceError& e) {
    std::fprintf(stderr, "error: %s\n", one_line(e.what()).c_str());
    return code(ExitCode::device);
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "error: out of memory\n");
    return code(ExitCode::numerical);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", one_line(e.what()).c_str());
    return code(ExitCode::numerical);
  }
}

}  // namespace keysmith::cli
