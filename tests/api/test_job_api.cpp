// File jobs through the library (include/keysmith/job.h) and the one option
// table they are made from (host/api/job_options.h): the command's bytes,
// help, fingerprint and defaults all come from it.
#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>

#include "host/api/job_options.h"
#include "keysmith/job.h"
#include "tests/support/cli_runner.h"
#include "tools/commands.h"

namespace {

namespace fs = std::filesystem;
using keysmith::JobObserver;
using keysmith::testing::run_keysmith;
using keysmith::testing::slurp;

const std::string kExample = std::string(KEYSMITH_SOURCE_DIR) + "/examples/ict_face";

struct Collect : JobObserver {
  void started(const std::string& l, size_t t, size_t r) override { label = l, total = t, resumed = r; }
  void advanced(size_t d, size_t f) override { done += d, failed += f; }
  void finished() override { ++finish_calls; }
  void line(Line kind, const std::string& text) override {
    if (kind == Line::summary) summaries.push_back(text);
  }
  std::string label;
  size_t total = 0, resumed = 0, done = 0, failed = 0;
  int finish_calls = 0;
  std::vector<std::string> summaries;
};

struct JobApi : ::testing::Test {
  void SetUp() override {
    scratch = fs::temp_directory_path() / ("keysmith_job_api_" + std::to_string(::getpid()));
    fs::create_directories(scratch);
  }
  void TearDown() override { fs::remove_all(scratch); }
  keysmith::JobRequest request(const std::string& out) const {
    keysmith::JobRequest r;
    r.source = kExample + "/source.glb";
    r.target = kExample + "/target.glb";
    r.out = (scratch / out).string();
    return r;
  }
  fs::path scratch;
};

TEST_F(JobApi, TheRunnerWritesTheCommandLinesBytesAndTellsItsObserver) {
  const std::string cli = (scratch / "cli.glb").string();
  ASSERT_EQ(
      run_keysmith("retarget -q --source " + kExample + "/source.glb --target " + kExample + "/target.glb --out " + cli,
                   scratch)
          .code,
      0);
  Collect seen;
  keysmith::JobRunner runner;
  const keysmith::JobSummary s = runner.run(request("api.glb"), &seen);
  EXPECT_EQ(s.exit_code, 0);
  EXPECT_EQ(s.shapes, 20);
  EXPECT_EQ(slurp(cli), slurp((scratch / "api.glb").string()));
  EXPECT_EQ(seen.total, 20u);
  EXPECT_EQ(seen.done, 20u);
  EXPECT_EQ(seen.finish_calls, 1);
  ASSERT_EQ(seen.summaries.size(), 1u);
  EXPECT_EQ(seen.summaries[0].rfind("retarget: 20 shapes written to ", 0), 0u) << seen.summaries[0];
}

TEST_F(JobApi, TheCommandsOptionsAreTheTablesWithTheLibrarysDefaults) {
  for (const std::string command : {"transfer", "retarget"}) {
    const keysmith::cli::CommandSpec& spec = keysmith::cli::command_spec(command);
    const auto table = keysmith::job_options_of(command);
    ASSERT_EQ(spec.options.size(), table.size()) << command;
    for (size_t k = 0; k < table.size(); ++k) EXPECT_EQ(spec.options[k].name, table[k]->name) << command;
  }
  const keysmith::RetargetOptions d;
  auto help_of = [](const std::string& name) {
    for (const keysmith::JobOption& o : keysmith::job_option_table())
      if (o.name == name) return o.help;
    return std::string();
  };
  auto text = [](double x) {
    std::ostringstream s;
    s << x;
    return s.str();
  };
  EXPECT_NE(help_of("pose-space").find("(default " + text(d.pose_space) + ";"), std::string::npos);
  EXPECT_NE(help_of("soft-border").find("(default " + text(d.soft_border) + ";"), std::string::npos);
  EXPECT_NE(help_of("keep-rest").find("(default " + text(d.keep_rest) + ";"), std::string::npos);
  EXPECT_NE(help_of("region-count").find("(default " + std::to_string(d.region_count) + ";"), std::string::npos);
  EXPECT_NE(help_of("batch").find("(default " + std::to_string(d.batch) + ","), std::string::npos);
}

// Every option that changes the result changes the fingerprint; the others
// (where the output goes, how the job runs) do not; a value spelt two ways
// is one value.
TEST_F(JobApi, TheFingerprintFollowsTheTablesResultOptionsOnly) {
  const std::string file = kExample + "/README.md";
  const std::map<std::string, std::string> base = {
      {"source", kExample + "/source.glb"}, {"target", kExample + "/target.glb"}, {"out", "a.glb"}};
  const auto id = [](const std::map<std::string, std::string>& given) {
    return keysmith::job_fingerprint(keysmith::plan_job("retarget", given), "cpu", true).id();
  };
  const std::string plain = id(base);
  // A value for each option other than its default.
  const std::map<std::string, std::string> other = {{"source", kExample + "/target.glb"},
                                                    {"target", kExample + "/source.glb"},
                                                    {"out", "b.glb"},
                                                    {"examples", "jawOpen"},
                                                    {"correction", "mapping"},
                                                    {"regions", "auto"},
                                                    {"region-count", "3"},
                                                    {"soft-border", "0.1"},
                                                    {"pose-space", "0.2"},
                                                    {"weights", "clamped"},
                                                    {"mirror", "off"},
                                                    {"no-mirror", ""},
                                                    {"pairs", file},
                                                    {"markers", file},
                                                    {"correspondence", "c.txt"},
                                                    {"keep-rest", "0.2"},
                                                    {"only", "jawOpen"},
                                                    {"source-mesh", "Face"},
                                                    {"target-mesh", "Face"},
                                                    {"backend", "reference"},
                                                    {"device", "0"},
                                                    {"report", "r.json"},
                                                    {"batch", "7"},
                                                    {"threads", "1"},
                                                    {"no-normals", ""},
                                                    {"shard", "1/2"},
                                                    {"resume", ""},
                                                    {"verbose", ""},
                                                    {"quiet", ""}};
  for (const keysmith::JobOption* option : keysmith::job_options_of("retarget")) {
    ASSERT_TRUE(other.count(option->name)) << "no test value for --" << option->name;
    auto given = base;
    given[option->name] = other.at(option->name);
    if (option->name == "correspondence") given["markers"] = file;
    const bool changes = id(given) != plain;
    const bool result = option->role == keysmith::OptionRole::result || option->role == keysmith::OptionRole::part;
    if (option->name == "correspondence")
      EXPECT_EQ(id(given),
                id({{"source", base.at("source")}, {"target", base.at("target")}, {"out", "a.glb"}, {"markers", file}}))
          << "--correspondence (a cache) must not change the fingerprint";
    else
      EXPECT_EQ(changes, result) << "--" << option->name;
  }
  auto spelt = base;
  spelt["pose-space"] = "0.50";
  EXPECT_EQ(id(spelt), plain);
  auto implied = base;
  implied["region-count"] = "18";  // a count alone asks for automatic regions
  auto explicit_auto = base;
  explicit_auto["regions"] = "auto";
  EXPECT_EQ(id(implied), id(explicit_auto));
  EXPECT_EQ(keysmith::plan_job("retarget", implied).options.regions, "auto");
}

TEST_F(JobApi, ARequestBuiltInCodeIsCheckedAsTheCommandLineIs) {
  keysmith::JobRunner runner;
  keysmith::JobRequest r = request("x.glb");
  r.options.pose_space = 2;
  try {
    runner.run(r);
    FAIL();
  } catch (const keysmith::UsageError& e) {
    EXPECT_EQ(std::string(e.what()), "--pose-space needs a finite number from 0 to 1, got '2'");
  }
  r = request("x.ply");
  EXPECT_THROW(runner.run(r), keysmith::UsageError);
  r = request("x.glb");
  r.source = (scratch / "missing.glb").string();
  EXPECT_THROW(runner.run(r), keysmith::InputError);
  EXPECT_FALSE(fs::exists(scratch / "x.glb"));
}

}  // namespace
