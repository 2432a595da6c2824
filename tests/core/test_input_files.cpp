// What keysmith reads and writes beside its outputs: only regular files as
// input (host/core/input_file.h), and the temporaries of killed runs removed
// (host/core/atomic_file.h).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "host/core/atomic_file.h"
#include "host/core/input_file.h"
#include "tests/support/test_support.h"

namespace {

using keysmith::testing::TempDir;
namespace fs = std::filesystem;

void touch(const std::string& path) { std::ofstream(path) << "x"; }

// The pid of a process that has exited and been reaped.
pid_t dead_pid() {
  const pid_t pid = ::fork();
  if (pid == 0) ::_exit(0);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return pid;
}

TEST(InputFile, ReadsARegularFileWhole) {
  TempDir dir;
  std::ofstream(dir.file("a.txt")) << "one\ntwo\n";
  EXPECT_EQ(keysmith::read_regular_file(dir.file("a.txt")), "one\ntwo\n");
}

TEST(InputFile, RefusesAFolderAFifoAndADeviceWithoutBlocking) {
  TempDir dir;
  fs::create_directory(dir.file("folder.txt"));
  ASSERT_EQ(::mkfifo(dir.file("fifo.txt").c_str(), 0600), 0);
  const auto what = [](const std::string& path) {
    return keysmith::testing::error_of([&] { keysmith::read_regular_file(path); });
  };
  EXPECT_EQ(what(dir.file("folder.txt")), dir.file("folder.txt") + ": cannot open file: it is a folder");
  // Opening a FIFO for reading would wait for a writer forever.
  EXPECT_EQ(what(dir.file("fifo.txt")),
            dir.file("fifo.txt") + ": cannot open file: it is not a regular file (a FIFO, device or socket)");
  EXPECT_EQ(what("/dev/zero"), "/dev/zero: cannot open file: it is not a regular file (a FIFO, device or socket)");
  EXPECT_EQ(what(dir.file("missing.txt")), dir.file("missing.txt") + ": cannot open file: No such file or directory");
}

TEST(AtomicFile, StaleTemporariesOfDeadProcessesGoOthersStay) {
  TempDir dir;
  const std::string dead = std::to_string(dead_pid()), mine = std::to_string(::getpid());
  const std::string out = dir.file("out.glb");
  touch(out + ".tmp-" + dead);                       // a killed GLB write
  touch(out + ".tmp-" + dead + ".json");             // its JSON
  fs::create_directory(out + ".tmp-" + dead + "x");  // a staging folder
  touch(dir.file(".out.tmp-" + dead + ".png"));      // an image's hidden temporary
  touch(out + ".tmp-" + mine);                       // this process's own
  touch(dir.file("other.glb.tmp-" + dead));          // another output's
  touch(out + ".tmp-notapid");                       // not a temporary's name
  keysmith::remove_stale_temporaries(out);
  EXPECT_FALSE(fs::exists(out + ".tmp-" + dead));
  EXPECT_FALSE(fs::exists(out + ".tmp-" + dead + ".json"));
  EXPECT_FALSE(fs::exists(out + ".tmp-" + dead + "x"));
  EXPECT_FALSE(fs::exists(dir.file(".out.tmp-" + dead + ".png")));
  EXPECT_TRUE(fs::exists(out + ".tmp-" + mine));
  EXPECT_TRUE(fs::exists(dir.file("other.glb.tmp-" + dead)));
  EXPECT_TRUE(fs::exists(out + ".tmp-notapid"));
}

}  // namespace
