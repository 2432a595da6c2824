// OBJ folders: `Neutral.obj` plus one `<name>.obj` per expression, all with the
// same vertex order. Only `v` and `f` records matter; texture coordinates,
// normals, groups and materials are ignored.
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "host/core/errors.h"
#include "host/core/input_file.h"
#include "host/core/mesh.h"
#include "host/io/obj_io.h"
#include "host/io/validate.h"
#include "host/io/shape_source.h"

namespace keysmith {

namespace {

namespace fs = std::filesystem;

constexpr const char* kNeutralFile = "Neutral.obj";

[[noreturn]] void fail(const std::string& path, const std::string& cause) { throw InputError(path + ": " + cause); }

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> words;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_space(line[i])) ++i;
    const size_t start = i;
    while (i < line.size() && !is_space(line[i])) ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
  return words;
}

template <class T>
bool parse_number(std::string_view word, T& value) {
  // from_chars rejects a leading '+', which some exporters write.
  if (!word.empty() && word.front() == '+') word.remove_prefix(1);
  const char* end = word.data() + word.size();
  const auto [ptr, ec] = std::from_chars(word.data(), end, value);
  return ec == std::errc() && ptr == end;
}

Mesh parse_obj(const std::string& path) {
  const std::string text = read_regular_file(path);

  std::vector<double> coords;
  std::vector<int> triangles;
  std::vector<int> polygon;
  size_t line_number = 0;
  for (size_t pos = 0; pos < text.size();) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    const std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    ++line_number;
    const auto words = split_words(line);
    if (words.empty()) continue;
    const auto at_line = [&](const std::string& cause) {
      fail(path, "line " + std::to_string(line_number) + ": " + cause);
    };

    if (words[0] == "v") {
      if (words.size() < 4) at_line("vertex needs 3 coordinates");
      for (size_t c = 1; c <= 3; ++c) {
        double x = 0;
        if (!parse_number(words[c], x)) at_line("bad coordinate '" + std::string(words[c]) + "'");
        coords.push_back(x);
      }
    } else if (words[0] == "f") {
      if (words.size() < 4) at_line("face needs at least 3 vertices");
      const auto defined = static_cast<long>(coords.size() / 3);
      polygon.clear();
      for (size_t k = 1; k < words.size(); ++k) {
        // a, a/b, a//c, a/b/c: only the position index matters here.
        const std::string_view word = words[k].substr(0, words[k].find('/'));
        long index = 0;
        if (!parse_number(word, index) || index == 0) at_line("bad face index '" + std::string(words[k]) + "'");
        // Negative indices count back from the last vertex defined so far.
        const long resolved = index > 0 ? index - 1 : defined + index;
        if (resolved < 0 || resolved >= defined)
          at_line("face index " + std::to_string(index) + " refers to a vertex not defined before it (" +
                  std::to_string(defined) + " so far)");
        polygon.push_back(static_cast<int>(resolved));
      }
      for (size_t k = 1; k + 1 < polygon.size(); ++k)
        triangles.insert(triangles.end(), {polygon[0], polygon[k], polygon[k + 1]});
    }
  }

  Mesh mesh;
  mesh.V = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(
      coords.data(), static_cast<Eigen::Index>(coords.size() / 3), 3);
  mesh.F = Eigen::Map<const Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>>(
      triangles.data(), static_cast<Eigen::Index>(triangles.size() / 3), 3);
  return mesh;
}

// a < b with every run of digits compared as a number (frame_2 < frame_10);
// equal numbers with more leading zeros, then plain text, break ties, so the
// order is total.
bool natural_less(const std::string& a, const std::string& b) {
  const auto digit = [](char c) { return c >= '0' && c <= '9'; };
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (digit(a[i]) && digit(b[j])) {
      size_t ie = i, je = j;
      while (ie < a.size() && digit(a[ie])) ++ie;
      while (je < b.size() && digit(b[je])) ++je;
      size_t is = i, js = j;  // the numbers without their leading zeros
      while (is + 1 < ie && a[is] == '0') ++is;
      while (js + 1 < je && b[js] == '0') ++js;
      if (ie - is != je - js) return ie - is < je - js;
      const int c = a.compare(is, ie - is, b, js, je - js);
      if (c != 0) return c < 0;
      i = ie, j = je;
    } else {
      if (a[i] != b[j]) return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
      ++i, ++j;
    }
  }
  if (i < a.size() || j < b.size()) return a.size() - i < b.size() - j;
  return a < b;
}

bool has_obj_extension(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".obj";
}

void append_number(std::string& out, double value) {
  // Shortest representation that reads back to the same double.
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  out.append(buffer, result.ptr);
}

}  // namespace

