#include "host/method/correspondence/correspondence_cache.h"

#include <Eigen/LU>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "host/core/atomic_file.h"
#include "host/core/errors.h"
#include "host/core/input_file.h"
#include "host/io/blendshape_io.h"

namespace keysmith {
namespace {

constexpr const char* kMagic = "keysmith-correspondence";
constexpr int kVersion = 2;  // 2: kKeepRest rows, the quality's kept-at-rest count
// A similarity's scale lies between kMinScale and 1 / kMinScale (a millimetre
// character onto a kilometre one is 1e-6).
constexpr double kMinScale = 1e-9;

// FNV-1a over raw bytes.
struct Hasher {
  uint64_t h = 1469598103934665603ull;
  void bytes(const void* data, size_t size) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t k = 0; k < size; ++k) h = (h ^ p[k]) * 1099511628211ull;
  }
  template <class T>
  void value(const T& v) {
    bytes(&v, sizeof v);
  }
  void matrix(const Eigen::MatrixXd& M) {
    value(M.rows());
    for (Eigen::Index r = 0; r < M.rows(); ++r)
      for (Eigen::Index c = 0; c < M.cols(); ++c) value(M(r, c));
  }
  void matrix(const Eigen::MatrixXi& M) {
    value(M.rows());
    for (Eigen::Index r = 0; r < M.rows(); ++r)
      for (Eigen::Index c = 0; c < M.cols(); ++c) value(M(r, c));
  }
};

// Reads the file's lines one by one, for messages with line numbers.
class Reader {
 public:
  Reader(const std::string& path, std::istream& in) : path_(path), in_(in) {}
  // The next line as a stream, after checking that it starts with `tag`.
  std::istringstream next(const char* tag) {
    std::string line;
    if (!std::getline(in_, line)) fail(std::string("ends early, expected '") + tag + "'");
    ++line_;
    std::istringstream fields(line);
    std::string word;
    if (tag[0] != '\0' && (!(fields >> word) || word != tag)) fail(std::string("expected '") + tag + "'");
    return fields;
  }
  std::string rest(std::istringstream& fields) {
    std::string text;
    std::getline(fields >> std::ws, text);
    return text;
  }
  template <class... T>
  void read(std::istringstream& fields, T&... values) {
    if (!(fields >> ... >> values)) fail("malformed numbers");
  }
  [[noreturn]] void fail(const std::string& cause) const {
    throw InputError(path_ + ": line " + std::to_string(line_) + ": " + cause +
                     " (a damaged correspondence file: delete it to recompute)");
  }

 private:
  const std::string& path_;
  std::istream& in_;
  int line_ = 0;
};

}  // namespace

CorrespondenceKey correspondence_key(const Mesh& source, const Mesh& target, const std::vector<Marker>& markers,
                                     const CorrespondenceOptions& o) {
  Hasher h;
  h.value(kVersion);
  h.matrix(source.V);
  h.matrix(source.F);
  h.matrix(target.V);
  h.matrix(target.F);
  h.value(markers.size());
  for (const Marker& m : markers) h.value(m.source_vertex), h.value(m.target_vertex);
  h.value(o.smoothness_weight);
  h.value(o.identity_weight);
  h.value(o.closest_weights.size());
  for (double w : o.closest_weights) h.value(w);
  h.value(o.iterations_per_step);
  h.value(o.max_normal_angle);
  h.value(o.max_distance);
  h.value(o.reject_boundary);
  h.value(o.correspond_covered_pieces);
  h.value(o.piece_coverage);
  h.value(o.keep_rest_distance);
  CorrespondenceKey key;
  key.source_vertices = static_cast<int>(source.V.rows());
  key.source_triangles = static_cast<int>(source.F.rows());
  key.target_vertices = static_cast<int>(target.V.rows());
  key.target_triangles = static_cast<int>(target.F.rows());
  key.hash = h.h;
  return key;
}

