// The streaming GLB writer: round trip at float32 precision, the one-call
// write_glb's bytes, nothing left behind on failure or destruction before
// finish(), the Khronos validator, and memory that does not grow with the
// number of shapes, written or read.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/errors.h"
#include "host/core/mesh_ops.h"
#include "host/io/blendshape_io.h"
#include "host/io/glb_writer.h"
#include "host/io/gltf_document.h"
#include "host/io/shape_source.h"
#include "tests/io/gltf_validator.h"
#include "tests/io/io_test_sets.h"
#include "tests/support/synthetic_face.h"
#include "tests/support/test_support.h"

namespace fs = std::filesystem;
using keysmith::BlendshapeSet;
using keysmith::GlbWriter;
using keysmith::testing::error_of;
using keysmith::testing::grid;
using keysmith::testing::small_set;
using keysmith::testing::TempDir;

namespace {

std::vector<char> read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::vector<std::string> files_in(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir)) names.push_back(entry.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// What a reader gets back from float32 storage: the neutral rounded to
// float, plus the delta rounded to float.
Eigen::MatrixXd through_float32(const Eigen::MatrixXd& S, const Eigen::MatrixXd& base) {
  Eigen::MatrixXd out(S.rows(), 3);
  for (Eigen::Index i = 0; i < S.rows(); ++i)
    for (Eigen::Index c = 0; c < 3; ++c)
      out(i, c) = static_cast<double>(static_cast<float>(base(i, c))) +
                  static_cast<double>(static_cast<float>(S(i, c) - base(i, c)));
  return out;
}

// small_set and more: a shape with a value below float32's resolution, a
// scaled one, and one on every vertex.
BlendshapeSet varied_set() {
  BlendshapeSet set = small_set();
  Eigen::MatrixXd tiny = set.neutral.V;
  tiny(10, 2) += 1e-12;
  set.names.push_back("tiny");
  set.shapes.push_back(tiny);
  set.names.push_back("scaled");
  set.shapes.push_back(set.neutral.V * 1.75);
  Eigen::MatrixXd wave = set.neutral.V;
  for (Eigen::Index i = 0; i < wave.rows(); ++i) wave(i, 2) += std::sin(0.3 * static_cast<double>(i));
  set.names.push_back("wave");
  set.shapes.push_back(wave);
  return set;
}

long max_rss_kb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss;  // kilobytes on Linux
}

// A dome cut along its middle column into two pieces whose copies of that
// column lie at the same positions: a UV seam.
keysmith::Mesh seamed_dome(int n) {
  keysmith::Mesh m = keysmith::testing::dome_grid(n);
  const int column = n / 2;
  Eigen::MatrixXd V(m.V.rows() + n, 3);
  V << m.V, Eigen::MatrixXd::Zero(n, 3);
  for (int j = 0; j < n; ++j) V.row(m.V.rows() + j) = m.V.row(j * n + column);
  for (Eigen::Index t = 0; t < m.F.rows(); ++t) {
    int lowest = n;
    for (int c = 0; c < 3; ++c) lowest = std::min(lowest, m.F(t, c) % n);
    if (lowest < column) continue;  // the left piece keeps the originals
    for (int c = 0; c < 3; ++c)
      if (m.F(t, c) % n == column) m.F(t, c) = static_cast<int>(m.V.rows()) + m.F(t, c) / n;
  }
  m.V = V;
  return m;
}

// Values of accessor `index` as #count x 3 rows (dense or sparse).
Eigen::MatrixXd vec3_rows(const keysmith::gltf::Document& doc, int index) {
  const std::vector<double> values = doc.read_accessor(index);
  Eigen::MatrixXd out(static_cast<Eigen::Index>(values.size() / 3), 3);
  for (Eigen::Index i = 0; i < out.rows(); ++i)
    for (int c = 0; c < 3; ++c) out(i, c) = values[static_cast<size_t>(3 * i + c)];
  return out;
}

}  // namespace