void write_obj(const std::string& path, const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  std::string text;
  text.reserve(static_cast<size_t>(V.rows()) * 40 + static_cast<size_t>(F.rows()) * 24);
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    text += 'v';
    for (Eigen::Index c = 0; c < 3; ++c) {
      text += ' ';
      append_number(text, V(i, c));
    }
    text += '\n';
  }
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    text += 'f';
    for (Eigen::Index c = 0; c < 3; ++c) text += ' ' + std::to_string(F(f, c) + 1);
    text += '\n';
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) fail(path, std::string("cannot write: ") + std::strerror(errno));
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.close();
  if (out.fail()) fail(path, std::string("cannot write: ") + std::strerror(errno));
}

namespace {

// Neutral.obj is parsed when the folder is opened; each expression's file
// when its shape is asked for.
class ObjFolderSource final : public ShapeSource {
 public:
  explicit ObjFolderSource(const std::string& folder) : folder_(folder) {
    std::error_code ec;
    if (!fs::is_directory(folder, ec)) fail(folder, "not a folder");
    const fs::path neutral_path = fs::path(folder) / kNeutralFile;
    if (!fs::exists(neutral_path, ec)) fail(folder, std::string("no ") + kNeutralFile + " in the folder");

    for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
      if (!has_obj_extension(it->path()) || it->path().filename() == kNeutralFile) continue;
      // An entry named like an expression that is not a file (a folder, a
      // FIFO) is refused here rather than skipped, so that no expression of
      // the set goes missing without a word.
      std::error_code type_ec;
      if (!it->is_regular_file(type_ec))
        fail(it->path().string(), it->is_directory(type_ec) ? "is a folder, not an OBJ file"
                                                            : "is not a regular file (a FIFO, device or socket)");
      files_.push_back(it->path());
    }
    if (ec) fail(folder, "cannot list folder: " + ec.message());
    // In natural order, so that a capture sequence's frame_2 comes before
    // frame_10 whether or not its numbers are zero-padded.
    std::sort(files_.begin(), files_.end(), [](const fs::path& a, const fs::path& b) {
      return natural_less(a.filename().string(), b.filename().string());
    });

    neutral_ = parse_obj(neutral_path.string());
    for (const fs::path& p : files_) names_.push_back(p.stem().string());
    validate_neutral(neutral_, folder_);
    validate_shape_names(names_, folder_);
    diagonal_ = bounding_box_diagonal(neutral_.V);
  }

  const std::string& path() const override { return folder_; }
  const Mesh& neutral() const override { return neutral_; }
  const std::vector<std::string>& names() const override { return names_; }

  Eigen::MatrixXd shape(int k) const override {
    if (k < 0 || k >= shape_count())
      throw std::out_of_range(folder_ + ": shape " + std::to_string(k) + " of " + std::to_string(shape_count()));
    const auto index = static_cast<size_t>(k);
    const std::string file = files_[index].string();
    Mesh expression = parse_obj(file);
    if (expression.V.rows() != neutral_.V.rows())
      fail(file, "has " + std::to_string(expression.V.rows()) + " vertices, " + kNeutralFile + " has " +
                     std::to_string(neutral_.V.rows()));
    // Faces of an expression are redundant, but a different face list means
    // the file is not a blendshape of this neutral.
    if (expression.F.rows() > 0 && (expression.F.rows() != neutral_.F.rows() || expression.F != neutral_.F))
      fail(file, "faces differ from those of " + std::string(kNeutralFile) + " (" +
                     std::to_string(expression.F.rows()) + " triangles, " + kNeutralFile + " has " +
                     std::to_string(neutral_.F.rows()) + ")");
    validate_expression(expression.V, neutral_, diagonal_, k, names_[index], file);
    return std::move(expression.V);
  }

 private:
  std::string folder_;
  std::vector<fs::path> files_;
  Mesh neutral_;
  double diagonal_ = 0;  // of the neutral, for validate_expression
  std::vector<std::string> names_;
};

}  // namespace

std::unique_ptr<ShapeSource> open_obj_folder_source(const std::string& folder) {
  return std::make_unique<ObjFolderSource>(folder);
}

BlendshapeSet read_obj_folder(const std::string& folder) { return read_all_shapes(ObjFolderSource(folder)); }

void write_obj_folder(const BlendshapeSet& set, const std::string& folder) {
  validate_blendshape_set(set, folder);
  for (const std::string& name : set.names)
    if (name == "." || name == ".." || name.find_first_of(std::string("/\\\0", 3)) != std::string::npos ||
        name + ".obj" == kNeutralFile)
      fail(folder, "cannot write: shape name '" + name + "' is not usable as a file name");
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec) fail(folder, "cannot write: " + ec.message());

  write_obj((fs::path(folder) / kNeutralFile).string(), set.neutral.V, set.neutral.F);
  for (size_t k = 0; k < set.shapes.size(); ++k)
    write_obj((fs::path(folder) / (set.names[k] + ".obj")).string(), set.shapes[k], set.neutral.F);
}

}  // namespace keysmith
