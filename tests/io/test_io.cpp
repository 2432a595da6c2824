// File I/O: glTF/GLB and OBJ folders, validation of what readers return, and
// the Khronos validator on what write_glb produces.
#include <gtest/gtest.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "tests/io/gltf_builder.h"
#include "tests/io/gltf_validator.h"
#include "tests/io/io_test_sets.h"
#include "tests/support/test_support.h"
#include "tests/support/test_data.h"

namespace fs = std::filesystem;
using keysmith::BlendshapeSet;
using keysmith::InputError;
using keysmith::testing::error_of;
using keysmith::testing::expect_valid_glb;
using keysmith::testing::grid;
using keysmith::testing::small_set;
using keysmith::testing::TempDir;
using keysmith::testing::validator_missing;

namespace {

const std::string kData = KEYSMITH_DATA_DIR;

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::vector<char> read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void expect_same_set(const BlendshapeSet& a, const BlendshapeSet& b, double tolerance) {
  ASSERT_EQ(a.vertex_count(), b.vertex_count());
  ASSERT_EQ(a.shape_count(), b.shape_count());
  EXPECT_EQ(a.neutral.F, b.neutral.F);
  EXPECT_LE((a.neutral.V - b.neutral.V).cwiseAbs().maxCoeff(), tolerance);
  for (int k = 0; k < a.shape_count(); ++k) {
    const int kb = b.find(a.names[k]);
    ASSERT_GE(kb, 0) << "missing shape " << a.names[k];
    EXPECT_LE((a.shapes[k] - b.shapes[kb]).cwiseAbs().maxCoeff(), tolerance) << a.names[k];
  }
}

tinygltf::Model load_with_tinygltf(const std::string& path) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  EXPECT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, path)) << err;
  return model;
}

void save_with_tinygltf(const tinygltf::Model& model, const std::string& path, bool binary) {
  tinygltf::TinyGLTF writer;
  ASSERT_TRUE(writer.WriteGltfSceneToFile(&model, path, false, true, false, binary));
}

float* position_data(tinygltf::Model& model, int accessor) {
  const tinygltf::Accessor& a = model.accessors[static_cast<size_t>(accessor)];
  const tinygltf::BufferView& bv = model.bufferViews[static_cast<size_t>(a.bufferView)];
  return reinterpret_cast<float*>(model.buffers[0].data.data() + bv.byteOffset + a.byteOffset);
}

bool have_data() { return fs::exists(kData + "/ict/ict_face.glb"); }

}  // namespace

// ------------------------------------------------------------------ GLB

TEST(GltfIo, RoundTripKeepsNamesTrianglesAndPositions) {
  TempDir dir;
  const BlendshapeSet set = small_set();
  const std::string glb = dir.file("small.glb");
  keysmith::write_glb(set, glb);
  const BlendshapeSet back = keysmith::read_gltf(glb);
  EXPECT_EQ(back.names, set.names);
  expect_same_set(set, back, 1e-6 * keysmith::bounding_box_diagonal(set.neutral.V));
}