// The file's normals are the renderer's smooth normals (seam copies joined)
// of what it stores: of the neutral, and neutral + delta for each shape's
// NORMAL delta, to float32 precision. A shape that moves one vertex changes
// the normals of its one-ring only, and says so in a sparse delta.
TEST(GlbWriter, NormalsAreTheSmoothNormalsOfEveryStoredShape) {
  BlendshapeSet set;
  set.neutral = seamed_dome(9);
  const Eigen::Index n = set.neutral.V.rows();
  Eigen::MatrixXd bend = set.neutral.V, poke = set.neutral.V;
  for (Eigen::Index i = 0; i < n; ++i) bend(i, 2) += 0.3 * std::sin(2.0 * bend(i, 0)) * bend(i, 1);
  const int poked = 2 * 9 + 2;  // inside the left piece
  poke(poked, 2) += 0.25;
  set.names = {"bend", "poke"};
  set.shapes = {bend, poke};

  TempDir dir;
  const std::string glb = dir.file("normals.glb");
  keysmith::write_glb(set, glb);
  const keysmith::gltf::Document doc(glb);
  const keysmith::gltf::Primitive& prim = doc.mesh()->primitives.at(0);
  ASSERT_TRUE(prim.attributes.count("NORMAL"));
  ASSERT_EQ(prim.target_normals.size(), 2u);

  const Eigen::MatrixXd stored = vec3_rows(doc, prim.attributes.at("POSITION"));
  const std::vector<std::vector<int>> seams = keysmith::coincident_vertex_groups(stored);
  ASSERT_EQ(seams.size(), 9u);  // the cut column
  const Eigen::MatrixXd base = vec3_rows(doc, prim.attributes.at("NORMAL"));
  const Eigen::MatrixXd expected = keysmith::vertex_normals(stored, set.neutral.F, keysmith::Seams::shared);
  EXPECT_LT((base - expected).cwiseAbs().maxCoeff(), 1e-7);
  for (Eigen::Index v = 0; v < n; ++v) EXPECT_NEAR(base.row(v).norm(), 1.0, 1e-6) << v;
  for (const std::vector<int>& group : seams)  // smooth across the seam
    EXPECT_LT((base.row(group[0]) - base.row(group[1])).norm(), 1e-7);

  for (int k = 0; k < 2; ++k) {
    const Eigen::MatrixXd shape = stored + vec3_rows(doc, prim.target_positions[static_cast<size_t>(k)]);
    const Eigen::MatrixXd normals = base + vec3_rows(doc, prim.target_normals[static_cast<size_t>(k)]);
    const Eigen::MatrixXd want = keysmith::vertex_normals(shape, set.neutral.F, seams);
    EXPECT_LT((normals - want).cwiseAbs().maxCoeff(), 1e-6) << set.names[static_cast<size_t>(k)];
  }
  // poke: the normals of the moved vertex's neighbours change, no others. (Its
  // own area-weighted normal does not, but for rounding: the area vectors of
  // a closed fan sum to a value independent of the fan's centre.)
  const int poke_normals = prim.target_normals[1];
  ASSERT_TRUE(doc.accessors()[static_cast<size_t>(poke_normals)].sparse.present);
  std::set<int> ring;
  for (Eigen::Index t = 0; t < set.neutral.F.rows(); ++t)
    if ((set.neutral.F.row(t).array() == poked).any())
      for (int c = 0; c < 3; ++c)
        if (set.neutral.F(t, c) != poked) ring.insert(set.neutral.F(t, c));
  ASSERT_EQ(ring.size(), 6u);
  const Eigen::MatrixXd poke_delta = vec3_rows(doc, poke_normals);
  for (Eigen::Index v = 0; v < n; ++v) {
    const bool changed = poke_delta.row(v).squaredNorm() > 0.0;
    if (ring.count(static_cast<int>(v)))
      EXPECT_TRUE(changed) << v;
    else if (v != poked)
      EXPECT_FALSE(changed) << v;
  }
  EXPECT_LE(doc.accessors()[static_cast<size_t>(poke_normals)].sparse.count, 7);

  // Without normals: no NORMAL anywhere.
  GlbWriter flat(dir.file("flat.glb"), set.neutral, GlbWriter::Storage{0, "", "", false, {}});
  for (size_t k = 0; k < set.shapes.size(); ++k) flat.add(set.names[k], set.shapes[k]);
  flat.finish();
  const keysmith::gltf::Document flat_doc(dir.file("flat.glb"));
  EXPECT_FALSE(flat_doc.mesh()->primitives.at(0).attributes.count("NORMAL"));
  EXPECT_EQ(flat_doc.mesh()->primitives.at(0).target_normals, std::vector<int>({-1, -1}));
}

