// Large keyshape sets as dependable batch jobs, through the `keysmith`
// command as a farm runs it: a run killed by a signal and resumed writes the
// bytes an uninterrupted run writes, without redoing the shapes it had
// finished, and keeps failing shapes isolated; shards merged in any order are
// the unsharded output, byte for byte, and merge refuses a missing or foreign
// part; progress lines appear without a terminal, and --quiet prints none.
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <chrono>
#include <functional>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "host/io/blendshape_io.h"
#include "tests/support/batch_scene.h"
#include "tests/support/test_support.h"

namespace ks = keysmith;
namespace fs = std::filesystem;
using ks::testing::run_child;
using ks::testing::slurp;

namespace {

int lines_in(const std::string& path) {
  std::ifstream in(path);
  int n = 0;
  for (std::string line; std::getline(in, line);) ++n;
  return n;
}

nlohmann::json read_json(const std::string& path) { return nlohmann::json::parse(slurp(path)); }

// Starts `keysmith args` and kills it (SIGKILL: no clean-up) once the job's
// journal beside `out` holds `lines` finished shapes; returns the child's
// exit (-SIGKILL when it was killed, not finished).
int kill_after(const std::string& args, const std::string& out, int lines) {
  const pid_t pid = ks::testing::start_keysmith(args);
  const std::string journal = out + ".partial/journal";
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (lines_in(journal) < lines && std::chrono::steady_clock::now() < give_up)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  kill(pid, SIGKILL);
  return ks::testing::wait_keysmith(pid).code;
}

class BatchJobs : public ::testing::Test {
 protected:
  std::string job(const std::string& command, const std::string& out) const {
    return command + " --source " + dir_.file("source.glb") + " --target " + dir_.file("target.glb") +
           " --backend cpu --out " + out;
  }
  ks::testing::TempDir dir_;
};

}  // namespace

TEST_F(BatchJobs, KilledRunResumesToTheSameBytes) {
  const int shapes = 2000;
  // Two shapes cannot be read: one early (finished before the kill), one late.
  ks::testing::write_batch_scene(dir_.file("source.glb"), dir_.file("target.glb"), shapes, {40, 1900});
  ASSERT_EQ(ks::testing::break_sentinels(dir_.file("source.glb")), 2);
  const std::string whole = dir_.file("whole.glb"), out = dir_.file("out.glb");
  const ks::testing::ChildRun reference = run_child(job("retarget", whole), dir_.file("whole.log"));
  ASSERT_EQ(reference.code, 4) << slurp(dir_.file("whole.log"));  // some shapes failed, the rest written

  // Killed (SIGKILL: no clean-up) once a few batches are in the journal.
  const std::string journal = out + ".partial/journal";
  ASSERT_EQ(kill_after(job("retarget", out) + " --batch 16 --threads 1", out, 200), -SIGKILL)
      << "the run ended before it could be killed";
  EXPECT_FALSE(fs::exists(out)) << "nothing under the output's name until it is complete";
  const int journaled = lines_in(journal);
  ASSERT_GE(journaled, 200);
  ASSERT_LT(journaled, shapes);

  const ks::testing::ChildRun resumed =
      run_child(job("retarget", out) + " --resume --report " + dir_.file("report.json"), dir_.file("resumed.log"));
  const std::string log = slurp(dir_.file("resumed.log"));
  EXPECT_EQ(resumed.code, 4) << log;
  EXPECT_EQ(slurp(out), slurp(whole)) << "the resumed output differs from the uninterrupted one";
  EXPECT_FALSE(fs::exists(out + ".partial")) << "the state folder is removed on success";
  // Both failures are reported, the early one from the journal.
  EXPECT_NE(log.find("error: " + dir_.file("source.glb") + ": shape 'frame_40' failed"), std::string::npos) << log;
  EXPECT_NE(log.find("shape 'frame_1900' failed"), std::string::npos) << log;
  const nlohmann::json report = read_json(dir_.file("report.json"));
  EXPECT_GE(report["resumed"].get<int>(), journaled - 1);  // every complete journal line is taken
  EXPECT_EQ(report["resumed"].get<int>() + report["computed"].get<int>(), shapes);
  EXPECT_EQ(report["shape_count"].get<int>(), shapes);
  EXPECT_EQ(report["failed"].get<int>(), 2);
  EXPECT_EQ(report["shapes"].size(), static_cast<size_t>(shapes));
  EXPECT_EQ(report["shapes"][40]["status"], "failed");
}

