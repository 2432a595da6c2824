// The `keysmith` command as users' scripts see it: the bundled example runs,
// and bad input gets exit code 2, one `error:` line naming the file, and no
// output file (nothing half-written).
#include <gtest/gtest.h>

#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>

#include "host/io/blendshape_io.h"
#include "tests/io/gltf_builder.h"
#include "tests/support/cli_runner.h"

namespace fs = std::filesystem;

namespace {

const std::string kRoot = KEYSMITH_SOURCE_DIR;
const std::string kExample = kRoot + "/examples/ict_face";

using keysmith::testing::CliRun;
using keysmith::testing::run_binary;
using keysmith::testing::slurp;

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("keysmith_cli_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  CliRun run(const std::string& args) const { return keysmith::testing::run_keysmith(args, dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  // The bytes of the bundled example retargeted on the cpu backend with
  // `options` into `file` (empty, and a failure, when the run fails).
  std::string retarget_example(const std::string& options, const std::string& file) const {
    const CliRun r = run("retarget --source " + kExample + "/source.glb --target " + kExample +
                         "/target.glb --backend cpu " + options + " --out " + path(file));
    EXPECT_EQ(r.code, 0) << r.err;
    return r.code == 0 ? slurp(path(file)) : std::string();
  }
  // Files in the test folder other than the captured output.
  int stray_files() const {
    int n = 0;
    for (const auto& e : fs::directory_iterator(dir_)) {
      const std::string name = e.path().filename().string();
      if (name != "stdout.txt" && name != "stderr.txt" && name.rfind("input", 0) != 0) ++n;
    }
    return n;
  }
  // Expects a bad-input failure: exit 2, one error line naming `file`, no output.
  void expect_bad_input(const CliRun& r, const std::string& file) const {
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find(file), std::string::npos) << r.err;
    EXPECT_EQ(stray_files(), 0);
  }
  std::string job(const std::string& source, const std::string& target) const {
    return "retarget --source " + source + " --target " + target + " --out " + path("out.glb");
  }

  fs::path dir_;
};

void write_obj(const std::string& file, const std::vector<std::string>& vertices) {
  std::ofstream out(file);
  for (const auto& v : vertices) out << "v " << v << "\n";
  out << "f 1 2 3\nf 1 3 4\n";
}

}  // namespace

TEST_F(Cli, BundledExampleRuns) {
  const CliRun r = run("retarget --source " + kExample + "/source.glb --target " + kExample + "/target.glb --out " +
                       path("out.glb") + " --report " + path("report.json") + " --backend cpu");
  ASSERT_EQ(r.code, 0) << r.err;
  const keysmith::BlendshapeSet out = keysmith::read_gltf(path("out.glb"));
  EXPECT_EQ(out.shape_count(), keysmith::read_gltf(kExample + "/source.glb").shape_count());
  EXPECT_TRUE(fs::exists(path("report.json")));
  const CliRun t = run("transfer --source " + kExample + "/source.glb --target " + kExample + "/target.glb --out " +
                       path("transfer.glb") + " --backend cpu");
  EXPECT_EQ(t.code, 0) << t.err;
  const CliRun e = run("evaluate --result " + path("out.glb") + " --baseline " + path("transfer.glb") +
                       " --reference " + kExample + "/reference.glb --training " + kExample + "/target.glb");
  EXPECT_EQ(e.code, 0) << e.err;
  EXPECT_NE(e.out.find("mean over shapes"), std::string::npos);
}

TEST_F(Cli, VersionIsPrintedAndRecordedInTheOutputAndReport) {
  const CliRun v = run("--version");
  EXPECT_EQ(v.code, 0);
  EXPECT_EQ(v.out, std::string("keysmith ") + KEYSMITH_VERSION + "\n");
  const CliRun t = run("transfer --source " + kExample + "/source.glb --target " + kExample + "/target.glb --out " +
                       path("t.glb") + " --report " + path("t.json") + " --backend cpu --quiet");
  ASSERT_EQ(t.code, 0) << t.err;
  std::ifstream glb(path("t.glb"), std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(glb)), std::istreambuf_iterator<char>());
  EXPECT_NE(bytes.find(std::string("\"generator\":\"keysmith ") + KEYSMITH_VERSION + "\""), std::string::npos);
  std::ifstream report(path("t.json"));
  const std::string text((std::istreambuf_iterator<char>(report)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find(std::string("\"keysmith_version\": \"") + KEYSMITH_VERSION + "\""), std::string::npos)
      << text.substr(0, 300);
}