std::optional<CachedCorrespondence> load_correspondence(const std::string& path, const CorrespondenceKey& key,
                                                        std::string* why) {
  const auto say = [&](const std::string& text) {
    if (why) *why = text;
    return std::nullopt;
  };
  std::error_code ec;
  if (!std::filesystem::exists(std::filesystem::symlink_status(path, ec))) return say(path + " does not exist yet");
  std::istringstream in(read_regular_file(path));
  Reader r(path, in);
  {
    auto f = r.next("");
    std::string magic;
    int version = 0;
    if (!(f >> magic >> version) || magic != kMagic) r.fail("not a keysmith correspondence file");
    if (version != kVersion)
      return say(path + " has format version " + std::to_string(version) + ", not " + std::to_string(kVersion));
  }
  {
    auto f = r.next("key");
    CorrespondenceKey stored;
    std::string hex;
    r.read(f, stored.source_vertices, stored.source_triangles, stored.target_vertices, stored.target_triangles, hex);
    stored.hash = std::strtoull(hex.c_str(), nullptr, 16);
    if (!(stored == key)) return say(path + " was made for another pair of neutrals, other markers or settings");
  }
  CachedCorrespondence out;
  Correspondence& c = out.correspondence;
  CorrespondenceQuality& q = out.quality;
  {
    auto f = r.next("kind");
    c.kind = r.rest(f);
  }
  {
    auto f = r.next("similarity");
    r.read(f, c.scale);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r.read(f, c.rotation(i, j));
    r.read(f, c.translation(0), c.translation(1), c.translation(2));
    // A similarity no pair of characters has (a scale of 1e300, a rotation
    // that is not one) would turn the source into infinities: refused as
    // damage, like malformed numbers.
    const double orthogonality = (c.rotation.transpose() * c.rotation - Eigen::Matrix3d::Identity()).norm();
    if (!(c.scale > kMinScale && c.scale < 1.0 / kMinScale) || !(orthogonality < 1e-6) ||
        !(c.rotation.determinant() > 0) || !(c.translation.cwiseAbs().maxCoeff() <= kMaxCoordinate))
      r.fail("implausible similarity (scale " + std::to_string(c.scale) +
             ": a scale from 1e-9 to 1e9, a rotation and a finite translation expected)");
  }
  {
    auto f = r.next("quality");
    r.read(f, q.markers, q.scale, q.rotation_degrees, q.marker_mean, q.marker_max, q.source_vertices, q.fitted_vertices,
           q.residual_mean, q.residual_p95, q.residual_max, q.target_triangles, q.corresponded_triangles,
           q.matched_triangles, q.target_pieces, q.corresponded_pieces, q.rows, q.seconds, q.kept_rest_triangles);
  }
  {
    auto f = r.next("warnings");
    int count = 0;
    r.read(f, count);
    for (int k = 0; k < count; ++k) {
      auto w = r.next("");
      q.warnings.push_back(r.rest(w));
    }
  }
  {
    auto f = r.next("rows");
    int count = 0;
    r.read(f, count);
    if (count < 0) r.fail("negative row count");
    // Grown row by row, not sized by the count: a damaged count costs no
    // more memory than the file's own lines.
    std::vector<int> source_triangle, target_triangle;
    for (int p = 0; p < count; ++p) {
      auto row = r.next("");
      int s = 0, t = 0;
      r.read(row, s, t);
      if (s < Correspondence::kKeepRest || s >= key.source_triangles || t < 0 || t >= key.target_triangles)
        r.fail("triangle index out of range");
      source_triangle.push_back(s);
      target_triangle.push_back(t);
    }
    c.source_triangle = Eigen::Map<const Eigen::VectorXi>(source_triangle.data(), count);
    c.target_triangle = Eigen::Map<const Eigen::VectorXi>(target_triangle.data(), count);
  }
  {
    auto f = r.next("vertices");
    int count = 0;
    r.read(f, count);
    if (count != key.target_vertices) r.fail("expected " + std::to_string(key.target_vertices) + " vertices");
    c.vertex_source.resize(count, 3);
    c.vertex_weight.resize(count, 3);
    for (int v = 0; v < count; ++v) {
      auto row = r.next("");
      r.read(row, c.vertex_source(v, 0), c.vertex_source(v, 1), c.vertex_source(v, 2), c.vertex_weight(v, 0),
             c.vertex_weight(v, 1), c.vertex_weight(v, 2));
      if (c.vertex_source.row(v).minCoeff() < 0 || c.vertex_source.row(v).maxCoeff() >= key.source_vertices)
        r.fail("source vertex out of range");
    }
  }
  return out;
}