TEST_F(BatchJobs, ResumeStartsAfreshWhenAnOptionChanged) {
  ks::testing::write_batch_scene(dir_.file("source.glb"), dir_.file("target.glb"), 1500);
  const std::string out = dir_.file("out.glb");
  ASSERT_EQ(kill_after(job("transfer", out) + " --batch 16 --threads 1", out, 50), -SIGKILL);
  // Retarget is another job than the transfer that was killed.
  const ks::testing::ChildRun other =
      run_child(job("retarget", out) + " --resume --report " + dir_.file("r.json"), dir_.file("other.log"));
  const std::string log = slurp(dir_.file("other.log"));
  EXPECT_EQ(other.code, 0) << log;
  EXPECT_NE(log.find("--resume: starting " + out + " afresh: command changed (transfer before, retarget now)"),
            std::string::npos)
      << log;
  EXPECT_EQ(read_json(dir_.file("r.json"))["resumed"].get<int>(), 0);
}

TEST_F(BatchJobs, MergedShardsAreTheUnshardedOutput) {
  ks::testing::write_batch_scene(dir_.file("source.glb"), dir_.file("target.glb"), 100, {57});
  ASSERT_EQ(ks::testing::break_sentinels(dir_.file("source.glb")), 1);
  const std::string whole = dir_.file("whole.glb");
  ASSERT_EQ(run_child(job("retarget", whole)).code, 4);
  for (int i = 1; i <= 3; ++i) {
    const std::string part = dir_.file("part" + std::to_string(i) + ".glb");
    // Shard 2 holds the shape that fails.
    EXPECT_EQ(run_child(job("retarget", part) + " --shard " + std::to_string(i) + "/3").code, i == 2 ? 4 : 0);
  }
  const std::string merged = dir_.file("merged.glb");
  const ks::testing::ChildRun m = run_child("merge --out " + merged + " " + dir_.file("part3.glb") + " " +
                                                dir_.file("part1.glb") + " " + dir_.file("part2.glb"),
                                            dir_.file("merge.log"));
  ASSERT_EQ(m.code, 0) << slurp(dir_.file("merge.log"));
  EXPECT_EQ(slurp(merged), slurp(whole));

  // A part missing, or one of another run: refused, naming it; nothing written.
  const std::string refused = dir_.file("refused.glb");
  EXPECT_EQ(run_child("merge --out " + refused + " " + dir_.file("part1.glb") + " " + dir_.file("part3.glb"),
                      dir_.file("missing.log"))
                .code,
            2);
  EXPECT_NE(slurp(dir_.file("missing.log")).find("shard 2/3 is missing"), std::string::npos)
      << slurp(dir_.file("missing.log"));
  ASSERT_EQ(run_child(job("transfer", dir_.file("other2.glb")) + " --shard 2/3").code, 4);
  EXPECT_EQ(run_child("merge --out " + refused + " " + dir_.file("part1.glb") + " " + dir_.file("other2.glb") + " " +
                          dir_.file("part3.glb"),
                      dir_.file("foreign.log"))
                .code,
            2);
  EXPECT_NE(slurp(dir_.file("foreign.log")).find(dir_.file("other2.glb") + ": shard 2/3 of another run"),
            std::string::npos)
      << slurp(dir_.file("foreign.log"));
  EXPECT_EQ(run_child("merge --out " + refused + " " + whole, dir_.file("plain.log")).code, 2);
  EXPECT_NE(slurp(dir_.file("plain.log")).find("not a shard"), std::string::npos);
  EXPECT_FALSE(fs::exists(refused));

  // Any single changed bit in a part is refused (its seal), wherever it is:
  // the header, the JSON, the seal itself, the data. Bits spread over the
  // whole file, one at a time.
  const std::string part2 = slurp(dir_.file("part2.glb"));
  const std::string flipped = dir_.file("flipped.glb");
  int refusals = 0, tries = 0;
  for (size_t at = 5; at < part2.size(); at += part2.size() / 41 + 1, ++tries) {
    std::string bytes = part2;
    bytes[at] = static_cast<char>(bytes[at] ^ (1 << (at % 8)));
    std::ofstream(flipped, std::ios::binary | std::ios::trunc) << bytes;
    const ks::testing::ChildRun r = run_child("merge --out " + refused + " " + dir_.file("part1.glb") + " " +
                                                  flipped + " " + dir_.file("part3.glb"),
                                              dir_.file("flip.log"));
    if (r.code == 2 && slurp(dir_.file("flip.log")).find("error: " + flipped) == 0) ++refusals;
    EXPECT_FALSE(fs::exists(refused)) << "a part with byte " << at << " changed was merged";
    fs::remove(refused);
  }
  EXPECT_EQ(refusals, tries);
  // The seal's own digits changed: refused as a changed file.
  std::string reseal = part2;
  const size_t digits = reseal.find("\"keysmith_seal\":\"") + 17;
  reseal[digits] = reseal[digits] == '0' ? '1' : '0';
  std::ofstream(flipped, std::ios::binary | std::ios::trunc) << reseal;
  EXPECT_EQ(run_child("merge --out " + refused + " " + dir_.file("part1.glb") + " " + flipped + " " +
                          dir_.file("part3.glb"),
                      dir_.file("seal.log"))
                .code,
            2);
  EXPECT_NE(slurp(dir_.file("seal.log")).find("changed after keysmith wrote it"), std::string::npos)
      << slurp(dir_.file("seal.log"));

  // --out is a .glb and never one of the parts (a symlink to one neither).
  const std::string parts = " " + dir_.file("part1.glb") + " " + dir_.file("part2.glb") + " " + dir_.file("part3.glb");
  EXPECT_EQ(run_child("merge --out " + dir_.file("merged_objs") + parts).code, 1);
  fs::create_symlink(dir_.file("part2.glb"), dir_.file("alias.glb"));
  EXPECT_EQ(run_child("merge --out " + dir_.file("alias.glb") + parts, dir_.file("alias.log")).code, 2);
  EXPECT_NE(slurp(dir_.file("alias.log")).find("names the part"), std::string::npos) << slurp(dir_.file("alias.log"));
  EXPECT_EQ(slurp(dir_.file("part2.glb")), part2);
}