TEST_F(Cli, InspectPrintsCounts) {
  const CliRun r = run("inspect " + kExample + "/target.glb");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("vertices   6706"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("triangles  13120"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("jawOpen"), std::string::npos) << r.out;
}

TEST_F(Cli, MissingFile) { expect_bad_input(run(job(path("nowhere.glb"), kExample + "/target.glb")), "nowhere.glb"); }

TEST_F(Cli, TruncatedGlb) {
  const std::string bytes = slurp(kExample + "/target.glb");
  std::ofstream(path("input_truncated.glb"), std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  expect_bad_input(run(job(kExample + "/source.glb", path("input_truncated.glb"))), "input_truncated.glb");
}

TEST_F(Cli, VertexCountMismatch) {
  fs::create_directories(path("input_obj"));
  write_obj(path("input_obj/Neutral.obj"), {"0 0 0", "1 0 0", "1 1 0", "0 1 0"});
  std::ofstream(path("input_obj/smile.obj")) << "v 0 0 0\nv 1 0 0\nv 1 1 0\n";
  expect_bad_input(run(job(path("input_obj"), path("input_obj"))), "smile");
}

TEST_F(Cli, NaNCoordinate) {
  fs::create_directories(path("input_nan"));
  write_obj(path("input_nan/Neutral.obj"), {"0 0 0", "1 0 0", "1 1 nan", "0 1 0"});
  expect_bad_input(run(job(path("input_nan"), path("input_nan"))), "input_nan");
}

TEST_F(Cli, DuplicateTargetNames) {
  // A minimal .gltf with an external buffer: one quad, two morph targets
  // both called "smile".
  std::ofstream bin(path("input_dup.bin"), std::ios::binary);
  const float positions[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  const uint32_t indices[6] = {0, 1, 2, 0, 2, 3};
  const float delta[12] = {0, 0, 0.1f, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  bin.write(reinterpret_cast<const char*>(positions), sizeof positions);
  bin.write(reinterpret_cast<const char*>(indices), sizeof indices);
  bin.write(reinterpret_cast<const char*>(delta), sizeof delta);
  bin.write(reinterpret_cast<const char*>(delta), sizeof delta);
  bin.close();
  std::ofstream(path("input_dup.gltf")) << R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],
    "nodes":[{"mesh":0}],"buffers":[{"uri":"input_dup.bin","byteLength":168}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":48},{"buffer":0,"byteOffset":48,"byteLength":24},
                   {"buffer":0,"byteOffset":72,"byteLength":48},{"buffer":0,"byteOffset":120,"byteLength":48}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                 {"bufferView":1,"componentType":5125,"count":6,"type":"SCALAR"},
                 {"bufferView":2,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[0,0,0.1]},
                 {"bufferView":3,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[0,0,0.1]}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1,"mode":4,
                              "targets":[{"POSITION":2},{"POSITION":3}]}],
               "weights":[0,0],"extras":{"targetNames":["smile","smile"]}}]})";
  const CliRun r = run(job(kExample + "/source.glb", path("input_dup.gltf")));
  expect_bad_input(r, "input_dup.gltf");
  EXPECT_NE(r.err.find("smile"), std::string::npos) << r.err;
}

