#include "tools/cli.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <new>
#include <sstream>
#include <vector>

#include <CLI/CLI.hpp>

#include "compute/math/parallel_for.h"
#include "host/core/edit_distance.h"
#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "tools/exit_code.h"
#include "tools/progress.h"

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

// " (did you mean --soft-border?)" for the option of `command` nearest to a
// misspelt `name` (at most two edits away, one for short names), else "".
std::string did_you_mean(const std::string& name, const CommandSpec& command) {
  std::string best;
  size_t best_distance = suggestion_distance(name) + 1;
  for (const OptionSpec& candidate : command.options)
    if (const size_t d = edit_distance(name, candidate.name); d < best_distance)
      best_distance = d, best = candidate.name;
  return best.empty() ? "" : " (did you mean --" + best + "?)";
}

// "-q,--quiet" / "--out": the names CLI11 knows an option by.
std::string cli11_names(const OptionSpec& option) {
  std::string names;
  if (option.short_name) names = std::string("-") + option.short_name + ",";
  return names + "--" + option.name;
}

// What CLI11 fills in while it parses one command line.
struct Parsed {
  std::map<std::string, std::vector<std::string>> values;
  std::vector<std::string> positional;
};

// `command`'s table as options of a CLI11 app, parsing into `parsed`. Values
// are collected as lists so that an option given twice is ours to report;
// flags refuse "--quiet=1" (CLI11 would read it as true).
void add_options(CLI::App& app, const CommandSpec& command, Parsed& parsed) {
  for (const OptionSpec& option : command.options) {
    CLI::Option* o = nullptr;
    if (option.value.empty()) {
      o = app.add_flag(cli11_names(option), option.help)->disable_flag_override();
    } else {
      o = app.add_option(cli11_names(option), parsed.values[option.name], option.help)
              ->expected(1)
              ->allow_extra_args(false)  // one value per occurrence, then positionals again
              ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll)
              ->option_text(option.value);
    }
    o->group("options");
  }
  // Hidden (no group): the positional arguments, which each command checks.
  app.add_option("arguments", parsed.positional)->group("");
}

// "--out" from CLI11's "--out: 1 required OUT.glb missing", or "" when the
// message does not start with an option name.
std::string option_in(const std::string& message) {
  const size_t colon = message.find(':');
  if (message.rfind("--", 0) != 0 || colon == std::string::npos) return "";
  return message.substr(0, colon);
}

}  // namespace