TEST_F(BatchJobs, ProgressLinesWithoutATerminalAndNoneWhenQuiet) {
  ks::testing::write_batch_scene(dir_.file("source.glb"), dir_.file("target.glb"), 600);
  setenv("KEYSMITH_PROGRESS_SECONDS", "0.05", 1);
  const ks::testing::ChildRun r = run_child(job("retarget", dir_.file("a.glb")) + " --threads 1", dir_.file("a.log"));
  const ks::testing::ChildRun q =
      run_child(job("retarget", dir_.file("b.glb")) + " --threads 1 --quiet", dir_.file("b.log"));
  unsetenv("KEYSMITH_PROGRESS_SECONDS");
  ASSERT_EQ(r.code, 0);
  ASSERT_EQ(q.code, 0);
  const std::string log = slurp(dir_.file("a.log"));
  const std::string label = "retarget " + dir_.file("a.glb") + ": ";
  int lines = 0;
  for (size_t at = log.find(label); at != std::string::npos; at = log.find(label, at + 1)) ++lines;
  EXPECT_GE(lines, 3) << log;  // during the run, and the closing line
  EXPECT_NE(log.find(label + "600/600 shapes done (0 failed)"), std::string::npos) << log;
  EXPECT_EQ(slurp(dir_.file("b.log")), "");
  EXPECT_EQ(slurp(dir_.file("a.glb")), slurp(dir_.file("b.glb")));
}