TEST_F(Cli, EveryCommandHasHelp) {
  for (const std::string command : {"inspect", "transfer", "retarget", "evaluate", "markers", "regions", "suggest",
                                    "render", "diff", "sheet", "batch", "merge"}) {
    // Given with other options too, and before any of them is checked.
    const CliRun r = run(command + " --out " + path("x.glb") + " --help");
    EXPECT_EQ(r.code, 0) << command << ": " << r.err;
    EXPECT_EQ(r.out.rfind("usage: keysmith " + command + " ", 0), 0u) << r.out;
    EXPECT_NE(r.out.find("exit codes:"), std::string::npos) << r.out;
    // Only its own synopsis: no other command's.
    EXPECT_EQ(r.out.find("\n  " + std::string(command == "sheet" ? "diff" : "sheet") + " "), std::string::npos)
        << r.out;
    EXPECT_EQ(stray_files(), 0);
  }
  const CliRun r = run("retarget -h");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("--examples"), std::string::npos) << r.out;
  const CliRun all = run("--help");
  EXPECT_EQ(all.code, 0);
  EXPECT_NE(all.out.find("  sheet --columns"), std::string::npos) << all.out;
}

// `COMMAND --help` lists every option COMMAND's parser accepts: the list
// comes from the parser's own tables (`--list-options`), not from the help.
TEST_F(Cli, HelpListsEveryOptionTheCommandAccepts) {
  for (const std::string command : {"inspect", "transfer", "retarget", "evaluate", "markers", "regions", "suggest",
                                    "render", "diff", "sheet", "batch", "merge"}) {
    const CliRun list = run(command + " --list-options");
    ASSERT_EQ(list.code, 0) << command << ": " << list.err;
    const std::string help = run(command + " --help").out;
    std::istringstream lines(list.out);
    int options = 0;
    for (std::string line; std::getline(lines, line); ++options) {
      const std::string option = line.substr(0, line.find(' '));
      ASSERT_EQ(option.rfind("--", 0), 0u) << line;
      // As a whole word: --heat is not --heat-max.
      bool found = false;
      for (size_t at = help.find(option); at != std::string::npos && !found; at = help.find(option, at + 1)) {
        const size_t end = at + option.size();
        found = end == help.size() || !(std::isalnum(static_cast<unsigned char>(help[end])) || help[end] == '-');
      }
      EXPECT_TRUE(found) << "keysmith " << command << " --help does not list " << option;
    }
    if (command != "inspect") EXPECT_GT(options, 0) << command;  // inspect takes only its file
  }
}

// `bench` keeps keysmith's conventions: --help lists its options and the exit
// codes, a usage error is exit 1 with a pointer to the help, missing data is
// bad input (exit 2) naming the file.
TEST_F(Cli, BenchHasHelpAndKeysmithsExitCodes) {
  auto bench = [&](const std::string& args) {
    return keysmith::testing::run_binary(KEYSMITH_BENCH_BINARY, args, dir_);
  };
  const CliRun help = bench("--help");
  EXPECT_EQ(help.code, 0) << help.err;
  for (const std::string option : {"--shapes", "--command", "--backend", "--regions", "exit codes"})
    EXPECT_NE(help.out.find(option), std::string::npos) << option << "\n" << help.out;
  const CliRun usage = bench("--regions sideways");
  EXPECT_EQ(usage.code, 1) << usage.err;
  EXPECT_NE(usage.err.find("run `bench --help`"), std::string::npos) << usage.err;
  const CliRun missing = bench("--data " + path("no_such_data"));
  EXPECT_EQ(missing.code, 2) << missing.err;
  EXPECT_NE(missing.err.find(path("no_such_data")), std::string::npos) << missing.err;
}

