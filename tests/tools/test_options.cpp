// The option table (tools/commands.h) and the parser made from it on CLI11
// (tools/cli.h): every spelling users type, every mistake in the wording the
// README documents, and help that lists exactly the table.
#include <gtest/gtest.h>

#include <set>
#include <string>
#include <vector>

#include "tools/cli.h"
#include "tools/commands.h"

namespace {

using keysmith::cli::command_help;
using keysmith::cli::command_spec;
using keysmith::cli::command_specs;
using keysmith::cli::CommandSpec;
using keysmith::cli::OptionList;
using keysmith::cli::Options;
using keysmith::cli::OptionSpec;
using keysmith::cli::UsageError;

// Parses `args` as `keysmith COMMAND args...`.
Options parse_line(const std::string& command, std::vector<std::string> args) {
  args.insert(args.begin(), {"keysmith", command});
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  return keysmith::cli::parse(static_cast<int>(argv.size()), argv.data(), 2, command_spec(command));
}

// The UsageError's message for `args`, or "" when they parse.
std::string error_of(const std::string& command, const std::vector<std::string>& args) {
  try {
    parse_line(command, args);
  } catch (const UsageError& e) {
    return e.what();
  }
  return "";
}

TEST(OptionTable, EveryOptionIsNamedOnceAndExplained) {
  std::set<std::string> commands;
  for (const CommandSpec& c : command_specs()) {
    EXPECT_TRUE(commands.insert(c.name).second) << c.name;
    EXPECT_FALSE(c.synopsis.empty()) << c.name;
    EXPECT_FALSE(c.summary.empty()) << c.name;
    std::set<std::string> names;
    std::set<char> shorts;
    for (const OptionSpec& o : c.options) {
      EXPECT_TRUE(names.insert(o.name).second) << c.name << " --" << o.name << " twice";
      EXPECT_FALSE(o.help.empty()) << c.name << " --" << o.name;
      ASSERT_FALSE(o.name.empty()) << c.name;
      EXPECT_EQ(o.name.find_first_of(" ="), std::string::npos) << c.name << " --" << o.name;
      EXPECT_NE(o.name.front(), '-') << c.name << " --" << o.name;
      if (o.short_name) EXPECT_TRUE(shorts.insert(o.short_name).second) << c.name << " -" << o.short_name;
    }
  }
  EXPECT_EQ(&command_spec("retarget"), &command_specs()[2]);
  EXPECT_THROW(command_spec("no-such-command"), std::logic_error);
}

TEST(OptionParsing, ValuesFlagsAndPositionalsInEverySpelling) {
  const Options o = parse_line("retarget", {"--source", "a.glb", "--target=b.glb", "-qv", "--no-mirror", "--out",
                                            "-odd.glb", "--soft-border", "-0"});
  EXPECT_EQ(o.get("source"), "a.glb");
  EXPECT_EQ(o.get("target"), "b.glb");
  EXPECT_EQ(o.get("out"), "-odd.glb");  // a value may start with a dash
  EXPECT_EQ(o.get("soft-border"), "-0");
  EXPECT_TRUE(o.has("quiet"));
  EXPECT_TRUE(o.has("verbose"));
  EXPECT_TRUE(o.has("no-mirror"));
  EXPECT_FALSE(o.has("resume"));
  EXPECT_FALSE(o.get("pairs"));
  EXPECT_TRUE(o.positional.empty());

  const Options m = parse_line("merge", {"a.glb", "--out", "m.glb", "b.glb", "--", "-c.glb"});
  EXPECT_EQ(m.get("out"), "m.glb");
  EXPECT_EQ(m.positional, (std::vector<std::string>{"a.glb", "b.glb", "-c.glb"}));
}

TEST(OptionParsing, MistakesAreNamedAsTheReadmeSays) {
  EXPECT_EQ(error_of("retarget", {"--sofft-border", "1"}),
            "unknown option --sofft-border (did you mean --soft-border?)");
  EXPECT_EQ(error_of("transfer", {"--quite"}), "unknown option --quite (did you mean --quiet?)");
  EXPECT_EQ(error_of("transfer", {"--soft-border", "1"}), "unknown option --soft-border");  // retarget's only
  EXPECT_EQ(error_of("transfer", {"-x"}), "unknown option -x");
  EXPECT_EQ(error_of("transfer", {"--source"}), "--source needs a value");
  EXPECT_EQ(error_of("transfer", {"--source="}), "--source needs a value");
  EXPECT_EQ(error_of("transfer", {"--out", "a", "--out=b"}), "--out given twice");
  EXPECT_EQ(error_of("transfer", {"--quiet", "-q"}), "--quiet given twice");
  EXPECT_EQ(error_of("transfer", {"--quiet=1"}), "--quiet takes no value");
  EXPECT_EQ(error_of("inspect", {"--out", "x"}), "unknown option --out");
}

TEST(OptionParsing, ListOptionsComesFromTheTable) {
  try {
    parse_line("sheet", {"--out", "x.png", "--list-options"});
    FAIL() << "--list-options did not throw";
  } catch (const OptionList& list) {
    EXPECT_EQ(list.command, &command_spec("sheet"));
  }
}

// The help is CLI11's, made from the table: the usage line first, then every
// option with its placeholder, and the exit codes.
TEST(OptionHelp, ListsEveryOptionOfTheTableWithItsPlaceholder) {
  for (const CommandSpec& c : command_specs()) {
    const std::string help = command_help(c);
    EXPECT_EQ(help.rfind("usage: keysmith " + c.name + " " + c.synopsis + "\n", 0), 0u) << help;
    for (const OptionSpec& o : c.options) {
      const std::string shown = "--" + o.name + (o.value.empty() ? "" : " " + o.value);
      EXPECT_NE(help.find(shown), std::string::npos) << c.name << ": " << shown << "\n" << help;
      if (o.short_name) EXPECT_NE(help.find(std::string("-") + o.short_name + ",--" + o.name), std::string::npos);
    }
    EXPECT_NE(help.find("exit codes:"), std::string::npos);
  }
}

}  // namespace