// A manifest of three jobs onto one target: the target is factored once, and
// every output is the one its job writes alone. Relative paths are the
// manifest's; a job that fails does not stop the others.
TEST_F(BatchJobs, ManifestJobsShareTheTargetAndMatchTheirSingleRuns) {
  ks::testing::write_batch_scene(dir_.file("source.glb"), dir_.file("target.glb"), 60);
  fs::create_directories(dir_.file("out"));
  const std::string manifest = dir_.file("jobs.json");
  std::ofstream(manifest) << R"({"jobs": [
    {"command": "transfer", "source": "source.glb", "target": "target.glb", "out": "out/t.glb", "backend": "cpu"},
    {"command": "retarget", "source": "source.glb", "target": "target.glb", "out": "out/r.glb", "backend": "cpu",
     "batch": 8},
    {"command": "retarget", "source": "source.glb", "target": "target.glb", "out": "out/r2.glb", "backend": "cpu",
     "examples": ["exprA", "exprB"], "no-mirror": true},
    {"command": "transfer", "source": "missing.glb", "target": "target.glb", "out": "out/m.glb"}
  ]})";
  const ks::testing::ChildRun b =
      run_child("batch " + manifest + " --report " + dir_.file("batch.json"), dir_.file("batch.log"));
  const std::string log = slurp(dir_.file("batch.log"));
  EXPECT_EQ(b.code, 4) << log;  // job 4 failed
  EXPECT_NE(log.find("error: job 4 (transfer " + dir_.file("out/m.glb") + "): "), std::string::npos) << log;
  const nlohmann::json report = read_json(dir_.file("batch.json"));
  EXPECT_EQ(report["factorisations"].get<int>(), 1) << report.dump(2);
  ASSERT_EQ(report["jobs"].size(), 4u);
  for (int j = 0; j < 3; ++j) EXPECT_EQ(report["jobs"][j]["status"], "ok") << report.dump(2);
  EXPECT_EQ(report["jobs"][3]["status"], "failed");

  ASSERT_EQ(run_child(job("transfer", dir_.file("t.glb"))).code, 0);
  ASSERT_EQ(run_child(job("retarget", dir_.file("r.glb"))).code, 0);
  ASSERT_EQ(run_child(job("retarget", dir_.file("r2.glb")) + " --examples exprA,exprB --no-mirror").code, 0);
  for (const char* name : {"t.glb", "r.glb", "r2.glb"})
    EXPECT_EQ(slurp(dir_.file(std::string("out/") + name)), slurp(dir_.file(name))) << name;

  // --shard 2/2 of the four jobs: jobs 3 and 4 only.
  fs::remove_all(dir_.file("out"));
  fs::create_directories(dir_.file("out"));
  EXPECT_EQ(run_child("batch " + manifest + " --shard 2/2").code, 4);
  EXPECT_FALSE(fs::exists(dir_.file("out/t.glb")));
  EXPECT_FALSE(fs::exists(dir_.file("out/r.glb")));
  EXPECT_TRUE(fs::exists(dir_.file("out/r2.glb")));
}

// A malformed manifest is refused before any job runs, naming the job and
// the field.
TEST_F(BatchJobs, MalformedManifestIsRefusedBeforeAnyWork) {
  ks::testing::write_batch_scene(dir_.file("source.glb"), dir_.file("target.glb"), 10);
  const auto refused = [&](const std::string& second_job, const std::string& message) {
    std::ofstream(dir_.file("jobs.json")) << R"({"jobs": [
      {"command": "transfer", "source": "source.glb", "target": "target.glb", "out": "first.glb"},
      )" + second_job + "]}";
    const ks::testing::ChildRun r = run_child("batch " + dir_.file("jobs.json"), dir_.file("log"));
    const std::string log = slurp(dir_.file("log"));
    EXPECT_EQ(r.code, 2) << log;
    EXPECT_NE(log.find("error: " + dir_.file("jobs.json") + ": job 2" + message), std::string::npos) << log;
    EXPECT_FALSE(fs::exists(dir_.file("first.glb"))) << "job 1 ran before the manifest was checked";
  };
  const std::string common = R"("source": "source.glb", "target": "target.glb", "out": "second.glb")";
  refused(R"({"command": "retarget", )" + common + R"(, "colour": "red"})", ": \"colour\": not an option of retarget");
  refused(R"({"command": "retarget", )" + common + R"(, "region-count": "many"})",
          ": --region-count needs a whole number");
  refused(R"({"command": "retarget", )" + common + R"(, "examples": [1, 2]})", ": \"examples\": the list must hold");
  refused(R"({"command": "render", )" + common + "}", ": command 'render' is not transfer or retarget");
  refused(R"({"command": "transfer", "source": "source.glb", "target": "target.glb", "out": "first.glb"})",
          ": writes " + dir_.file("first.glb") + ", as job 1 does");
  // Files compared as files, not as spelt: nothing a job writes may be the
  // manifest, an input of any job or another job's output (a symlink too).
  const std::string inputs = R"("command": "transfer", "source": "source.glb", "target": "target.glb", )";
  fs::copy_file(dir_.file("source.glb"), dir_.file("other.glb"));
  refused("{" + inputs + R"("out": "./sub/../source.glb"})", "'s out is job 1's source (the same file)");
  refused("{" + inputs + R"("out": "second.glb", "report": "jobs.json"})", "'s report is the manifest (the same file)");
  refused("{" + inputs + R"("out": "second.glb", "report": "other.glb"}, {"command": "transfer", )" +
              R"("source": "other.glb", "target": "target.glb", "out": "third.glb"})",
          "'s report is job 3's source (the same file)");
  fs::create_symlink(dir_.file("first.glb"), dir_.file("link.glb"));
  refused("{" + inputs + R"("out": "link.glb"})", "'s out is job 1's out (the same file)");
  EXPECT_EQ(slurp(dir_.file("other.glb")), slurp(dir_.file("source.glb")));
}