// keysmith restarts itself once with glibc's huge-page tunable where the
// kernel gives huge pages on request (host/core/huge_pages.h); the report says
// whether it runs with them, $KEYSMITH_HUGE_PAGES=0 turns the restart off, and
// the output does not depend on it.
TEST_F(Cli, HugePagesChangeSpeedNotResults) {
  std::string mode;
  std::getline(std::ifstream("/sys/kernel/mm/transparent_hugepage/enabled"), mode);
  const bool always = mode.find("[always]") != std::string::npos;
#if defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 35))
  const bool on_request = mode.find("[madvise]") != std::string::npos;
#else
  const bool on_request = false;  // glibc without the tunable
#endif
  const std::string transfer = "transfer --source " + kExample + "/source.glb --target " + kExample +
                               "/target.glb --backend cpu --only jawOpen,mouthSmile_L";
  const CliRun with = run(transfer + " --out " + path("with.glb") + " --report " + path("with.json"));
  ASSERT_EQ(with.code, 0) << with.err;
  setenv("KEYSMITH_HUGE_PAGES", "0", 1);
  const CliRun without = run(transfer + " --out " + path("without.glb") + " --report " + path("without.json"));
  unsetenv("KEYSMITH_HUGE_PAGES");
  ASSERT_EQ(without.code, 0) << without.err;
  const std::string with_report = slurp(path("with.json")), without_report = slurp(path("without.json"));
  EXPECT_NE(with_report.find(std::string("\"huge_pages\": ") + (always || on_request ? "true" : "false")),
            std::string::npos)
      << mode << "\n"
      << with_report;
  EXPECT_NE(without_report.find(std::string("\"huge_pages\": ") + (always ? "true" : "false")), std::string::npos)
      << mode << "\n"
      << without_report;
  EXPECT_EQ(slurp(path("with.glb")), slurp(path("without.glb")));
}

TEST_F(Cli, UnknownOptionIsAUsageError) {
  // Exit code 1 is the documented code for a usage error; bad files are 2.
  const CliRun r = run(job(kExample + "/source.glb", kExample + "/target.glb") + " --colour red");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--colour"), std::string::npos) << r.err;
  EXPECT_EQ(stray_files(), 0);
}

TEST_F(Cli, UnwritableOutputLeavesNothing) {
  const CliRun r = run("transfer --source " + kExample + "/source.glb --target " + kExample +
                       "/target.glb --backend cpu --out " + path("no/such/folder/out.glb"));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("out.glb"), std::string::npos) << r.err;
  EXPECT_EQ(stray_files(), 0);
}

TEST_F(Cli, DifferentTopologyNeedsMarkers) {
  fs::create_directories(path("input_quad"));
  write_obj(path("input_quad/Neutral.obj"), {"0 0 0", "1 0 0", "1 1 0", "0 1 0"});
  expect_bad_input(run(job(path("input_quad"), kExample + "/target.glb")), "input_quad");
}

