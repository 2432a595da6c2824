// The public C++ API (include/keysmith/): what a program linking
// keysmith::keysmith gets is the command line's result, a model serves many
// batches, and errors are typed with the command's exit codes.
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>

#include "keysmith/keysmith.h"
#include "tests/support/cli_runner.h"
#include "tools/exit_code.h"

namespace {

namespace fs = std::filesystem;
using keysmith::testing::run_keysmith;
using keysmith::testing::slurp;

const std::string kExample = std::string(KEYSMITH_SOURCE_DIR) + "/examples/ict_face";

struct PublicApi : ::testing::Test {
  void SetUp() override {
    scratch = fs::temp_directory_path() / ("keysmith_api_" + std::to_string(::getpid()));
    fs::create_directories(scratch);
  }
  void TearDown() override { fs::remove_all(scratch); }
  fs::path scratch;
  const keysmith::Blendshapes source = keysmith::Blendshapes::load(kExample + "/source.glb");
  const keysmith::Blendshapes target = keysmith::Blendshapes::load(kExample + "/target.glb");
};

TEST_F(PublicApi, RetargetSavesTheCommandLinesBytes) {
  const std::string cli = (scratch / "cli.glb").string(), api = (scratch / "api.glb").string();
  ASSERT_EQ(run_keysmith("retarget -q --source " + kExample + "/source.glb --target " + kExample +
                             "/target.glb --out " + cli,
                         scratch)
                .code,
            0);
  const keysmith::Result result = keysmith::retarget(source, target);
  result.shapes.save(api);
  EXPECT_EQ(result.failed_count(), 0);
  EXPECT_EQ(slurp(cli), slurp(api));
}

TEST_F(PublicApi, AModelAppliedToPartsEqualsOneRetarget) {
  const keysmith::Result whole = keysmith::retarget(source, target);
  const keysmith::RetargetModel model(source, target);
  keysmith::TransferOptions first, second;
  const int half = source.shape_count() / 2;
  for (int k = 0; k < source.shape_count(); ++k) (k < half ? first : second).only.push_back(source.names()[k]);
  const keysmith::Result a = model.apply(source, first), b = model.apply(source, second);
  ASSERT_EQ(a.shapes.shape_count() + b.shapes.shape_count(), whole.shapes.shape_count());
  for (int k = 0; k < whole.shapes.shape_count(); ++k) {
    const keysmith::Result& part = k < half ? a : b;
    const int j = k < half ? k : k - half;
    EXPECT_EQ(part.shapes.names()[j], whole.shapes.names()[k]);
    EXPECT_EQ(part.shapes.deltas().row(j), whole.shapes.deltas().row(k)) << whole.shapes.names()[k];
  }
  // The artist's examples come back exactly.
  for (int t = 0; t < target.shape_count(); ++t) {
    const int k = whole.shapes.find(target.names()[t]);
    ASSERT_GE(k, 0) << target.names()[t];
    EXPECT_EQ(whole.shapes.shape(k), target.shape(t)) << target.names()[t];
  }
}

TEST_F(PublicApi, ProgressCountsEveryShapeAndCancelStopsTheCall) {
  keysmith::RetargetOptions options;
  options.batch = 4;
  std::vector<size_t> done;
  options.progress = [&](const keysmith::Progress& p) {
    done.push_back(p.done);
    EXPECT_EQ(p.total, static_cast<size_t>(source.shape_count()));
  };
  keysmith::retarget(source, target, options);
  ASSERT_FALSE(done.empty());
  EXPECT_EQ(done.back(), static_cast<size_t>(source.shape_count()));
  EXPECT_TRUE(std::is_sorted(done.begin(), done.end()));

  std::atomic<int> batches{0};
  options.progress = nullptr;
  options.cancelled = [&] { return ++batches >= 2; };
  try {
    keysmith::retarget(source, target, options);
    FAIL() << "not cancelled";
  } catch (const keysmith::Cancelled& e) {
    EXPECT_EQ(e.exit_code(), 130);
  }
  EXPECT_EQ(batches.load(), 2);
}

TEST_F(PublicApi, ErrorsAreTypedWithTheCommandsExitCodes) {
  using keysmith::cli::ExitCode;
  try {
    keysmith::Blendshapes::load((scratch / "missing.glb").string());
    FAIL();
  } catch (const keysmith::InputError& e) {
    EXPECT_EQ(e.exit_code(), static_cast<int>(ExitCode::bad_input));
    EXPECT_NE(std::string(e.what()).find("missing.glb"), std::string::npos) << e.what();
  }
  keysmith::RetargetOptions options;
  options.pose_space = 1.5;
  try {
    keysmith::retarget(source, target, options);
    FAIL();
  } catch (const keysmith::UsageError& e) {
    EXPECT_EQ(e.exit_code(), static_cast<int>(ExitCode::usage));
    EXPECT_EQ(std::string(e.what()), "pose_space needs a number from 0 to 1, got 1.5");
  }
  options = {};
  options.mirror = "sideways";
  EXPECT_THROW(keysmith::retarget(source, target, options), keysmith::UsageError);
  options = {};
  options.batch = 0;
  EXPECT_THROW(keysmith::retarget(source, target, options), keysmith::UsageError);
  EXPECT_EQ(keysmith::NumericalError("x").exit_code(), static_cast<int>(ExitCode::numerical));
  EXPECT_EQ(keysmith::DeviceError("x").exit_code(), static_cast<int>(ExitCode::device));
  // A set from memory is checked as a file is.
  keysmith::Blendshapes::Triangles bad = source.triangles();
  bad(0, 0) = source.vertex_count();
  EXPECT_THROW(keysmith::Blendshapes(source.vertices(), bad), keysmith::InputError);
}

TEST_F(PublicApi, BorrowedDeltasAreReadInPlace) {
  auto deltas = std::make_shared<keysmith::Blendshapes::Deltas>(source.deltas());
  const keysmith::Blendshapes borrowed =
      keysmith::Blendshapes::borrow(source.vertices(), source.triangles(), source.names(), deltas->data(), deltas);
  EXPECT_EQ(borrowed.deltas().data(), deltas->data());
  EXPECT_EQ(keysmith::transfer(borrowed, target).shapes.deltas(), keysmith::transfer(source, target).shapes.deltas());
}

}  // namespace