// A capture sequence in, an OBJ folder out (--out without .glb): one file per
// frame beside Neutral.obj, the same shapes as the GLB holds (exact in the
// OBJ's text, float32 in the GLB), streamed and resumable like a GLB.
TEST_F(BatchJobs, ObjFolderOutputStreamsAndResumes) {
  ks::testing::write_batch_scene(dir_.file("source.glb"), dir_.file("target.glb"), 1200);
  const std::string glb = dir_.file("frames.glb"), folder = dir_.file("frames"), whole = dir_.file("whole");
  ASSERT_EQ(run_child(job("transfer", glb)).code, 0);
  ASSERT_EQ(run_child(job("transfer", whole), dir_.file("whole.log")).code, 0) << slurp(dir_.file("whole.log"));
  const ks::BlendshapeSet from_glb = ks::read_gltf(glb), from_objs = ks::read_obj_folder(whole);
  ASSERT_EQ(from_objs.names, from_glb.names);
  for (size_t k = 0; k < from_glb.shapes.size(); k += 97)
    EXPECT_LT((from_objs.shapes[k] - from_glb.shapes[k]).cwiseAbs().maxCoeff(), 1e-6) << from_glb.names[k];

  ASSERT_EQ(kill_after(job("transfer", folder) + " --batch 16 --threads 1", folder, 100), -SIGKILL)
      << "the run ended before it could be killed";
  EXPECT_FALSE(fs::exists(folder));
  ASSERT_EQ(run_child(job("transfer", folder) + " --resume --report " + dir_.file("r.json")).code, 0);
  EXPECT_GE(read_json(dir_.file("r.json"))["resumed"].get<int>(), 99);
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(whole)) {
    ++files;
    EXPECT_EQ(slurp((fs::path(folder) / e.path().filename()).string()), slurp(e.path().string()))
        << e.path().filename();
  }
  EXPECT_EQ(files, 1202u);  // Neutral.obj, 1200 shapes and keysmith's mark (obj_folder_writer.h)
  EXPECT_EQ(std::distance(fs::directory_iterator(folder), fs::directory_iterator()), 1202);
  EXPECT_FALSE(fs::exists(folder + ".partial"));
}

// On a terminal (a pseudo-terminal from util-linux's `script`): one line
// redrawn in place, with the bar, and the closing line.
TEST_F(BatchJobs, ProgressBarOnATerminal) {
  if (std::system("command -v script > /dev/null 2>&1") != 0) GTEST_SKIP() << "no `script` to make a terminal";
  ks::testing::write_batch_scene(dir_.file("source.glb"), dir_.file("target.glb"), 300);
  const std::string command =
      std::string(KEYSMITH_BINARY) + " " + job("retarget", dir_.file("a.glb")) + " --batch 8 --threads 1 > /dev/null";
  ASSERT_EQ(std::system(("script -qc '" + command + "' " + dir_.file("tty.log") + " > /dev/null").c_str()), 0);
  const std::string tty = slurp(dir_.file("tty.log"));
  const std::string label = "\rretarget " + dir_.file("a.glb") + " [";
  EXPECT_NE(tty.find(label + "------------------------] 0/300 shapes, setting up"), std::string::npos) << tty;
  EXPECT_NE(tty.find("/300 shapes, "), std::string::npos) << tty;
  EXPECT_NE(tty.find(" left\x1b[K"), std::string::npos) << tty;
  EXPECT_NE(tty.find("retarget " + dir_.file("a.glb") + ": 300/300 shapes done (0 failed)"), std::string::npos) << tty;
}