Options parse(int argc, char** argv, int first, const CommandSpec& command) {
  for (int i = first; i < argc; ++i)
    if (std::string(argv[i]) == "--list-options") throw OptionList{&command};
  CLI::App app;
  app.set_help_flag();  // --help is answered before a command parses (run_command)
  app.allow_extras();   // unknown options come back to us, for "did you mean"
  Parsed parsed;
  add_options(app, command, parsed);
  std::vector<std::string> args;
  for (int i = argc - 1; i >= first; --i) args.emplace_back(argv[i]);  // CLI11 takes them last first
  try {
    app.parse(args);
  } catch (const CLI::ArgumentMismatch& e) {
    const std::string message = e.what();
    if (message.find("disallowed flag override") != std::string::npos)
      throw UsageError("--" + message.substr(0, message.find(' ')) + " takes no value");
    if (message.find(" missing") != std::string::npos && !option_in(message).empty())
      throw UsageError(option_in(message) + " needs a value");
    throw UsageError(message);
  } catch (const CLI::ParseError& e) {
    throw UsageError(e.what());
  }
  for (const std::string& extra : app.remaining()) {
    if (extra == "--") continue;  // the end of the options
    if (extra.size() > 1 && extra[0] == '-') {
      const std::string name = extra.substr(0, extra.find('='));
      const size_t start = name.find_first_not_of('-');
      throw UsageError("unknown option " + name +
                       did_you_mean(start == std::string::npos ? "" : name.substr(start), command));
    }
    parsed.positional.push_back(extra);
  }
  Options o;
  o.positional = std::move(parsed.positional);
  for (const OptionSpec& option : command.options) {
    if (option.value.empty()) {
      const size_t given = app.count("--" + option.name);
      if (given > 1) throw UsageError("--" + option.name + " given twice");
      if (given == 1) o.flags.insert(option.name);
      continue;
    }
    const std::vector<std::string>& values = parsed.values[option.name];
    if (values.size() > 1) throw UsageError("--" + option.name + " given twice");
    if (values.size() == 1) o.values[option.name] = values.front();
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

namespace {

// CLI11's help layout under keysmith's usage line, summary, notes and exit
// codes.
class HelpFormatter : public CLI::Formatter {
 public:
  explicit HelpFormatter(const CommandSpec& command) : command_(command) { column_width(30); }

  std::string make_help(const CLI::App* app, std::string, CLI::AppFormatMode mode) const override {
    const CommandSpec& c = command_;
    std::string help = "usage: " + c.program + (c.name.empty() ? "" : " " + c.name) + " " + c.synopsis + "\n\n";
    help += c.summary + "\n" + make_groups(app, mode);  // ends with a blank line
    if (!c.notes.empty()) help += c.notes + "\n";
    return help + kExitCodesHelp;
  }

 private:
  const CommandSpec& command_;
};

}  // namespace

std::string command_help(const CommandSpec& command) {
  CLI::App app;
  app.set_help_flag("-h,--help", "this help")->group("options");
  Parsed unused;
  add_options(app, command, unused);
  app.formatter(std::make_shared<HelpFormatter>(command));
  return app.help();
}

void check_environment() {
  if (const char* threads = std::getenv("KEYSMITH_THREADS"); threads && *threads && !environment_threads())
    throw UsageError("$KEYSMITH_THREADS needs a whole number from 1 to " + std::to_string(max_threads()) + " (" +
                     std::to_string(kMaxThreadsPerCore) + " per hardware thread), got '" + one_line(threads) + "'");
  if (const char* seconds = std::getenv("KEYSMITH_PROGRESS_SECONDS");
      seconds && *seconds && !environment_progress_seconds()) {
    std::ostringstream message;
    message << "$KEYSMITH_PROGRESS_SECONDS needs a number of seconds from " << kMinProgressSeconds << " to "
            << kMaxProgressSeconds << ", got '" << one_line(seconds) << "'";
    throw UsageError(message.str());
  }
}

int run_command(int argc, char** argv, const std::vector<Command>& commands, const std::string& usage) {
  auto code = [](ExitCode c) { return static_cast<int>(c); };
  if (argc < 2) {
    std::fputs(usage.c_str(), stderr);
    return code(ExitCode::usage);
  }
  const std::string command = argv[1];
  try {
    if (command == "--help" || command == "-h" || command == "help") {
      std::fputs(usage.c_str(), stdout);
      return code(ExitCode::success);
    }
    if (command == "--version") {
      std::printf("%s %s\n", std::filesystem::path(argv[0]).filename().c_str(), KEYSMITH_VERSION);
      return code(ExitCode::success);
    }
    for (const Command& c : commands) {
      if (command != c.name) continue;
      // `keysmith retarget --help`: that command's own help, whatever else is given.
      for (int i = 2; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--help" || a == "-h") {
          std::fputs(command_help(command_spec(command)).c_str(), stdout);
          return code(ExitCode::success);
        }
      }
      check_environment();
      return c.run(argc, argv);
    }
    throw UsageError("unknown command '" + command + "'");
  } catch (const OptionList& list) {
    // Every option the command's parser accepts, as `--name VALUE` or
    // `--name` (flags), one per line: for shell completion and for the test
    // that --help lists them all.
    for (const OptionSpec& option : list.command->options)
      std::printf("--%s%s\n", option.name.c_str(), option.value.empty() ? "" : " VALUE");
    return code(ExitCode::success);
  } catch (...) {
    const bool known =
        std::any_of(commands.begin(), commands.end(), [&](const Command& c) { return command == c.name; });
    return report_current_error(known ? "keysmith " + command : "keysmith");
  }
}

int report_current_error(const std::string& help_command) {
  auto code = [](ExitCode c) { return static_cast<int>(c); };
  try {
    throw;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "error: %s\nrun `%s --help` for usage\n", one_line(e.what()).c_str(), help_command.c_str());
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
  } catch (...) {
    std::fprintf(stderr, "error: an unknown error\n");
    return code(ExitCode::numerical);
  }
}

}  // namespace keysmith::cli