void save_correspondence(const std::string& path, const CorrespondenceKey& key, const Correspondence& c,
                         const CorrespondenceQuality& q) {
  std::ostringstream out;
  out.precision(17);  // %.17g: doubles round-trip exactly
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016" PRIx64, key.hash);
  out << kMagic << ' ' << kVersion << '\n';
  out << "key " << key.source_vertices << ' ' << key.source_triangles << ' ' << key.target_vertices << ' '
      << key.target_triangles << ' ' << hex << '\n';
  out << "kind " << c.kind << '\n';
  out << "similarity " << c.scale;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out << ' ' << c.rotation(i, j);
  for (int i = 0; i < 3; ++i) out << ' ' << c.translation(i);
  out << '\n';
  out << "quality " << q.markers << ' ' << q.scale << ' ' << q.rotation_degrees << ' ' << q.marker_mean << ' '
      << q.marker_max << ' ' << q.source_vertices << ' ' << q.fitted_vertices << ' ' << q.residual_mean << ' '
      << q.residual_p95 << ' ' << q.residual_max << ' ' << q.target_triangles << ' ' << q.corresponded_triangles << ' '
      << q.matched_triangles << ' ' << q.target_pieces << ' ' << q.corresponded_pieces << ' ' << q.rows << ' '
      << q.seconds << ' ' << q.kept_rest_triangles << '\n';
  out << "warnings " << q.warnings.size() << '\n';
  for (const std::string& w : q.warnings) out << w << '\n';
  out << "rows " << c.source_triangle.size() << '\n';
  for (Eigen::Index p = 0; p < c.source_triangle.size(); ++p)
    out << c.source_triangle(p) << ' ' << c.target_triangle(p) << '\n';
  out << "vertices " << c.vertex_source.rows() << '\n';
  for (Eigen::Index v = 0; v < c.vertex_source.rows(); ++v)
    out << c.vertex_source(v, 0) << ' ' << c.vertex_source(v, 1) << ' ' << c.vertex_source(v, 2) << ' '
        << c.vertex_weight(v, 0) << ' ' << c.vertex_weight(v, 1) << ' ' << c.vertex_weight(v, 2) << '\n';
  write_text_atomically(path, out.str());
}

ResolvedCorrespondence load_or_solve_correspondence(const std::string& path, const Mesh& source, const Mesh& target,
                                                    const std::vector<Marker>& markers, const std::string& markers_path,
                                                    const CorrespondenceOptions& options) {
  ResolvedCorrespondence out;
  const CorrespondenceKey key = correspondence_key(source, target, markers, options);
  std::string why;
  if (!path.empty()) {
    if (auto cached = load_correspondence(path, key, &why)) {
      out.correspondence = std::move(cached->correspondence);
      out.quality = std::move(cached->quality);
      out.loaded = true;
      out.note = "correspondence: loaded from " + path;
      return out;
    }
  }
  CorrespondenceSolve solved = solve_correspondence(source, target, markers, markers_path, options);
  out.correspondence = std::move(solved.correspondence);
  out.quality = std::move(solved.quality);
  char seconds[32];
  std::snprintf(seconds, sizeof seconds, "%.2f", out.quality.seconds);
  out.note = std::string("correspondence: computed in ") + seconds + " s";
  if (!path.empty()) {
    save_correspondence(path, key, out.correspondence, out.quality);
    out.note += " and saved to " + path + " (" + why + ")";
  }
  return out;
}

}  // namespace keysmith