// A batch resumed after one job failed: the jobs it had finished are not run
// again (same inputs and options), the failed one is, and the record of
// finished jobs goes when the whole batch has succeeded.
TEST_F(BatchJobs, ResumedBatchSkipsTheJobsItFinished) {
  ks::testing::write_batch_scene(dir_.file("source.glb"), dir_.file("target.glb"), 30);
  const std::string manifest = dir_.file("jobs.json");
  std::ofstream(manifest) << R"({"jobs": [
    {"command": "transfer", "source": "source.glb", "target": "target.glb", "out": "a.glb", "backend": "cpu"},
    {"command": "transfer", "source": "later.glb", "target": "target.glb", "out": "b.glb", "backend": "cpu"},
    {"command": "retarget", "source": "source.glb", "target": "target.glb", "out": "c.glb", "backend": "cpu"}
  ]})";
  EXPECT_EQ(run_child("batch " + manifest).code, 4);  // later.glb is not there yet
  EXPECT_TRUE(fs::exists(manifest + ".done"));
  fs::copy_file(dir_.file("source.glb"), dir_.file("later.glb"));
  // A finished job's output cut short since: verified, found changed, made again.
  const std::string c_bytes = slurp(dir_.file("c.glb"));
  fs::resize_file(dir_.file("c.glb"), c_bytes.size() / 2);
  const ks::testing::ChildRun r =
      run_child("batch " + manifest + " --resume --report " + dir_.file("r.json"), dir_.file("log"));
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(slurp(dir_.file("log")).find("c.glb changed since the run this one resumes finished it"),
            std::string::npos)
      << slurp(dir_.file("log"));
  EXPECT_EQ(slurp(dir_.file("c.glb")), c_bytes);
  const nlohmann::json report = read_json(dir_.file("r.json"));
  EXPECT_EQ(report["jobs"][0]["status"], "done earlier");
  EXPECT_EQ(report["jobs"][1]["status"], "ok");
  EXPECT_EQ(report["jobs"][2]["status"], "ok");
  EXPECT_EQ(report["factorisations"].get<int>(), 1);
  EXPECT_FALSE(fs::exists(manifest + ".done"));
  EXPECT_EQ(slurp(dir_.file("a.glb")), slurp(dir_.file("b.glb")));
}

// The resume state is verified, not trusted: a symlink in the state folder is
// never written through, a FIFO never read, a journal record that states a
// size beyond the data file or forms that do not match its bytes (a damaged
// accessor count) is computed again, with a note; every case ends in the
// uninterrupted run's bytes.
TEST_F(BatchJobs, HostileOrDamagedStateIsVerifiedNotTrusted) {
  ks::testing::write_batch_scene(dir_.file("source.glb"), dir_.file("target.glb"), 600);
  const std::string whole = dir_.file("whole.glb"), out = dir_.file("out.glb"), state = out + ".partial";
  ASSERT_EQ(run_child(job("transfer", whole)).code, 0);
  ASSERT_EQ(kill_after(job("transfer", out) + " --batch 16 --threads 1", out, 40), -SIGKILL)
      << "the run ended before it could be killed";
  const std::string saved = dir_.file("saved");
  fs::copy(state, saved, fs::copy_options::recursive);
  std::ofstream(dir_.file("precious.txt")) << "an artist's file\n";

  const auto resumed_after = [&](const std::function<void()>& damage, const std::string& note) {
    fs::remove_all(state);
    fs::remove(out);
    fs::copy(saved, state, fs::copy_options::recursive);
    damage();
    const ks::testing::ChildRun r = run_child(job("transfer", out) + " --resume", dir_.file("log"));
    const std::string log = slurp(dir_.file("log"));
    EXPECT_EQ(r.code, 0) << log;
    EXPECT_NE(log.find(note), std::string::npos) << log;
    EXPECT_EQ(slurp(out), slurp(whole)) << note;
    EXPECT_EQ(slurp(dir_.file("precious.txt")), "an artist's file\n");
  };
  const auto edit_first_line = [&](const std::string& from, const std::string& to) {
    std::string journal = slurp(state + "/journal");
    const size_t at = journal.find(from);
    ASSERT_LT(at, journal.find('\n'));
    journal.replace(at, from.size(), to);
    std::ofstream(state + "/journal", std::ios::binary | std::ios::trunc) << journal;
  };
  resumed_after(
      [&] {
        fs::remove(state + "/data");
        fs::create_symlink(dir_.file("precious.txt"), state + "/data");
      },
      "the saved state cannot be trusted (" + state + "/data is not a regular file)");
  resumed_after(
      [&] {
        fs::remove(state + "/journal");
        ASSERT_EQ(mkfifo((state + "/journal").c_str(), 0600), 0);
      },
      "is not a regular file");
  const std::string bytes = R"("bytes":)";
  resumed_after([&] { edit_first_line(bytes, bytes + "8000000000"); }, "do not match their data");
  resumed_after([&] { edit_first_line(R"(\"count\":)", R"(\"count\":1)"); }, "do not match their data");
}