TEST(GlbWriter, RoundTripIsExactAtFloat32Precision) {
  TempDir dir;
  const BlendshapeSet set = varied_set();
  const std::string glb = dir.file("streamed.glb");
  {
    GlbWriter writer(glb, set.neutral);
    for (size_t k = 0; k < set.shapes.size(); ++k) {
      writer.add(set.names[k], set.shapes[k]);
      EXPECT_EQ(writer.shape_count(), static_cast<int>(k + 1));
    }
    EXPECT_FALSE(fs::exists(glb));  // nothing under the destination's name before finish()
    writer.finish();
  }
  const std::unique_ptr<keysmith::ShapeSource> back = keysmith::open_shape_source(glb);
  EXPECT_EQ(back->names(), set.names);
  EXPECT_EQ(back->neutral().F, set.neutral.F);
  EXPECT_EQ(back->neutral().V, through_float32(set.neutral.V, Eigen::MatrixXd::Zero(set.vertex_count(), 3)));
  for (int k = 0; k < back->shape_count(); ++k)
    EXPECT_EQ(back->shape(k), through_float32(set.shapes[static_cast<size_t>(k)], set.neutral.V)) << set.names[k];
  EXPECT_EQ(files_in(dir.path()), std::vector<std::string>{"streamed.glb"});
}

TEST(GlbWriter, WriteGlbIsTheWriterInOneCall) {
  TempDir dir;
  const BlendshapeSet set = varied_set();
  keysmith::write_glb(set, dir.file("one_call.glb"));
  GlbWriter writer(dir.file("streamed.glb"), set.neutral);
  for (size_t k = 0; k < set.shapes.size(); ++k) writer.add(set.names[k], set.shapes[k]);
  writer.finish();
  EXPECT_EQ(read_bytes(dir.file("one_call.glb")), read_bytes(dir.file("streamed.glb")));
}

TEST(GlbWriter, NoShapesStillMakesAReadableFile) {
  TempDir dir;
  const std::string glb = dir.file("neutral_only.glb");
  GlbWriter writer(glb, small_set().neutral);
  writer.finish();
  const BlendshapeSet back = keysmith::read_gltf(glb);
  EXPECT_EQ(back.shape_count(), 0);
  EXPECT_EQ(back.neutral.F, small_set().neutral.F);
}

TEST(GlbWriter, DestroyedBeforeFinishLeavesNothingAndKeepsTheOldFile) {
  TempDir dir;
  const BlendshapeSet set = small_set();
  {
    GlbWriter writer(dir.file("new.glb"), set.neutral);
    writer.add(set.names[0], set.shapes[0]);
  }
  EXPECT_TRUE(fs::is_empty(dir.path()));

  const std::string old = dir.file("old.glb");
  std::ofstream(old) << "old contents";
  {
    GlbWriter writer(old, set.neutral);
    writer.add(set.names[0], set.shapes[0]);
    writer.add(set.names[1], set.shapes[1]);
  }
  EXPECT_EQ(files_in(dir.path()), std::vector<std::string>{"old.glb"});
  const std::vector<char> bytes = read_bytes(old);
  EXPECT_EQ(std::string(bytes.begin(), bytes.end()), "old contents");
}