TEST_F(Cli, SuggestRanksTheBundledSource) {
  const CliRun r = run("suggest --source " + kExample + "/source.glb --count 3 --report " + path("suggest.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("retarget --examples "), std::string::npos) << r.out;
  const std::string report = slurp(path("suggest.json"));
  EXPECT_NE(report.find("\"ranking\""), std::string::npos) << report;
  EXPECT_NE(report.find("\"unexplained\""), std::string::npos) << report;
  // Given the examples an artist has, the ranking goes on from them: the
  // retarget line keeps them first, and the report names them with the
  // opposite sides mirroring brings.
  const CliRun next = run("suggest --source " + kExample + "/source.glb --have jawOpen,eyeBlink_L --count 2 --report " +
                          path("next.json"));
  ASSERT_EQ(next.code, 0) << next.err;
  EXPECT_NE(next.out.find("examples to sculpt next"), std::string::npos) << next.out;
  EXPECT_NE(next.out.find("retarget --examples jawOpen,eyeBlink_L,"), std::string::npos) << next.out;
  const std::string next_report = slurp(path("next.json"));
  EXPECT_NE(next_report.find("\"eyeBlink_R\""), std::string::npos) << next_report;
  EXPECT_NE(next_report.find("\"unexplained_by_have\""), std::string::npos) << next_report;
  fs::remove(path("next.json"));
  // With a pairs file, an example the artist has may go by its target name.
  std::ofstream(path("renamed.tsv")) << "jawOpen\tJawDrop\neyeBlink_L\tBlinkL\nmouthSmile_L\tSmileL\n";
  const CliRun renamed =
      run("suggest --source " + kExample + "/source.glb --pairs " + path("renamed.tsv") + " --have JawDrop --count 1");
  ASSERT_EQ(renamed.code, 0) << renamed.err;
  EXPECT_NE(renamed.out.find("the examples you have (jawOpen)"), std::string::npos) << renamed.out;
  EXPECT_NE(renamed.out.find("retarget --examples JawDrop,"), std::string::npos) << renamed.out;
  fs::remove(path("renamed.tsv"));
  const CliRun unknown = run("suggest --source " + kExample + "/source.glb --have jawOpn");
  EXPECT_EQ(unknown.code, 2) << unknown.err;
  EXPECT_NE(unknown.err.find("did you mean 'jawOpen'"), std::string::npos) << unknown.err;
  // A count below one is a usage error, and nothing is written.
  fs::remove(path("suggest.json"));
  const CliRun bad = run("suggest --source " + kExample + "/source.glb --count 0 --report " + path("suggest.json"));
  EXPECT_EQ(bad.code, 1) << bad.err;
  EXPECT_EQ(stray_files(), 0);
}

TEST_F(Cli, MirrorOptionsAreChecked) {
  const std::string retarget = job(kExample + "/source.glb", kExample + "/target.glb") + " --backend cpu";
  const CliRun unknown = run(retarget + " --mirror sideways");
  EXPECT_EQ(unknown.code, 1) << unknown.err;
  EXPECT_NE(unknown.err.find("--mirror"), std::string::npos) << unknown.err;
  const CliRun both = run(retarget + " --mirror own --no-mirror");
  EXPECT_EQ(both.code, 1) << both.err;
  EXPECT_EQ(stray_files(), 0);
  // The bundled target's examples are one-sided (eyeBlink_L, mouthSmile_L):
  // their mirror images become eyeBlink_R's and mouthSmile_R's examples.
  const CliRun r = run(retarget + " --report " + path("report.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("note: mirrored example: 'eyeBlink_R' from 'eyeBlink_L'"), std::string::npos) << r.err;
  EXPECT_NE(slurp(path("report.json")).find("\"mirrored_from\": \"mouthSmile_L\""), std::string::npos);
}

TEST_F(Cli, NumericOptionsNameTheRangeAndTheValue) {
  // One checked parser (cli::parse_int / parse_number) behind every numeric
  // option: exit code 1, and the message names the option, the range and what was given.
  const std::string regions = "regions --target " + kExample + "/target.glb --out " + path("regions.txt");
  const CliRun zero = run(regions + " --count 0");
  EXPECT_EQ(zero.code, 1) << zero.err;
  EXPECT_NE(zero.err.find("--count needs a whole number of at least 1, got '0'"), std::string::npos) << zero.err;
  const CliRun trailing = run(regions + " --count 3x");
  EXPECT_EQ(trailing.code, 1) << trailing.err;
  EXPECT_NE(trailing.err.find("got '3x'"), std::string::npos) << trailing.err;
  const CliRun weight = run(regions + " --position-weight -1");
  EXPECT_EQ(weight.code, 1) << weight.err;
  EXPECT_NE(weight.err.find("--position-weight needs a finite number of at least 0, got '-1'"), std::string::npos)
      << weight.err;
  // A bounded range, in the render commands.
  const std::string render = "render " + kExample + "/target.glb --out " + path("images");
  const CliRun samples = run(render + " --samples 9");
  EXPECT_EQ(samples.code, 1) << samples.err;
  EXPECT_NE(samples.err.find("--samples needs a whole number from 1 to 8, got '9'"), std::string::npos) << samples.err;
  const CliRun size = run(render + " --size 4x64");
  EXPECT_EQ(size.code, 1) << size.err;
  EXPECT_NE(size.err.find("--size needs a whole number from 8 to 8192, got '4'"), std::string::npos) << size.err;
  EXPECT_EQ(stray_files(), 0);
}

// One automatic-region policy: the regions `keysmith regions` writes for a
// target are the ones retarget makes for itself with --regions auto (or a
// --region-count), so retargeting with that file gives the same bytes.
TEST_F(Cli, RegionsCommandWritesTheRegionsRetargetUses) {
  const CliRun regions = run("regions --target " + kExample + "/target.glb --out " + path("regions.txt"));
  ASSERT_EQ(regions.code, 0) << regions.err;
  // The mappings use the regions (the amplitude does not).
  const std::string given = retarget_example("--correction mapping --regions " + path("regions.txt"), "given.glb");
  ASSERT_FALSE(given.empty());
  EXPECT_EQ(retarget_example("--correction mapping --regions auto", "automatic.glb"), given);
  EXPECT_EQ(retarget_example("--correction mapping --region-count 18", "counted.glb"), given);
}

// Without --regions, the mappings blend over one region (JobOptions::
// automatic_regions, EVALUATION.md): the same bytes as --regions one, and not
// those of automatic regions. Without --correction, retarget scales plain
// transfer by the examples' amplitude: the same bytes as --correction
// amplitude, and neither the mappings' nor plain transfer's.
TEST_F(Cli, RetargetUsesOneRegionAndTheAmplitudeByDefault) {
  const std::string mapping = retarget_example("--correction mapping", "mapping.glb");
  ASSERT_FALSE(mapping.empty());
  EXPECT_EQ(retarget_example("--correction mapping --regions one", "one.glb"), mapping);
  EXPECT_NE(retarget_example("--correction mapping --regions auto", "automatic.glb"), mapping);
  const std::string plain = retarget_example("", "default.glb");
  EXPECT_EQ(retarget_example("--correction amplitude", "amplitude.glb"), plain);
  EXPECT_NE(plain, mapping);
  EXPECT_NE(retarget_example("--correction both", "both.glb"), plain);
}

// The target's context comes back in the output: heads scaled to metres and
// lifted onto a body (both, as in one Blender scene: without markers, source
// and target must share a frame) keep the target's node (name and
// transform), mesh name and extras, so Blender shows the result where and as
// large as the target was; the result is the untransformed run's, scaled and
// moved with them. A target with two meshes that both morph is refused,
// listing them, until --target-mesh chooses.
TEST_F(Cli, TargetContextComesBackAndSeveralMeshesAreChosen) {
  namespace kt = keysmith::testing;
  const std::string plain = path("input_plain.glb"), source = path("input_placed_source.glb"),
                    placed = path("input_placed.glb");
  const auto place = [&](const std::string& from, const std::string& to, const std::string& name) {
    fs::copy_file(from, to);
    kt::edit_json(to, [&](nlohmann::json& j) {
      j["nodes"][0] = {{"mesh", 0}, {"name", name}, {"scale", {0.01, 0.01, 0.01}}, {"translation", {0.0, 1.6, 0.0}}};
      j["meshes"][0]["name"] = name + "Mesh";
      j["asset"]["extras"] = {{"units", "metres"}};
    });
  };
  place(kExample + "/source.glb", source, "Actor");
  place(kExample + "/target.glb", placed, "Head");
  const std::string only = " --only jawOpen,mouthSmile_L";
  ASSERT_EQ(
      run("transfer --source " + kExample + "/source.glb --target " + kExample + "/target.glb --out " + plain + only)
          .code,
      0);
  const CliRun r =
      run("transfer --source " + source + " --target " + placed + " --out " + path("input_out.glb") + only);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json out = kt::json_of(path("input_out.glb"));
  EXPECT_EQ(
      out["nodes"][0],
      nlohmann::json({{"mesh", 0}, {"name", "Head"}, {"scale", {0.01, 0.01, 0.01}}, {"translation", {0.0, 1.6, 0.0}}}));
  EXPECT_EQ(out["meshes"][0]["name"], "HeadMesh");
  EXPECT_EQ(out["asset"]["extras"]["units"], "metres");
  // In the mesh's own coordinates the result is the untransformed run's.
  const keysmith::BlendshapeSet a = keysmith::read_gltf(plain), b = keysmith::read_gltf(path("input_out.glb"));
  const double diagonal = keysmith::bounding_box_diagonal(a.neutral.V);
  ASSERT_EQ(a.shapes.size(), b.shapes.size());
  for (size_t k = 0; k < a.shapes.size(); ++k) {
    const Eigen::MatrixXd back = ((b.shapes[k].rowwise() - Eigen::RowVector3d(0.0, 1.6, 0.0)) / 0.01).eval();
    EXPECT_LT((back - a.shapes[k]).cwiseAbs().maxCoeff(), 1e-5 * diagonal) << a.names[k];
  }

  const std::string two = path("input_two.glb");
  fs::copy_file(kExample + "/target.glb", two);
  kt::edit_json(two, [](nlohmann::json& j) {
    j["meshes"] = {j["meshes"][0], j["meshes"][0]};
    j["meshes"][0]["name"] = "Face";
    j["meshes"][1]["name"] = "FaceCopy";
    j["nodes"] = {{{"mesh", 0}}, {{"mesh", 1}}};
    j["scenes"][0]["nodes"] = {0, 1};
  });
  const std::string job = "transfer --source " + kExample + "/source.glb" + only + " --target ";
  const CliRun refused = run(job + two + " --out " + path("input_two_out.glb"));
  expect_bad_input(refused,
                   "input_two.glb: has 2 meshes (Face, FaceCopy): choose one with --source-mesh or --target-mesh");
  const CliRun chosen = run(job + two + " --target-mesh FaceCopy --out " + path("input_two_out.glb"));
  EXPECT_EQ(chosen.code, 0) << chosen.err;
  EXPECT_EQ(kt::json_of(path("input_two_out.glb"))["meshes"][0]["name"], "FaceCopy");
}

// A pairs file is a naming table: an entry for a shape the target does not
// have yet names the output shape; one naming neither a source expression nor
// a target shape is a warning on stderr; and the same file works on keysmith's
// own output as the next target.
TEST_F(Cli, PairsFileNamesOutputsTheTargetLacks) {
  const std::string pairs = path("input_pairs.tsv");
  std::ofstream(pairs) << "jawOpen\tJaw_Open\nmouthSmile_L\tmouthSmile_L\nnoSuchShape\tnowhere\n";
  const std::string job =
      " --source " + kExample + "/source.glb --pairs " + pairs + " --only jawOpen,mouthSmile_L,eyeBlink_L";
  const CliRun r = run("retarget" + job + " --target " + kExample + "/target.glb --out " + path("input_first.glb"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: " + pairs + ": line 3: 'noSuchShape' -> 'nowhere' names neither"), std::string::npos)
      << r.err;
  const keysmith::BlendshapeSet first = keysmith::read_gltf(path("input_first.glb"));
  EXPECT_EQ(first.names, (std::vector<std::string>{"Jaw_Open", "eyeBlink_L", "mouthSmile_L"}));  // source order
  const CliRun again =
      run("transfer" + job + " --target " + path("input_first.glb") + " --out " + path("input_second.glb"));
  ASSERT_EQ(again.code, 0) << again.err;
  EXPECT_EQ(keysmith::read_gltf(path("input_second.glb")).names, first.names);
}

// A misspelt or differently spelt shape name is answered with the nearest
// name there is: the same expression in the file's spelling, or a typo away.
TEST_F(Cli, MisspeltShapeNamesGetASuggestion) {
  const std::string job =
      "retarget --source " + kExample + "/source.glb --target " + kExample + "/target.glb --out " + path("x.glb");
  const CliRun only = run(job + " --only eyeBlinkLeft");
  expect_bad_input(only, "--only names 'eyeBlinkLeft', which is not a source expression (did you mean 'eyeBlink_L'?)");
  const CliRun examples = run(job + " --examples jawOpn");
  expect_bad_input(examples, "(did you mean 'jawOpen'?)");
}

// The environment's settings are parsed like options (a shared machine's
// process table, a log that floods): a thread count beyond 4 per hardware
// thread, a non-number, an infinite or vanishing progress interval are each
// a usage error naming the variable, before anything runs or is written.
TEST_F(Cli, EnvironmentSettingsAreParsedLikeOptions) {
  const std::string transfer = "transfer --source " + kExample + "/source.glb --target " + kExample +
                               "/target.glb --backend cpu --out " + path("out.glb");
  for (const std::string& setting :
       {"KEYSMITH_THREADS=100000", "KEYSMITH_THREADS=2x", "KEYSMITH_THREADS=0", "KEYSMITH_PROGRESS_SECONDS=inf",
        "KEYSMITH_PROGRESS_SECONDS=1e-300", "KEYSMITH_PROGRESS_SECONDS=nan"}) {
    const CliRun r = run_binary("env " + setting + " " KEYSMITH_BINARY, transfer, dir_);
    EXPECT_EQ(r.code, 1) << setting << ": " << r.err;
    const std::string variable = setting.substr(0, setting.find('='));
    EXPECT_EQ(r.err.rfind("error: $" + variable + " needs ", 0), 0u) << r.err;
    EXPECT_EQ(stray_files(), 0) << setting;
  }
  const CliRun threads = run(transfer + " --threads 100000");
  EXPECT_EQ(threads.code, 1) << threads.err;
  EXPECT_NE(threads.err.find("--threads needs a whole number from 1 to "), std::string::npos) << threads.err;
  const CliRun fine =
      run_binary("env KEYSMITH_THREADS=1 KEYSMITH_PROGRESS_SECONDS=0.5 " KEYSMITH_BINARY, transfer, dir_);
  EXPECT_EQ(fine.code, 0) << fine.err;
}

// An OBJ-folder output never destroys what keysmith did not write: a folder
// holding the inputs themselves (or any other file) is refused before any
// work with exit 2, and every file in it stays; an empty folder, and
// keysmith's own earlier output (marked), are replaced.
TEST_F(Cli, ObjFolderOutputNeverReplacesAFolderOfOtherFiles) {
  const fs::path d = dir_ / "inputs";
  fs::create_directories(d);
  fs::copy_file(kExample + "/source.glb", d / "src.glb");
  fs::copy_file(kExample + "/target.glb", d / "tgt.glb");
  const std::string inputs = " --source " + (d / "src.glb").string() + " --target " + (d / "tgt.glb").string();
  const CliRun refused = run("transfer --backend cpu --only jawOpen" + inputs + " --out " + d.string());
  EXPECT_EQ(refused.code, 2) << refused.err;
  EXPECT_NE(refused.err.find("it holds 2 entries that are no keysmith output"), std::string::npos) << refused.err;
  EXPECT_EQ(std::count(refused.err.begin(), refused.err.end(), '\n'), 1) << refused.err;
  EXPECT_TRUE(fs::exists(d / "src.glb") && fs::exists(d / "tgt.glb"));
  EXPECT_EQ(std::distance(fs::directory_iterator(d), fs::directory_iterator()), 2);

  const fs::path empty = dir_ / "empty";
  fs::create_directories(empty);
  EXPECT_EQ(run("transfer --backend cpu --only jawOpen" + inputs + " --out " + empty.string()).code, 0);
  EXPECT_TRUE(fs::exists(empty / "Neutral.obj") && fs::exists(empty / ".keysmith-output"));
  // Its own output again, and an OBJ folder without the mark refused.
  const CliRun again = run("transfer --backend cpu --only jawOpen,eyeBlink_L" + inputs + " --out " + empty.string());
  EXPECT_EQ(again.code, 0) << again.err;
  EXPECT_TRUE(fs::exists(empty / "eyeBlink_L.obj"));
  // A file of someone else's beside keysmith's own is refused too.
  std::ofstream(empty / "notes.txt") << "mine\n";
  const CliRun beside = run("transfer --backend cpu --only jawOpen" + inputs + " --out " + empty.string());
  EXPECT_EQ(beside.code, 2) << beside.err;
  EXPECT_NE(beside.err.find("it holds 'notes.txt', which keysmith did not write"), std::string::npos) << beside.err;
  fs::remove(empty / "notes.txt");
  fs::remove(empty / ".keysmith-output");
  const CliRun unmarked = run("transfer --backend cpu --only jawOpen" + inputs + " --out " + empty.string());
  EXPECT_EQ(unmarked.code, 2) << unmarked.err;
  EXPECT_TRUE(fs::exists(empty / "eyeBlink_L.obj"));
}