TEST(GltfIo, ChoosesSparseOrDensePerTarget) {
  TempDir dir;
  const std::string glb = dir.file("small.glb");
  keysmith::write_glb(small_set(), glb);
  const tinygltf::Model model = load_with_tinygltf(glb);
  ASSERT_EQ(model.meshes.size(), 1u);
  const tinygltf::Primitive& prim = model.meshes[0].primitives.at(0);
  ASSERT_EQ(prim.targets.size(), 3u);
  const auto& few = model.accessors[static_cast<size_t>(prim.targets[0].at("POSITION"))];
  const auto& all = model.accessors[static_cast<size_t>(prim.targets[1].at("POSITION"))];
  const auto& still = model.accessors[static_cast<size_t>(prim.targets[2].at("POSITION"))];
  EXPECT_TRUE(few.sparse.isSparse);
  EXPECT_EQ(few.bufferView, -1);
  EXPECT_EQ(few.sparse.count, 3);
  EXPECT_EQ(few.sparse.indices.componentType, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
  EXPECT_FALSE(all.sparse.isSparse);
  EXPECT_GE(all.bufferView, 0);
  EXPECT_TRUE(still.sparse.isSparse);
  EXPECT_EQ(still.sparse.count, 1);
  // min/max are those of the float32 deltas, implicit zeros included.
  const BlendshapeSet set = small_set();
  std::vector<double> lo(3, 0.0), hi(3, 0.0);
  for (Eigen::Index i = 0; i < set.neutral.V.rows(); ++i)
    for (Eigen::Index c = 0; c < 3; ++c) {
      const float d = static_cast<float>(set.shapes[0](i, c) - set.neutral.V(i, c));
      lo[c] = std::min<double>(lo[c], d);
      hi[c] = std::max<double>(hi[c], d);
    }
  EXPECT_EQ(few.minValues, lo);
  EXPECT_EQ(few.maxValues, hi);
  EXPECT_LT(lo[0], -0.09);
  EXPECT_GT(hi[2], 0.24);
  EXPECT_EQ(model.meshes[0].weights, (std::vector<double>{0, 0, 0}));
  EXPECT_EQ(model.asset.generator, std::string("keysmith ") + KEYSMITH_VERSION);
}

TEST(GltfIo, WrittenSmallSetPassesKhronosValidator) {
  if (const std::string why = validator_missing(); !why.empty()) GTEST_SKIP() << why;
  TempDir dir;
  const std::string glb = dir.file("small.glb");
  keysmith::write_glb(small_set(), glb);
  expect_valid_glb(glb);
}

// Above 65535 vertices the sparse indices must be uint32.
TEST(GltfIo, LargeMeshUsesUint32SparseIndicesAndPassesValidator) {
  TempDir dir;
  BlendshapeSet set;
  set.neutral = grid(35000, 2, 0.01);
  Eigen::MatrixXd moved = set.neutral.V;
  moved.row(69999) += Eigen::RowVector3d(0.0, 0.0, 1.0);
  moved.row(12) += Eigen::RowVector3d(0.5, 0.0, 0.0);
  set.names = {"tip"};
  set.shapes = {moved};
  const std::string glb = dir.file("large.glb");
  keysmith::write_glb(set, glb);
  const tinygltf::Model model = load_with_tinygltf(glb);
  const auto& delta = model.accessors[static_cast<size_t>(model.meshes[0].primitives[0].targets[0].at("POSITION"))];
  EXPECT_EQ(delta.sparse.indices.componentType, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT);
  expect_same_set(set, keysmith::read_gltf(glb), 1e-6 * keysmith::bounding_box_diagonal(set.neutral.V));
  if (const std::string why = validator_missing(); !why.empty()) GTEST_SKIP() << why;
  expect_valid_glb(glb);
}

TEST(GltfIo, RealDataSubsetRoundTripsAndPassesKhronosValidator) {
  REQUIRE_TEST_DATA(have_data());
  const BlendshapeSet full = keysmith::read_gltf(kData + "/ict/ict_face.glb");
  BlendshapeSet subset;
  subset.neutral = full.neutral;
  for (const std::string name : {"jawOpen", "eyeBlink_L", "mouthSmile_R", "browInnerUp_L", "cheekPuff_R"}) {
    const int k = full.find(name);
    ASSERT_GE(k, 0) << name;
    subset.names.push_back(name);
    subset.shapes.push_back(full.shapes[k]);
  }
  TempDir dir;
  const std::string glb = dir.file("ict_face_subset.glb");
  keysmith::write_glb(subset, glb);
  const BlendshapeSet back = keysmith::read_gltf(glb);
  EXPECT_EQ(back.names, subset.names);
  expect_same_set(subset, back, 1e-6 * keysmith::bounding_box_diagonal(subset.neutral.V));
  if (const std::string why = validator_missing(); !why.empty()) GTEST_SKIP() << why;
  expect_valid_glb(glb);
}

TEST(GltfIo, WritesEmbeddedGltfReadableAsJson) {
  TempDir dir;
  const BlendshapeSet set = small_set();
  const std::string glb = dir.file("small.glb");
  keysmith::write_glb(set, glb);
  const std::string gltf = dir.file("small.gltf");
  save_with_tinygltf(load_with_tinygltf(glb), gltf, false);
  const BlendshapeSet back = keysmith::read_gltf(gltf);
  EXPECT_EQ(back.names, set.names);
  expect_same_set(set, back, 1e-6 * keysmith::bounding_box_diagonal(set.neutral.V));
}

TEST(GltfIo, ReplacesExistingFileAndLeavesNoTemporaries) {
  TempDir dir;
  const std::string glb = dir.file("out.glb");
  write_text(glb, "old contents");
  keysmith::write_glb(small_set(), glb);
  EXPECT_EQ(keysmith::read_gltf(glb).shape_count(), 3);
  int files = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 1);
}

