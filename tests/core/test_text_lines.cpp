// The shared reader of line-oriented text files (host/core/text_lines.h):
// numbering, trimming, both comment styles, and the errors.
#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "host/core/text_lines.h"
#include "tests/support/test_support.h"

namespace ks = keysmith;
using ks::testing::error_of;
using ks::testing::TempDir;

namespace {

using Lines = std::vector<std::pair<int, std::string>>;

Lines read(const std::string& path, ks::Comments comments) {
  Lines lines;
  ks::read_text_lines(path, comments, [&](int number, std::string_view text) { lines.emplace_back(number, text); });
  return lines;
}

}  // namespace

TEST(TextLines, NumbersTrimsAndSkipsBlankAndCommentLines) {
  const TempDir dir;
  const std::string path = dir.file("lines.txt");
  std::ofstream(path) << "# header\n"
                         "\n"
                         "  first\t \r\n"  // CRLF and surrounding blanks
                         "   # indented comment\n"
                         "second # note\n"
                         " \t \n"
                         "third";  // no final newline
  EXPECT_EQ(read(path, ks::Comments::trailing), (Lines{{3, "first"}, {5, "second"}, {7, "third"}}));
  // Whole-line comments: a '#' after the first character is text.
  EXPECT_EQ(read(path, ks::Comments::whole_line), (Lines{{3, "first"}, {5, "second # note"}, {7, "third"}}));
}

TEST(TextLines, AnEmptyFileHasNoLines) {
  const TempDir dir;
  const std::string path = dir.file("empty.txt");
  std::ofstream(path) << "";
  EXPECT_TRUE(read(path, ks::Comments::trailing).empty());
}

TEST(TextLines, AMissingFileNamesThePathAndTheCause) {
  const TempDir dir;
  const std::string path = dir.file("missing.txt");
  EXPECT_EQ(error_of([&] { read(path, ks::Comments::trailing); }),
            path + ": cannot open file: No such file or directory");
}

TEST(TextLines, ErrorsOfTheVisitorPassThrough) {
  const TempDir dir;
  const std::string path = dir.file("bad.txt");
  std::ofstream(path) << "ok\nbad\n";
  const std::string message = error_of([&] {
    ks::read_text_lines(path, ks::Comments::trailing, [&](int number, std::string_view text) {
      if (text == "bad") throw ks::InputError(path + ": line " + std::to_string(number) + ": bad");
    });
  });
  EXPECT_EQ(message, path + ": line 2: bad");
}

TEST(TextLines, TrimBlanksRemovesOnlyBlanksAtTheEnds) {
  EXPECT_EQ(ks::trim_blanks(" \t\v\f\ra b\r\n"), "a b\r\n");  // a newline is not a blank: getline removed it
  EXPECT_EQ(ks::trim_blanks("\t x \t"), "x");
  EXPECT_EQ(ks::trim_blanks("   "), "");
}