// Two runs of one output at once would interleave their state: the second is
// refused (exit 2, naming the output) while the first writes, and the first
// ends with the uninterrupted run's bytes.
TEST_F(BatchJobs, ASecondRunOfTheSameOutputIsRefusedWhileTheFirstWrites) {
  // Enough shapes, in small batches on one thread, that the first run is
  // still writing (seconds) when the second two start (milliseconds each).
  ks::testing::write_batch_scene(dir_.file("source.glb"), dir_.file("target.glb"), 3000);
  const std::string whole = dir_.file("whole.glb"), out = dir_.file("out.glb");
  ASSERT_EQ(run_child(job("transfer", whole)).code, 0);
  const pid_t first = ks::testing::start_keysmith(job("transfer", out) + " --batch 4 --threads 1");
  const std::string journal = out + ".partial/journal";
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (lines_in(journal) < 8 && std::chrono::steady_clock::now() < give_up)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  for (const char* how : {"", " --resume"}) {
    const ks::testing::ChildRun second = run_child(job("transfer", out) + how, dir_.file("second.log"));
    const std::string log = slurp(dir_.file("second.log"));
    EXPECT_EQ(second.code, 2) << log;
    EXPECT_NE(log.find("error: " + out + ": another keysmith run is writing it"), std::string::npos) << log;
  }
  EXPECT_EQ(ks::testing::wait_keysmith(first).code, 0);
  EXPECT_EQ(slurp(out), slurp(whole));
  EXPECT_FALSE(fs::exists(out + ".partial"));
}

// A batch killed (SIGKILL) in its first job, then resumed and killed again in
// its second, then resumed to the end, writes every output byte for byte as
// an uninterrupted batch does, and leaves no state behind.
TEST_F(BatchJobs, KilledBatchResumesToTheSameBytes) {
  ks::testing::write_batch_scene(dir_.file("source.glb"), dir_.file("target.glb"), 1500);
  const auto manifest = [&](const std::string& name, const std::string& prefix) {
    std::ofstream(dir_.file(name)) << R"({"jobs": [
      {"command": "transfer", "source": "source.glb", "target": "target.glb", "out": ")" + prefix + R"(a.glb",
       "backend": "cpu", "batch": 8, "threads": 1},
      {"command": "retarget", "source": "source.glb", "target": "target.glb", "out": ")" + prefix + R"(b.glb",
       "backend": "cpu", "batch": 8, "threads": 1},
      {"command": "transfer", "source": "source.glb", "target": "target.glb", "out": ")" + prefix + R"(c",
       "backend": "cpu"}]})";
    return dir_.file(name);
  };
  const std::string whole = manifest("whole.json", "whole_"), killed = manifest("killed.json", "");
  ASSERT_EQ(run_child("batch " + whole).code, 0);
  ASSERT_EQ(kill_after("batch " + killed, dir_.file("a.glb"), 300), -SIGKILL) << "ended before the first kill";
  ASSERT_EQ(kill_after("batch " + killed + " --resume", dir_.file("b.glb"), 300), -SIGKILL)
      << "ended before the second kill";
  EXPECT_TRUE(fs::exists(dir_.file("a.glb")));
  EXPECT_FALSE(fs::exists(dir_.file("b.glb")));
  ASSERT_EQ(run_child("batch " + killed + " --resume").code, 0);
  EXPECT_EQ(slurp(dir_.file("a.glb")), slurp(dir_.file("whole_a.glb")));
  EXPECT_EQ(slurp(dir_.file("b.glb")), slurp(dir_.file("whole_b.glb")));
  for (const char* file : {"Neutral.obj", "exprA.obj", "frame_1499.obj"})
    EXPECT_EQ(slurp(dir_.file(std::string("c/") + file)), slurp(dir_.file(std::string("whole_c/") + file))) << file;
  for (const std::string& out : {"a.glb", "b.glb", "c"}) EXPECT_FALSE(fs::exists(dir_.file(out + ".partial"))) << out;
  EXPECT_FALSE(fs::exists(killed + ".done"));
}
