// Shared pieces of the `keysmith` command's subcommands: option parsing and
// the usage error. Each subcommand lives in its own cmd_*.cpp and is listed in
// keysmith.cpp's command table.
#pragma once

#include <limits>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/pairs.h"

namespace keysmith::cli {

// A mistake in the command line itself (exit code 1).
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// --name value options (also --name=value) and positional arguments.
struct Options {
  std::vector<std::string> positional;
  std::map<std::string, std::string> values;
  std::set<std::string> flags;  // options that take no value, as given

  bool has(const std::string& flag) const { return flags.count(flag) > 0; }

  std::optional<std::string> get(const std::string& name) const;
  std::string require(const std::string& name) const;  // throws UsageError when absent
  // A numeric option, absent: nullopt; else parse_int / parse_number of its
  // value in min..max.
  std::optional<int> get_int(const std::string& name, int min, int max = std::numeric_limits<int>::max()) const;
  std::optional<double> get_number(const std::string& name, double min,
                                   double max = std::numeric_limits<double>::infinity()) const;
};

// " (did you mean --soft-border?)" for the option or flag nearest to a
// misspelt `name` (at most two edits away, one for short names), else "".
std::string did_you_mean(const std::string& name, const std::set<std::string>& options,
                         const std::set<std::string>& flags);

// `text` safe to print as one line: newlines, tabs and other control
// characters (in file or shape names, say) escaped as \n, \t, \x1b, so a
// message can neither split over lines nor forge one.
std::string one_line(const std::string& text);

// `text`, the value (or a part of the value) of --`option`, as a whole number /
// a number in lo..hi; the whole text must be the number. Otherwise a
// UsageError naming the option, the range and the text: "--samples needs a
// whole number from 1 to 8, got '9'" ("of at least lo" without an upper bound).
int parse_int(const std::string& option, const std::string& text, int lo, int hi = std::numeric_limits<int>::max());
double parse_number(const std::string& option, const std::string& text, double lo,
                    double hi = std::numeric_limits<double>::infinity());

// Parses argv[first..]; an option in neither `allowed` (takes a value) nor
// `allowed_flags` (takes none) is a UsageError. `--list-options` anywhere
// throws OptionList instead, which run_command prints (the accepted options,
// one per line) and exits 0.
struct OptionList {
  std::set<std::string> values, flags;
};
Options parse(int argc, char** argv, int first, const std::set<std::string>& allowed,
              const std::set<std::string>& allowed_flags = {});

// The source and target sets named by --source and --target, and which
// source expression pairs with which target shape (--pairs, else by name).
struct CharacterPair {
  std::string source_path, target_path;
  BlendshapeSet source, target;
  std::vector<NamePair> names;
};
CharacterPair read_character_pair(const Options& o);

// "a,b,c" -> {"a", "b", "c"} (empty items dropped).
std::vector<std::string> split_list(const std::string& s);

// One subcommand: `run` takes the whole argv (argv[1] is its name) and returns
// the exit code.
struct Command {
  const char* name;
  int (*run)(int argc, char** argv);
};

// What `keysmith <name> --help` prints: the usage's synopsis and description
// of that command (its lines in the command list), then everything after the
// list (inputs, options, exit codes). The whole usage when `name` is not in it.
std::string command_help(const std::string& usage, const std::string& name);

// main() of a program made of subcommands: runs the one named by argv[1],
// prints `usage` for --help (stdout) or no command (stderr), the command's
// part of it for `<command> --help` or `-h` (command_help), and turns every
// error into one `error:` line on stderr and its exit code (exit_code.h).
int run_command(int argc, char** argv, const std::vector<Command>& commands, const char* usage);

// Subcommands: each takes the whole argv (argv[1] is its name) and returns the
// exit code; errors are thrown and mapped to exit codes by main.
int cmd_inspect(int argc, char** argv);
int cmd_transfer(int argc, char** argv);
int cmd_retarget(int argc, char** argv);
int cmd_evaluate(int argc, char** argv);
int cmd_markers(int argc, char** argv);
int cmd_regions(int argc, char** argv);
int cmd_suggest(int argc, char** argv);
int cmd_merge(int argc, char** argv);
int cmd_batch(int argc, char** argv);
// In keysmith-render (tools/keysmith_render.cpp), which `keysmith render|diff|sheet` runs.
int cmd_render(int argc, char** argv);
int cmd_diff(int argc, char** argv);
int cmd_sheet(int argc, char** argv);

}  // namespace keysmith::cli