TEST(GltfIo, UnwritablePathIsInputError) {
  const std::string glb = "/nonexistent-keysmith-dir/out.glb";
  const std::string what = error_of([&] { keysmith::write_glb(small_set(), glb); });
  EXPECT_EQ(what.rfind(glb + ": cannot write: ", 0), 0u) << what;
}

TEST(GltfIo, WriteRefusesNonFiniteCoordinates) {
  TempDir dir;
  BlendshapeSet set = small_set();
  set.shapes[1](5, 2) = std::numeric_limits<double>::quiet_NaN();
  const std::string glb = dir.file("nan.glb");
  const std::string what = error_of([&] { keysmith::write_glb(set, glb); });
  EXPECT_NE(what.find("nan.glb"), std::string::npos) << what;
  EXPECT_NE(what.find("'allMoved' vertex 5"), std::string::npos) << what;
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(GltfIo, WriteRefusesValuesBeyondFloat32) {
  TempDir dir;
  BlendshapeSet set = small_set();
  set.shapes[0](2, 0) = 1e300;
  const std::string what = error_of([&] { keysmith::write_glb(set, dir.file("big.glb")); });
  EXPECT_NE(what.find("big.glb: cannot write:"), std::string::npos) << what;
}

TEST(GltfIo, NameThatIsNotUtf8IsInputError) {
  TempDir dir;
  BlendshapeSet set = small_set();
  set.names[0] = "bad\xff";
  const std::string glb = dir.file("latin1.glb");
  const std::string what = error_of([&] { keysmith::write_glb(set, glb); });
  EXPECT_EQ(what.rfind(glb + ": cannot write: ", 0), 0u) << what;
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

// A hand-built file with what write_glb never produces: two primitives,
// interleaved positions (byteStride), an accessor byteOffset, uint8 indices, a
// primitive without indices, a sparse accessor on top of a bufferView and one
// without, and names on the primitive instead of the mesh.
TEST(GltfIo, ReadsStridesOffsetsSparseAndSeveralPrimitives) {
  keysmith::testing::GltfBuilder b;
  tinygltf::Model& model = b.model;
  constexpr int kFloat = TINYGLTF_COMPONENT_TYPE_FLOAT;

  // Primitive 0: a quad; positions interleaved with 3 unused floats.
  const float interleaved[] = {0, 0, 0, 9, 9, 9, 1, 0, 0, 9, 9, 9, 1, 1, 0, 9, 9, 9, 0, 1, 0, 9, 9, 9};
  const int p0_pos = b.add_accessor(b.add_view(interleaved, sizeof interleaved, 24), 0, kFloat, TINYGLTF_TYPE_VEC3, 4);
  const std::uint8_t quad[] = {0, 1, 2, 0, 2, 3};
  const int p0_idx = b.add_accessor(b.add_view(quad, sizeof quad, 0), 0, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                                    TINYGLTF_TYPE_SCALAR, 6);
  // Target 0: base deltas of 0.5 with vertex 2 overwritten (uint8 sparse indices).
  const float half[12] = {0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f};
  const int p0_t0 = b.add_accessor(b.add_view(half, sizeof half, 0), 0, kFloat, TINYGLTF_TYPE_VEC3, 4);
  const std::uint8_t t0_index[] = {2};
  const float t0_value[] = {1, 2, 3};
  b.make_sparse(p0_t0, t0_index, sizeof t0_index, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, t0_value, 1);
  // Target 1: no bufferView, so zeros except vertex 1 (uint32 sparse indices).
  const int p0_t1 = b.add_accessor(-1, 0, kFloat, TINYGLTF_TYPE_VEC3, 4);
  const std::uint32_t t1_index[] = {1};
  const float t1_value[] = {0, 0, -1};
  b.make_sparse(p0_t1, t1_index, sizeof t1_index, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, t1_value, 1);

  // Primitive 1: one triangle without indices; positions start 12 bytes in.
  const float tri[] = {7, 7, 7, 2, 0, 0, 3, 0, 0, 2, 1, 0};
  const int tri_view = b.add_view(tri, sizeof tri, 0);
  const int p1_pos = b.add_accessor(tri_view, 12, kFloat, TINYGLTF_TYPE_VEC3, 3);
  const float tri_delta[] = {0, 0, 1, 0, 0, 2, 0, 0, 3};
  const int p1_t0 = b.add_accessor(b.add_view(tri_delta, sizeof tri_delta, 0), 0, kFloat, TINYGLTF_TYPE_VEC3, 3);
  const int p1_t1 = b.add_accessor(-1, 0, kFloat, TINYGLTF_TYPE_VEC3, 3);
  const std::uint16_t t2_index[] = {0, 2};
  const float t2_value[] = {1, 0, 0, 0, 1, 0};
  b.make_sparse(p1_t1, t2_index, sizeof t2_index, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, t2_value, 2);

  tinygltf::Primitive p0, p1;
  p0.mode = p1.mode = TINYGLTF_MODE_TRIANGLES;
  p0.attributes["POSITION"] = p0_pos;
  p0.indices = p0_idx;
  p0.targets = {{{"POSITION", p0_t0}}, {{"POSITION", p0_t1}}};
  p0.extras = tinygltf::Value(tinygltf::Value::Object{
      {"targetNames", tinygltf::Value(tinygltf::Value::Array{tinygltf::Value(std::string("up")),
                                                             tinygltf::Value(std::string("down"))})}});
  p1.attributes["POSITION"] = p1_pos;
  p1.targets = {{{"POSITION", p1_t0}}, {{"POSITION", p1_t1}}};
  tinygltf::Mesh mesh;
  mesh.primitives = {p0, p1};
  model.meshes.push_back(mesh);
  tinygltf::Node node;
  node.mesh = 0;
  model.nodes.push_back(node);
  model.scenes.emplace_back();
  model.scenes[0].nodes = {0};
  model.defaultScene = 0;

  TempDir dir;
  const std::string glb = dir.file("handmade.glb");
  save_with_tinygltf(model, glb, true);
  const BlendshapeSet set = keysmith::read_gltf(glb);

  Eigen::MatrixXd V(7, 3);
  V << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 2, 0, 0, 3, 0, 0, 2, 1, 0;
  Eigen::MatrixXi F(3, 3);
  F << 0, 1, 2, 0, 2, 3, 4, 5, 6;
  Eigen::MatrixXd up_delta(7, 3), down_delta(7, 3);
  up_delta << 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1, 2, 3, 0.5, 0.5, 0.5, 0, 0, 1, 0, 0, 2, 0, 0, 3;
  down_delta << 0, 0, 0, 0, 0, -1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 1, 0;
  EXPECT_EQ(set.neutral.V, V);
  EXPECT_EQ(set.neutral.F, F);
  EXPECT_EQ(set.names, (std::vector<std::string>{"up", "down"}));
  EXPECT_EQ(set.shapes.at(0) - V, up_delta);
  EXPECT_EQ(set.shapes.at(1) - V, down_delta);

  // Without any targetNames, targets are numbered.
  model.meshes[0].primitives[0].extras = tinygltf::Value();
  save_with_tinygltf(model, glb, true);
  EXPECT_EQ(keysmith::read_gltf(glb).names, (std::vector<std::string>{"target_0", "target_1"}));
}

TEST(GltfIo, ReadsRealFilesWithExpectedCounts) {
  REQUIRE_TEST_DATA(have_data());
  struct Expected {
    const char* file;
    int vertices, triangles, shapes;
  };
  for (const Expected& e :
       {Expected{"ict/ict_face.glb", 6706, 13120, 57}, Expected{"makehuman/makehuman_head.glb", 4286, 8524, 67},
        Expected{"godette/godette_face.glb", 630, 742, 15}}) {
    const BlendshapeSet set = keysmith::read_blendshape_set(kData + "/" + e.file);
    EXPECT_EQ(set.vertex_count(), e.vertices) << e.file;
    EXPECT_EQ(set.triangle_count(), e.triangles) << e.file;
    EXPECT_EQ(set.shape_count(), e.shapes) << e.file;
  }
  const BlendshapeSet mh = keysmith::read_gltf(kData + "/makehuman/makehuman_head.glb");
  EXPECT_EQ(mh.names.front(), "browDownLeft");
  EXPECT_EQ(mh.names.back(), "viseme_U");
  // tongueOut is all-zero on this mesh.
  const int tongue = mh.find("tongueOut");
  ASSERT_GE(tongue, 0);
  EXPECT_EQ((mh.shapes[tongue] - mh.neutral.V).cwiseAbs().maxCoeff(), 0.0);
}

// The identity files store every delta as a sparse accessor; equal deltas to
// the dense ict.glb prove the sparse expansion.
TEST(GltfIo, SparseIdentityFileHasTheDenseFilesDeltas) {
  REQUIRE_TEST_DATA(have_data());
  const BlendshapeSet identity = keysmith::read_gltf(kData + "/ict/ict_identity000.glb");
  const BlendshapeSet generic = keysmith::read_gltf(kData + "/ict/ict.glb");
  EXPECT_EQ(identity.vertex_count(), 26719);
  EXPECT_EQ(identity.triangle_count(), 52220);
  EXPECT_EQ(identity.shape_count(), 57);
  EXPECT_EQ(identity.neutral.F, generic.neutral.F);
  EXPECT_GT((identity.neutral.V - generic.neutral.V).cwiseAbs().maxCoeff(), 0.1);  // a different identity
  ASSERT_EQ(identity.names, generic.names);
  for (int k = 0; k < identity.shape_count(); ++k) {
    const Eigen::MatrixXd d_identity = identity.shapes[k] - identity.neutral.V;
    const Eigen::MatrixXd d_generic = generic.shapes[k] - generic.neutral.V;
    EXPECT_LE((d_identity - d_generic).cwiseAbs().maxCoeff(), 1e-6) << identity.names[k];
    EXPECT_GT(d_identity.cwiseAbs().maxCoeff(), 0.0) << identity.names[k];
  }
}

TEST(GltfIo, MissingFileIsInputError) {
  const std::string what = error_of([] { keysmith::read_gltf("/nonexistent-keysmith-dir/nothing.glb"); });
  EXPECT_EQ(what.rfind("/nonexistent-keysmith-dir/nothing.glb: ", 0), 0u) << what;
}

TEST(GltfIo, TruncatedGlbIsInputError) {
  TempDir dir;
  const std::string glb = dir.file("whole.glb");
  keysmith::write_glb(small_set(), glb);
  const std::vector<char> bytes = read_bytes(glb);
  const std::string half = dir.file("half.glb");
  std::ofstream(half, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  const std::string what = error_of([&] { keysmith::read_gltf(half); });
  EXPECT_EQ(what.rfind(half + ": ", 0), 0u) << what;
  EXPECT_EQ(what.find('\n'), std::string::npos) << what;
}

TEST(GltfIo, NanCoordinateInFileIsInputError) {
  TempDir dir;
  const std::string glb = dir.file("ok.glb");
  keysmith::write_glb(small_set(), glb);
  tinygltf::Model model = load_with_tinygltf(glb);
  const int dense = model.meshes[0].primitives[0].targets[1].at("POSITION");
  position_data(model, dense)[3 * 7 + 1] = std::numeric_limits<float>::quiet_NaN();
  const std::string bad = dir.file("nan_delta.glb");
  save_with_tinygltf(model, bad, true);
  const std::string what = error_of([&] { keysmith::read_gltf(bad); });
  EXPECT_EQ(what, bad + ": shape 1 'allMoved' vertex 7 has a non-finite coordinate");
}

TEST(GltfIo, DuplicateTargetNamesAreInputError) {
  TempDir dir;
  const std::string glb = dir.file("ok.glb");
  keysmith::write_glb(small_set(), glb);
  tinygltf::Model model = load_with_tinygltf(glb);
  tinygltf::Value::Array names;
  for (const char* name : {"jawOpen", "smile", "jawOpen"}) names.emplace_back(std::string(name));
  model.meshes[0].extras = tinygltf::Value(tinygltf::Value::Object{{"targetNames", tinygltf::Value(names)}});
  const std::string bad = dir.file("duplicates.glb");
  save_with_tinygltf(model, bad, true);
  const std::string what = error_of([&] { keysmith::read_gltf(bad); });
  EXPECT_EQ(what.rfind(bad + ": ", 0), 0u) << what;
  EXPECT_NE(what.find("duplicate target name 'jawOpen'"), std::string::npos) << what;
}

TEST(GltfIo, TargetVertexCountMismatchIsInputError) {
  TempDir dir;
  const std::string glb = dir.file("ok.glb");
  keysmith::write_glb(small_set(), glb);
  tinygltf::Model model = load_with_tinygltf(glb);
  model.accessors[static_cast<size_t>(model.meshes[0].primitives[0].targets[1].at("POSITION"))].count -= 1;
  const std::string bad = dir.file("short.glb");
  save_with_tinygltf(model, bad, true);
  EXPECT_EQ(error_of([&] { keysmith::read_gltf(bad); }),
            bad + ": morph target 1 'allMoved' has 99 vertices, neutral has 100");
}

TEST(GltfIo, NonTrianglePrimitiveIsInputError) {
  TempDir dir;
  const std::string glb = dir.file("ok.glb");
  keysmith::write_glb(small_set(), glb);
  tinygltf::Model model = load_with_tinygltf(glb);
  model.meshes[0].primitives[0].mode = TINYGLTF_MODE_LINE;
  const std::string bad = dir.file("lines.glb");
  save_with_tinygltf(model, bad, true);
  const std::string what = error_of([&] { keysmith::read_gltf(bad); });
  EXPECT_NE(what.find("lines.glb: primitive 0 has mode 1"), std::string::npos) << what;
}

TEST(GltfIo, OutOfRangeSparseIndexIsInputError) {
  TempDir dir;
  const std::string glb = dir.file("ok.glb");
  keysmith::write_glb(small_set(), glb);
  tinygltf::Model model = load_with_tinygltf(glb);
  const auto& few = model.accessors[static_cast<size_t>(model.meshes[0].primitives[0].targets[0].at("POSITION"))];
  const auto& view = model.bufferViews[static_cast<size_t>(few.sparse.indices.bufferView)];
  const std::uint16_t beyond = 100;
  std::memcpy(model.buffers[0].data.data() + view.byteOffset + 4, &beyond, sizeof beyond);
  const std::string bad = dir.file("sparse_range.glb");
  save_with_tinygltf(model, bad, true);
  const std::string what = error_of([&] { keysmith::read_gltf(bad); });
  EXPECT_NE(what.find("sparse_range.glb: accessor"), std::string::npos) << what;
  EXPECT_NE(what.find("out of range"), std::string::npos) << what;
}

// ------------------------------------------------------------------ OBJ

TEST(ObjIo, RoundTripWithinOneInABillion) {
  TempDir dir;
  const BlendshapeSet set = small_set();
  const std::string folder = dir.file("set");
  keysmith::write_obj_folder(set, folder);
  const BlendshapeSet back = keysmith::read_obj_folder(folder);
  // Expressions come back sorted by file name.
  EXPECT_EQ(back.names, (std::vector<std::string>{"allMoved", "fewMoved", "still"}));
  expect_same_set(set, back, 1e-9 * keysmith::bounding_box_diagonal(set.neutral.V));
}

TEST(ObjIo, ParsesFaceFormsNegativeIndicesAndFans) {
  TempDir dir;
  write_text(dir.file("Neutral.obj"),
             "# test\r\n"
             "o thing\n"
             "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0 1.0\n"
             "vt 0 0\nvn 0 0 1\n"
             "f 1 2 3\n"
             "f 1/1 3/1 4/1\n"
             "f 1//1 2//1 5//1\n"
             "f 2/1/1 5/1/1 3/1/1\n"
             "f -5 -4 -3 -2\n"  // quad: two fan triangles
             "s off\ng group\nusemtl m\n"
             "f 1 2 5 3 4\n");  // pentagon: three fan triangles
  const BlendshapeSet set = keysmith::read_obj_folder(dir.path().string());
  Eigen::MatrixXi F(9, 3);
  F << 0, 1, 2, 0, 2, 3, 0, 1, 4, 1, 4, 2, 0, 1, 2, 0, 2, 3, 0, 1, 4, 0, 4, 2, 0, 2, 3;
  EXPECT_EQ(set.neutral.F, F);
  EXPECT_EQ(set.vertex_count(), 5);
  EXPECT_EQ(set.neutral.V.row(4), Eigen::RowVector3d(2, 0, 0));
  EXPECT_EQ(set.shape_count(), 0);
}

TEST(ObjIo, ExpressionsWithoutFacesAndDispatchOnFolder) {
  TempDir dir;
  write_text(dir.file("Neutral.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  write_text(dir.file("b.obj"), "v 0 0 1\nv 1 0 0\nv 0 1 0\n");
  write_text(dir.file("a.obj"), "v 0 0 0\nv 1 0 2\nv 0 1 0\nf 1 2 3\n");
  write_text(dir.file("notes.txt"), "not an obj");
  const BlendshapeSet set = keysmith::read_blendshape_set(dir.path().string());
  EXPECT_EQ(set.names, (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(set.shapes[1](0, 2), 1.0);
}

TEST(ObjIo, VertexCountMismatchIsInputError) {
  TempDir dir;
  write_text(dir.file("Neutral.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  write_text(dir.file("jawOpen.obj"), "v 0 0 0\nv 1 0 0\n");
  const std::string what = error_of([&] { keysmith::read_obj_folder(dir.path().string()); });
  EXPECT_EQ(what, dir.file("jawOpen.obj") + ": has 2 vertices, Neutral.obj has 3");
}

TEST(ObjIo, DifferentFacesAreInputError) {
  TempDir dir;
  write_text(dir.file("Neutral.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  write_text(dir.file("flip.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 3 2\n");
  const std::string what = error_of([&] { keysmith::read_obj_folder(dir.path().string()); });
  EXPECT_NE(what.find("flip.obj: faces differ"), std::string::npos) << what;
}

TEST(ObjIo, NanCoordinateIsInputError) {
  TempDir dir;
  write_text(dir.file("Neutral.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  write_text(dir.file("broken.obj"), "v 0 0 0\nv nan 0 0\nv 0 1 0\n");
  const std::string what = error_of([&] { keysmith::read_obj_folder(dir.path().string()); });
  EXPECT_EQ(what, dir.file("broken.obj") + ": shape 0 'broken' vertex 1 has a non-finite coordinate");
}

TEST(ObjIo, MissingNeutralIsInputError) {
  TempDir dir;
  write_text(dir.file("smile.obj"), "v 0 0 0\n");
  const std::string what = error_of([&] { keysmith::read_obj_folder(dir.path().string()); });
  EXPECT_EQ(what, dir.path().string() + ": no Neutral.obj in the folder");
}

TEST(ObjIo, BadRecordsAreInputErrorsWithLineNumbers) {
  TempDir dir;
  write_text(dir.file("Neutral.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
  EXPECT_NE(error_of([&] {
              keysmith::read_obj_folder(dir.path().string());
            }).find("Neutral.obj: line 4: face index 4 refers to a vertex not defined"),
            std::string::npos);
  write_text(dir.file("Neutral.obj"), "v 0 zero 0\n");
  EXPECT_NE(error_of([&] {
              keysmith::read_obj_folder(dir.path().string());
            }).find("Neutral.obj: line 1: bad coordinate 'zero'"),
            std::string::npos);
  write_text(dir.file("Neutral.obj"), "v 0 0 0\n");
  EXPECT_NE(error_of([&] { keysmith::read_obj_folder(dir.path().string()); }).find("no triangles"), std::string::npos);
}

TEST(ObjIo, UnusableShapeNameIsInputError) {
  TempDir dir;
  BlendshapeSet set = small_set();
  set.names[0] = "a/b";
  const std::string what = error_of([&] { keysmith::write_obj_folder(set, dir.file("out")); });
  EXPECT_NE(what.find("'a/b' is not usable as a file name"), std::string::npos) << what;
}

// ------------------------------------------------------------------ shared checks

TEST(IoValidate, ReportsTheFirstProblem) {
  const BlendshapeSet good = small_set();
  EXPECT_NO_THROW(keysmith::validate_blendshape_set(good, "x.glb"));

  BlendshapeSet short_shape = good;
  short_shape.shapes[2].conservativeResize(99, 3);
  EXPECT_EQ(error_of([&] { keysmith::validate_blendshape_set(short_shape, "x.glb"); }),
            "x.glb: shape 2 'still' has 99 vertices, neutral has 100");

  BlendshapeSet duplicate = good;
  duplicate.names[2] = "fewMoved";
  EXPECT_EQ(error_of([&] { keysmith::validate_blendshape_set(duplicate, "x.glb"); }),
            "x.glb: duplicate target name 'fewMoved' (shapes 0 and 2)");

  BlendshapeSet unnamed = good;
  unnamed.names[1] = "";
  EXPECT_EQ(error_of([&] { keysmith::validate_blendshape_set(unnamed, "x.glb"); }), "x.glb: shape 1 has an empty name");

  BlendshapeSet bad_index = good;
  bad_index.neutral.F(4, 1) = 100;
  EXPECT_EQ(error_of([&] { keysmith::validate_blendshape_set(bad_index, "x.glb"); }),
            "x.glb: triangle 4 references vertex 100, the mesh has 100 vertices");

  BlendshapeSet infinite = good;
  infinite.neutral.V(8, 0) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(error_of([&] { keysmith::validate_blendshape_set(infinite, "x.glb"); }),
            "x.glb: neutral vertex 8 has a non-finite coordinate");

  BlendshapeSet no_triangles = good;
  no_triangles.neutral.F.resize(0, 3);
  EXPECT_EQ(error_of([&] { keysmith::validate_blendshape_set(no_triangles, "x.glb"); }),
            "x.glb: the mesh has no triangles");
}

TEST(IoDispatch, UnknownExtensionAndMissingPath) {
  TempDir dir;
  const std::string ply = dir.file("mesh.ply");
  write_text(ply, "ply\n");
  const std::string what = error_of([&] { keysmith::read_blendshape_set(ply); });
  EXPECT_EQ(what.rfind(ply + ": unknown file type '.ply'", 0), 0u) << what;
  const std::string missing = dir.file("nothing_here");
  EXPECT_EQ(error_of([&] { keysmith::read_blendshape_set(missing); }), missing + ": no such file or folder");
  const std::string missing_glb = dir.file("nothing.glb");
  EXPECT_EQ(error_of([&] { keysmith::read_blendshape_set(missing_glb); }).rfind(missing_glb + ": cannot open file", 0),
            0u);
}