TEST(GlbWriter, FailuresNameTheFileAndLeaveNothingBehind) {
  TempDir dir;
  const BlendshapeSet set = small_set();

  // No such folder: refused when the writer is made.
  const std::string nowhere = dir.file("no/such/folder/out.glb");
  EXPECT_EQ(error_of([&] { GlbWriter(nowhere, set.neutral); }).rfind(nowhere + ": cannot write: ", 0), 0u);

  // A bad shape is refused before any of it is written; the writer goes on.
  const std::string glb = dir.file("out.glb");
  GlbWriter writer(glb, set.neutral);
  writer.add(set.names[0], set.shapes[0]);
  Eigen::MatrixXd nan = set.shapes[1];
  nan(5, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(error_of([&] { writer.add("broken", nan); }),
            glb + ": shape 1 'broken' vertex 5 has a non-finite coordinate");
  Eigen::MatrixXd huge = set.shapes[1];
  huge(2, 0) = 1e300;
  EXPECT_EQ(error_of([&] { writer.add("huge", huge); }),
            glb + ": cannot write: shape 1 'huge' vertex 2 does not fit in float32");
  EXPECT_EQ(error_of([&] { writer.add(set.names[0], set.shapes[1]); }),
            glb + ": duplicate target name 'fewMoved' (shapes 0 and 1)");
  EXPECT_EQ(error_of([&] { writer.add("bad\xff", set.shapes[1]); }).rfind(glb + ": cannot write: ", 0), 0u);
  EXPECT_EQ(error_of([&] { writer.add("short", set.shapes[1].topRows(99)); }),
            glb + ": shape 1 'short' has 99 vertices, neutral has 100");
  writer.add(set.names[1], set.shapes[1]);
  writer.finish();
  EXPECT_EQ(keysmith::read_gltf(glb).names, (std::vector<std::string>{"fewMoved", "allMoved"}));
  EXPECT_THROW(writer.add(set.names[2], set.shapes[2]), std::logic_error);
  EXPECT_THROW(writer.finish(), std::logic_error);

  // The rename fails (a folder holds the name): the temporary goes.
  const std::string taken = dir.file("taken.glb");
  fs::create_directories(taken + "/inside");
  GlbWriter blocked(taken, set.neutral);
  blocked.add(set.names[0], set.shapes[0]);
  EXPECT_EQ(error_of([&] { blocked.finish(); }).rfind(taken + ": cannot write: ", 0), 0u);
  EXPECT_EQ(files_in(dir.path()), (std::vector<std::string>{"out.glb", "taken.glb"}));
  EXPECT_TRUE(fs::is_directory(taken + "/inside"));
}

TEST(GlbWriter, StreamedFilePassesKhronosValidator) {
  if (const std::string why = keysmith::testing::validator_missing(); !why.empty()) GTEST_SKIP() << why;
  TempDir dir;
  // Over 65535 vertices, so that sparse indices are uint32, and a dense shape.
  BlendshapeSet set;
  set.neutral = grid(35000, 2, 0.01);
  Eigen::MatrixXd tip = set.neutral.V, lifted = set.neutral.V;
  tip.row(69999) += Eigen::RowVector3d(0.0, 0.0, 1.0);
  lifted.col(2).array() += 0.5;
  const std::string glb = dir.file("streamed.glb");
  GlbWriter writer(glb, set.neutral);
  writer.add("tip", tip);
  writer.add("lifted", lifted);
  writer.add("still", set.neutral.V);
  writer.finish();
  keysmith::testing::expect_valid_glb(glb);
  const std::string small = dir.file("small.glb");
  GlbWriter small_writer(small, small_set().neutral);
  for (size_t k = 0; k < small_set().shapes.size(); ++k) small_writer.add(small_set().names[k], small_set().shapes[k]);
  small_writer.finish();
  keysmith::testing::expect_valid_glb(small);
}

// 3,000 dense shapes of a 2,000-vertex mesh: 72 MB of float32 deltas on
// disk, 144 MB as the double matrices of a BlendshapeSet. Written with
// GlbWriter and read back one at a time through open_shape_source, in a
// forked child so that this process's own high-water mark does not hide the
// child's (ru_maxrss never goes down). The peak is sampled after 500 and after
// 3,000 shapes of each phase: a writer that kept the model in memory would
// grow by 2,500 x 24 KB = 60 MB between the samples, a reader that kept the
// set by 2,500 x 48 KB = 120 MB. The bound, a quarter of the 72 MB of data
// (18 MB), leaves room for what does grow per shape: a few hundred bytes of
// JSON in the writer and a small accessor plan in the reader (about 1 MB
// each for 3,000 shapes), and the allocator's slack.
TEST(GlbWriter, PeakMemoryDoesNotGrowWithTheNumberOfShapes) {
  TempDir dir;
  const std::string glb = dir.file("many.glb");
  constexpr int kShapes = 3000, kEarly = 500;
  const keysmith::Mesh neutral = grid(50, 40, 0.02);  // 2,000 vertices
  const long data_bytes = static_cast<long>(kShapes) * neutral.V.rows() * 3 * static_cast<long>(sizeof(float));

  struct Peaks {
    long start = 0, written_early = 0, written_all = 0, finished = 0, opened = 0, read_early = 0, read_all = 0;
    long mismatches = 0;
    char error[400] = {};
  } peaks;
  const auto shape_k = [&](int k) {
    Eigen::MatrixXd S = neutral.V;
    for (Eigen::Index i = 0; i < S.rows(); ++i)
      S.row(i) += 1e-3 * Eigen::RowVector3d(std::sin(static_cast<double>(i + k)),
                                            std::cos(0.5 * static_cast<double>(i)), 1.0 + k % 7);
    return S;
  };

  int pipe_fds[2];
  ASSERT_EQ(pipe(pipe_fds), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // No gtest assertions here: the numbers go to the parent through the pipe.
    close(pipe_fds[0]);
    try {
      peaks.start = max_rss_kb();
      {
        GlbWriter writer(glb, neutral);
        for (int k = 0; k < kShapes; ++k) {
          writer.add("shape_" + std::to_string(k), shape_k(k));
          if (k + 1 == kEarly) peaks.written_early = max_rss_kb();
        }
        peaks.written_all = max_rss_kb();
        writer.finish();
      }
      peaks.finished = max_rss_kb();
      const std::unique_ptr<keysmith::ShapeSource> source = keysmith::open_shape_source(glb);
      peaks.opened = max_rss_kb();
      for (int k = 0; k < source->shape_count(); ++k) {
        const Eigen::MatrixXd S = source->shape(k);
        if (S != through_float32(shape_k(k), neutral.V)) ++peaks.mismatches;
        if (k + 1 == kEarly) peaks.read_early = max_rss_kb();
      }
      peaks.read_all = max_rss_kb();
      if (source->shape_count() != kShapes)
        std::snprintf(peaks.error, sizeof peaks.error, "read back %d shapes", source->shape_count());
    } catch (const std::exception& e) {
      std::snprintf(peaks.error, sizeof peaks.error, "%s", e.what());
    }
    const ssize_t written = write(pipe_fds[1], &peaks, sizeof peaks);
    _exit(written == static_cast<ssize_t>(sizeof peaks) ? 0 : 1);
  }
  close(pipe_fds[1]);
  const ssize_t got = read(pipe_fds[0], &peaks, sizeof peaks);
  close(pipe_fds[0]);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_EQ(got, static_cast<ssize_t>(sizeof peaks));
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  ASSERT_STREQ(peaks.error, "");
  EXPECT_EQ(peaks.mismatches, 0);
  EXPECT_GE(static_cast<long>(fs::file_size(glb)), data_bytes);

  const long bound_kb = data_bytes / 4 / 1024;
  const std::string numbers =
      "peak RSS (KB): start " + std::to_string(peaks.start) + ", after writing " + std::to_string(kEarly) + " " +
      std::to_string(peaks.written_early) + ", " + std::to_string(kShapes) + " " + std::to_string(peaks.written_all) +
      ", finished " + std::to_string(peaks.finished) + ", opened " + std::to_string(peaks.opened) + ", after reading " +
      std::to_string(kEarly) + " " + std::to_string(peaks.read_early) + ", " + std::to_string(kShapes) + " " +
      std::to_string(peaks.read_all) + "; data " + std::to_string(data_bytes / 1024) + " KB";
  keysmith::testing::record("measured", numbers);
  EXPECT_LT(peaks.written_all - peaks.written_early, bound_kb) << numbers;
  EXPECT_LT(peaks.read_all - peaks.read_early, bound_kb) << numbers;
  // finish() and open add the JSON (about 1 MB here), never the data.
  EXPECT_LT(peaks.read_all - peaks.start, bound_kb) << numbers;
}

namespace {

// The JSON chunk of a GLB, as written (with its padding).
std::string json_chunk_of(const std::vector<char>& bytes) {
  std::uint32_t length = 0;
  std::memcpy(&length, bytes.data() + 12, 4);
  return std::string(bytes.begin() + 20, bytes.begin() + 20 + length);
}

}  // namespace

// A reservation puts the JSON in front of data written in place: the same
// model as the copied layout (only the JSON chunk's trailing spaces differ),
// readable and valid; a reservation too small falls back to the copy, and
// neither leaves a file behind.
TEST(GlbWriter, ReservedJsonWritesTheSameModelWithoutTheCopy) {
  TempDir dir;
  const BlendshapeSet set = varied_set();
  const auto write = [&](const std::string& name, std::uint64_t reserve) {
    GlbWriter writer(dir.file(name), set.neutral, reserve);
    for (size_t k = 0; k < set.shapes.size(); ++k) writer.add(set.names[k], set.shapes[k]);
    EXPECT_FALSE(fs::exists(dir.file(name)));
    writer.finish();
    return read_bytes(dir.file(name));
  };
  const std::vector<char> copied = write("copied.glb", 0);
  const std::vector<char> reserved = write("reserved.glb", 64 * 1024);
  const std::vector<char> too_small = write("too_small.glb", 100);

  const std::string copied_json = json_chunk_of(copied), reserved_json = json_chunk_of(reserved);
  const auto trimmed = [](const std::string& s) { return s.substr(0, s.find_last_not_of(' ') + 1); };
  EXPECT_EQ(trimmed(reserved_json), trimmed(copied_json));
  EXPECT_GE(reserved_json.size(), 64u * 1024);
  // Everything after the JSON chunk (the BIN chunk) is the same bytes.
  EXPECT_TRUE(std::equal(copied.begin() + 20 + static_cast<long>(copied_json.size()), copied.end(),
                         reserved.begin() + 20 + static_cast<long>(reserved_json.size()), reserved.end()));
  std::uint32_t declared = 0;
  std::memcpy(&declared, reserved.data() + 8, 4);
  EXPECT_EQ(declared, reserved.size());
  EXPECT_EQ(too_small, copied);  // the fallback is the copied layout, byte for byte

  const std::unique_ptr<keysmith::ShapeSource> back = keysmith::open_shape_source(dir.file("reserved.glb"));
  EXPECT_EQ(back->names(), set.names);
  for (int k = 0; k < back->shape_count(); ++k)
    EXPECT_EQ(back->shape(k), through_float32(set.shapes[static_cast<size_t>(k)], set.neutral.V)) << set.names[k];
  EXPECT_EQ(files_in(dir.path()), (std::vector<std::string>{"copied.glb", "reserved.glb", "too_small.glb"}));

  // Destroyed before finish(): the reserved temporary goes too.
  {
    GlbWriter writer(dir.file("abandoned.glb"), set.neutral, 4096);
    writer.add(set.names[0], set.shapes[0]);
  }
  EXPECT_EQ(files_in(dir.path()), (std::vector<std::string>{"copied.glb", "reserved.glb", "too_small.glb"}));
  if (keysmith::testing::validator_missing().empty()) keysmith::testing::expect_valid_glb(dir.file("reserved.glb"));
}

// json_reserve_for bounds the JSON actually written: 64 MiB of dense shapes
// (the size from which it reserves) with long names and every delta
// different, so that their accessors' min/max carry many digits.
TEST(GlbWriter, JsonReserveBoundsTheJsonWritten) {
  const keysmith::Mesh neutral = grid(100, 56, 0.01);  // 5,600 vertices: 67 KB per dense shape
  std::vector<std::string> names;
  for (int k = 0; k < 1000; ++k) names.push_back("a_rather_long_expression_name_" + std::to_string(k) + "_L");
  EXPECT_EQ(GlbWriter::json_reserve_for(neutral.V.rows(), std::vector<std::string>(names.begin(), names.begin() + 10)),
            0u);  // 670 KB of data: not worth a reservation
  const std::uint64_t reserve = GlbWriter::json_reserve_for(neutral.V.rows(), names);
  ASSERT_GT(reserve, 0u);

  TempDir dir;
  const std::string glb = dir.file("bound.glb");
  GlbWriter writer(glb, neutral, reserve);
  for (int k = 0; k < static_cast<int>(names.size()); ++k) {
    Eigen::MatrixXd S = neutral.V;
    for (Eigen::Index i = 0; i < S.rows(); ++i)
      S.row(i) += Eigen::RowVector3d(std::sin(0.1 * (i + k)) / 3.0, std::cos(0.7 * i + k) / 7.0, 1.0 / (k + 3.0));
    // Half the shapes sparse (one vertex moved), with the longest accessors.
    if (k % 2 == 1) {
      S = neutral.V;
      S.row(k) += Eigen::RowVector3d(1.0 / 3.0, -1.0 / 7.0, 1.0 / (k + 3.0));
    }
    writer.add(names[static_cast<size_t>(k)], S);
  }
  writer.finish();
  const std::string json = json_chunk_of(read_bytes(glb));
  EXPECT_EQ(json.size() + 28, ((reserve + 28 + 3) / 4) * 4);  // the reservation held: no copy
  const size_t used = json.find_last_not_of(' ') + 1;
  keysmith::testing::record("measured", "JSON ", used, " bytes of ", reserve, " reserved for ", names.size(), " shapes");
  EXPECT_LT(used, reserve);
}

// A writer that keeps its data in a named file can be taken over by another
// after a crash (resume): the records it confirms are not written again, the
// first one whose bytes are missing or changed ends what is taken, and the
// file it finishes is the one an uninterrupted writer makes, for either
// layout. prepare_delta of the stored deltas gives the same bytes too.
TEST(GlbWriter, ResumedWriterFinishesTheSameFile) {
  TempDir dir;
  const BlendshapeSet set = varied_set();
  ASSERT_GE(set.shapes.size(), 3u);
  for (const std::uint64_t reserve : {std::uint64_t{0}, std::uint64_t{64 * 1024}}) {
    const std::string tag = std::to_string(reserve);
    {
      GlbWriter whole(dir.file("whole" + tag + ".glb"), set.neutral, reserve);
      for (size_t k = 0; k < set.shapes.size(); ++k) whole.add(set.names[k], set.shapes[k]);
      whole.finish();
    }
    const std::string data = dir.file("data" + tag);
    const GlbWriter::Storage storage{reserve, data, "", true, {}};
    std::vector<GlbWriter::Record> records;
    {
      GlbWriter first(dir.file("out" + tag + ".glb"), set.neutral, storage);
      for (size_t k = 0; k < set.shapes.size(); ++k) records.push_back(first.add(set.names[k], set.shapes[k]));
    }  // destroyed unfinished: the data file stays, the output does not appear
    ASSERT_TRUE(fs::exists(data));
    EXPECT_FALSE(fs::exists(dir.file("out" + tag + ".glb")));

    // The last record's bytes damaged: only the ones before it are taken.
    {
      std::fstream f(data, std::ios::in | std::ios::out | std::ios::binary);
      f.seekg(0, std::ios::end);
      const auto end = static_cast<long>(f.tellg());
      f.seekp(end - 2);
      f.put('\x7f');
    }
    GlbWriter second(dir.file("out" + tag + ".glb"), set.neutral, storage);
    EXPECT_EQ(second.resume(records), records.size() - 1);
    const size_t last = set.shapes.size() - 1;
    second.add(set.names[last], set.shapes[last]);
    second.finish();
    EXPECT_FALSE(fs::exists(data));
    EXPECT_EQ(read_bytes(dir.file("out" + tag + ".glb")), read_bytes(dir.file("whole" + tag + ".glb"))) << tag;
  }

  // The deltas as stored, prepared again: the same file.
  const std::unique_ptr<keysmith::ShapeSource> back = keysmith::open_shape_source(dir.file("whole0.glb"));
  GlbWriter again(dir.file("again.glb"), back->neutral());
  for (int k = 0; k < back->shape_count(); ++k) {
    const Eigen::MatrixXd D = back->shape(k) - back->neutral().V;  // exact: both float32 values
    std::vector<float> delta(static_cast<size_t>(D.size()));
    for (Eigen::Index i = 0; i < D.rows(); ++i)
      for (int c = 0; c < 3; ++c) delta[static_cast<size_t>(3 * i + c)] = static_cast<float>(D(i, c));
    again.add(again.prepare_delta(back->names()[static_cast<size_t>(k)], delta));
  }
  again.finish();
  EXPECT_EQ(read_bytes(dir.file("again.glb")), read_bytes(dir.file("whole0.glb")));
}

// The normals decision of a job: 10,000 full ICT heads (26,719 vertices,
// 52,220 triangles) of dense shapes fit a GLB without normals (3.2 GB), not
// with them (6.4 GB); 1,000 fit with them.
TEST(GlbWriter, NormalsFitOnlyWhereTheDenseWorstCaseFitsFourGiB) {
  EXPECT_TRUE(GlbWriter::normals_fit(26719, 52220, 1005, 24));
  EXPECT_FALSE(GlbWriter::normals_fit(26719, 52220, 10005, 24));
  EXPECT_TRUE(GlbWriter::normals_fit(26719, 52220, 6600, 24));  // 4.25e9 bytes of 4.29e9
  EXPECT_FALSE(GlbWriter::normals_fit(26719, 52220, 6800, 24));
}
