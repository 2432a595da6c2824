// Every command's synopsis, summary and options: the one table that the
// parser (cli::parse, on CLI11), `keysmith COMMAND --help`, `keysmith --help`,
// `COMMAND --list-options` and the batch manifest's keys are all made from.
// A new option is added here, and only here, before a command reads it.
#pragma once

#include <string>
#include <vector>

namespace keysmith::cli {

// `--name VALUE`, or the flag `--name` when `value` is empty.
struct OptionSpec {
  std::string name;        // without the dashes
  std::string value;       // placeholder in the help ("OUT.glb"); "" for a flag
  std::string help;        // what it does and its default; lines split by '\n'
  char short_name = '\0';  // -q for --quiet; '\0': none
};

struct CommandSpec {
  std::string program = "keysmith";  // what the usage line starts with
  std::string name;                  // the subcommand ("" for a program of one command)
  std::string synopsis;              // the usage line after the name
  std::string summary;               // what the command does; lines split by '\n'
  std::vector<OptionSpec> options;   // in the order the help lists them
  std::string notes;                 // after the options (inputs, outputs); may be empty

  // The option of that name, or null.
  const OptionSpec* find(const std::string& option) const;
};

// keysmith's commands, in the order `keysmith --help` lists them (render,
// diff and sheet too: keysmith-render runs them, keysmith prints their help).
const std::vector<CommandSpec>& command_specs();
// The command of that name; std::logic_error for a name not in the table.
const CommandSpec& command_spec(const std::string& name);

// What `keysmith --help` prints: each command's synopsis and summary, the
// inputs, and the exit codes.
std::string program_usage();

// The exit-code paragraph every help text ends with.
extern const char* const kExitCodesHelp;

}  // namespace keysmith::cli
