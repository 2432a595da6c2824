// Region label files: per-triangle, per-vertex by majority, and bad input.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "host/core/errors.h"
#include "host/io/regions.h"

namespace fs = std::filesystem;

namespace {

// Temporary label file, removed when the guard goes out of scope.
class LabelFile {
 public:
  explicit LabelFile(const std::string& text) {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = (fs::temp_directory_path() /
             ("keysmith_regions_" + std::string(info->name()) + "_" + std::to_string(::getpid()) + ".txt"))
                .string();
    std::ofstream(path_) << text;
  }
  ~LabelFile() {
    std::error_code ec;
    fs::remove(path_, ec);
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// A strip of four triangles over six vertices.
Eigen::MatrixXi strip() {
  Eigen::MatrixXi F(4, 3);
  F << 0, 1, 2, 1, 3, 2, 2, 3, 4, 3, 5, 4;
  return F;
}

}  // namespace

TEST(Regions, SingleRegionCoversEveryTriangle) {
  const keysmith::Regions r = keysmith::single_region(5);
  EXPECT_EQ(r.count, 1);
  EXPECT_EQ(r.triangle_region, Eigen::VectorXi::Zero(5));
  EXPECT_FALSE(r.source.empty());
}

TEST(Regions, PerTriangleLabelsAreRenumberedInIncreasingOrder) {
  const LabelFile file("# labels per triangle\n7\n-2\n\n7   # trailing comment\n 40\n");
  const keysmith::Regions r = keysmith::read_regions(file.path(), strip(), 6);
  EXPECT_EQ(r.count, 3);
  EXPECT_EQ(r.triangle_region, (Eigen::VectorXi(4) << 1, 0, 1, 2).finished());
  EXPECT_EQ(r.source, file.path());
}

TEST(Regions, PerVertexLabelsBecomeTriangleMajority) {
  // Triangles: (0,1,2) -> 1,1,5: 1; (1,3,2) -> 1,5,5: 5; (2,3,4) -> 5,5,9: 5;
  // (3,5,4) -> 5,3,9 all differ: first vertex, 5. Label 3 and 9 win nowhere.
  const LabelFile file("1\n1\n5\n5\n9\n3\n");
  const keysmith::Regions r = keysmith::read_regions(file.path(), strip(), 6);
  EXPECT_EQ(r.count, 2);
  EXPECT_EQ(r.triangle_region, (Eigen::VectorXi(4) << 0, 1, 1, 1).finished());
}

TEST(Regions, WrongCountIsInputError) {
  const LabelFile file("0\n1\n0\n");
  try {
    keysmith::read_regions(file.path(), strip(), 6);
    FAIL() << "expected InputError";
  } catch (const keysmith::InputError& e) {
    EXPECT_EQ(std::string(e.what()), file.path() + ": 3 labels, expected 4 (one per triangle) or 6 (one per vertex)");
  }
}

TEST(Regions, NonIntegerLabelIsInputError) {
  const LabelFile file("0\n1\nmouth\n0\n");
  try {
    keysmith::read_regions(file.path(), strip(), 6);
    FAIL() << "expected InputError";
  } catch (const keysmith::InputError& e) {
    EXPECT_EQ(std::string(e.what()), file.path() + ": line 3: 'mouth' is not an integer label");
  }
}

TEST(Regions, MissingFileIsInputError) {
  EXPECT_THROW(keysmith::read_regions("/nonexistent-keysmith/regions.txt", strip(), 6), keysmith::InputError);
}
