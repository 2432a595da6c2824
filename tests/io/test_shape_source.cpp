// Shape sources: the lazy glTF source against read_gltf and against an
// independent tinygltf decoding (dense, sparse, strided, several primitives,
// .glb, .gltf with an external .bin or a data: URI), a bad morph target that
// fails only its own shape, concurrent reads, and the OBJ folder and
// in-memory sources.
#include <gtest/gtest.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/io/shape_source.h"
#include "tests/io/gltf_builder.h"
#include "tests/io/io_test_sets.h"
#include "tests/support/test_support.h"

namespace fs = std::filesystem;
using keysmith::BlendshapeSet;
using keysmith::ShapeSource;
using keysmith::testing::error_of;
using keysmith::testing::small_set;
using keysmith::testing::TempDir;

namespace {

const std::string kExample = KEYSMITH_SOURCE_DIR "/examples/ict_face";

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

tinygltf::Model load_model(const std::string& path) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  const bool ok = ends_with(path, ".glb") ? loader.LoadBinaryFromFile(&model, &err, &warn, path)
                                          : loader.LoadASCIIFromFile(&model, &err, &warn, path);
  EXPECT_TRUE(ok) << err;
  return model;
}

// Accessor `index` decoded straight from tinygltf's in-memory buffers.
std::vector<double> tinygltf_values(const tinygltf::Model& m, int index) {
  const tinygltf::Accessor& a = m.accessors.at(static_cast<size_t>(index));
  const int components = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(a.type));
  const auto value = [](const unsigned char* p, int type) -> double {
    switch (type) {
      case TINYGLTF_COMPONENT_TYPE_FLOAT: {
        float f;
        std::memcpy(&f, p, 4);
        return f;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
        std::uint32_t u;
        std::memcpy(&u, p, 4);
        return u;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        std::uint16_t u;
        std::memcpy(&u, p, 2);
        return u;
      }
      default: return *p;
    }
  };
  const auto size = static_cast<size_t>(tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(a.componentType)));
  std::vector<double> out(a.count * static_cast<size_t>(components), 0.0);
  if (a.bufferView >= 0) {
    const tinygltf::BufferView& bv = m.bufferViews.at(static_cast<size_t>(a.bufferView));
    const auto stride = static_cast<size_t>(a.ByteStride(bv));
    const unsigned char* base = m.buffers.at(static_cast<size_t>(bv.buffer)).data.data() + bv.byteOffset + a.byteOffset;
    for (size_t i = 0; i < a.count; ++i)
      for (size_t c = 0; c < static_cast<size_t>(components); ++c)
        out[i * components + c] = value(base + i * stride + c * size, a.componentType);
  }
  if (a.sparse.isSparse) {
    const tinygltf::BufferView& iv = m.bufferViews.at(static_cast<size_t>(a.sparse.indices.bufferView));
    const tinygltf::BufferView& vv = m.bufferViews.at(static_cast<size_t>(a.sparse.values.bufferView));
    const unsigned char* indices = m.buffers.at(static_cast<size_t>(iv.buffer)).data.data() + iv.byteOffset +
                                   static_cast<size_t>(a.sparse.indices.byteOffset);
    const unsigned char* values = m.buffers.at(static_cast<size_t>(vv.buffer)).data.data() + vv.byteOffset +
                                  static_cast<size_t>(a.sparse.values.byteOffset);
    const auto index_size = static_cast<size_t>(
        tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(a.sparse.indices.componentType)));
    for (size_t j = 0; j < static_cast<size_t>(a.sparse.count); ++j) {
      const auto element = static_cast<size_t>(value(indices + j * index_size, a.sparse.indices.componentType));
      for (size_t c = 0; c < static_cast<size_t>(components); ++c)
        out[element * components + c] = value(values + (j * components + c) * size, a.componentType);
    }
  }
  return out;
}

// The set a glTF file holds, decoded independently of keysmith's reader:
// tinygltf loads the buffers, this concatenates the primitives.
BlendshapeSet tinygltf_reference(const std::string& path) {
  const tinygltf::Model m = load_model(path);
  const tinygltf::Mesh& mesh = m.meshes.at(0);
  BlendshapeSet set;
  const size_t targets = mesh.primitives.at(0).targets.size();
  const tinygltf::Value* names = nullptr;
  if (mesh.extras.Has("targetNames"))
    names = &mesh.extras.Get("targetNames");
  else if (mesh.primitives[0].extras.Has("targetNames"))
    names = &mesh.primitives[0].extras.Get("targetNames");
  for (size_t k = 0; k < targets; ++k)
    set.names.push_back(names ? names->Get(static_cast<int>(k)).Get<std::string>() : "target_" + std::to_string(k));

  std::vector<double> V;
  std::vector<int> F;
  std::vector<std::vector<double>> shapes(targets);
  for (const tinygltf::Primitive& prim : mesh.primitives) {
    const std::vector<double> positions = tinygltf_values(m, prim.attributes.at("POSITION"));
    const int first = static_cast<int>(V.size() / 3);
    if (prim.indices >= 0)
      for (const double i : tinygltf_values(m, prim.indices)) F.push_back(first + static_cast<int>(i));
    else
      for (size_t i = 0; i < positions.size() / 3; ++i) F.push_back(first + static_cast<int>(i));
    for (size_t k = 0; k < targets; ++k) {
      const auto it = prim.targets[k].find("POSITION");
      const std::vector<double> delta =
          it == prim.targets[k].end() ? std::vector<double>(positions.size(), 0.0) : tinygltf_values(m, it->second);
      for (size_t i = 0; i < positions.size(); ++i) shapes[k].push_back(positions[i] + delta[i]);
    }
    V.insert(V.end(), positions.begin(), positions.end());
  }
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
  set.neutral.V = Eigen::Map<const RowMajor>(V.data(), static_cast<Eigen::Index>(V.size() / 3), 3);
  set.neutral.F = Eigen::Map<const Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>>(
      F.data(), static_cast<Eigen::Index>(F.size() / 3), 3);
  for (const std::vector<double>& S : shapes)
    set.shapes.push_back(Eigen::Map<const RowMajor>(S.data(), static_cast<Eigen::Index>(S.size() / 3), 3));
  return set;
}

// Exact equality: the same doubles, not merely close ones.
void expect_source_is(const ShapeSource& source, const BlendshapeSet& set) {
  ASSERT_EQ(source.names(), set.names) << source.path();
  EXPECT_EQ(source.neutral().V, set.neutral.V) << source.path();
  EXPECT_EQ(source.neutral().F, set.neutral.F) << source.path();
  for (int k = 0; k < source.shape_count(); ++k)
    EXPECT_EQ(source.shape(k), set.shapes[static_cast<size_t>(k)]) << source.path() << " shape " << k;
}

void expect_lazy_equals_eager(const std::string& path) {
  SCOPED_TRACE(path);
  const std::unique_ptr<ShapeSource> source = keysmith::open_shape_source(path);
  expect_source_is(*source, keysmith::read_gltf(path));
  expect_source_is(*source, tinygltf_reference(path));
}

void save(const tinygltf::Model& model, const std::string& path, bool embed_buffers, bool binary) {
  tinygltf::TinyGLTF writer;
  ASSERT_TRUE(writer.WriteGltfSceneToFile(&model, path, false, embed_buffers, false, binary));
}

// Two primitives with what write_glb never writes: interleaved positions, an
// accessor byteOffset, uint8 indices, a primitive without indices, a sparse
// accessor over a bufferView and one without, a target without POSITION.
tinygltf::Model two_primitive_model() {
  keysmith::testing::GltfBuilder b;
  tinygltf::Model& model = b.model;
  constexpr int kFloat = TINYGLTF_COMPONENT_TYPE_FLOAT, kVec3 = TINYGLTF_TYPE_VEC3;

  const float interleaved[] = {0, 0, 0, 9, 9, 9, 1, 0, 0, 9, 9, 9, 1, 1, 0, 9, 9, 9, 0, 1, 0.25f, 9, 9, 9};
  const int p0_pos = b.add_accessor(b.add_view(interleaved, sizeof interleaved, 24), 0, kFloat, kVec3, 4);
  const std::uint8_t quad[] = {0, 1, 2, 0, 2, 3};
  const int p0_idx = b.add_accessor(b.add_view(quad, sizeof quad, 0), 0, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                                    TINYGLTF_TYPE_SCALAR, 6);
  const float half[12] = {0.5f, 0.5f, 0.5f, 0.5f, -0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.125f, 0.5f};
  const int p0_t0 = b.add_accessor(b.add_view(half, sizeof half, 0), 0, kFloat, kVec3, 4);
  const std::uint8_t t0_index[] = {2};
  const float t0_value[] = {1, 2, 3};
  b.make_sparse(p0_t0, t0_index, sizeof t0_index, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, t0_value, 1);
  const int p0_t1 = b.add_accessor(-1, 0, kFloat, kVec3, 4);
  const std::uint32_t t1_index[] = {1, 3};
  const float t1_value[] = {0, 0, -1, 0.5f, 0, 0};
  b.make_sparse(p0_t1, t1_index, sizeof t1_index, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, t1_value, 2);

  const float tri[] = {7, 7, 7, 2, 0, 0, 3, 0, 0, 2, 1, 0};
  const int p1_pos = b.add_accessor(b.add_view(tri, sizeof tri, 0), 12, kFloat, kVec3, 3);
  const std::uint16_t t2_index[] = {0, 2};
  const float t2_value[] = {1, 0, 0, 0, 1, 0};
  const int p1_t1 = b.add_accessor(-1, 0, kFloat, kVec3, 3);
  b.make_sparse(p1_t1, t2_index, sizeof t2_index, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, t2_value, 2);

  tinygltf::Primitive p0, p1;
  p0.mode = p1.mode = TINYGLTF_MODE_TRIANGLES;
  p0.attributes["POSITION"] = p0_pos;
  p0.indices = p0_idx;
  p0.targets = {{{"POSITION", p0_t0}}, {{"POSITION", p0_t1}}};
  p1.attributes["POSITION"] = p1_pos;
  // Target 0 of primitive 1 morphs normals only: it keeps the neutral's positions.
  p1.targets = {{{"NORMAL", p1_pos}}, {{"POSITION", p1_t1}}};
  tinygltf::Mesh mesh;
  mesh.primitives = {p0, p1};
  mesh.extras = tinygltf::Value(tinygltf::Value::Object{
      {"targetNames", tinygltf::Value(tinygltf::Value::Array{tinygltf::Value(std::string("up")),
                                                             tinygltf::Value(std::string("down"))})}});
  model.meshes.push_back(mesh);
  tinygltf::Node node;
  node.mesh = 0;
  model.nodes.push_back(node);
  model.scenes.emplace_back();
  model.scenes[0].nodes = {0};
  model.defaultScene = 0;
  return model;
}

// Offset of the first byte of accessor `index`'s bufferView data in the GLB at `path`.
std::uint64_t glb_data_offset(const std::string& path, int index) {
  const tinygltf::Model m = load_model(path);
  const tinygltf::Accessor& a = m.accessors.at(static_cast<size_t>(index));
  const tinygltf::BufferView& bv = m.bufferViews.at(static_cast<size_t>(a.bufferView));
  std::ifstream in(path, std::ios::binary);
  std::uint32_t json_length = 0;
  in.seekg(12);
  in.read(reinterpret_cast<char*>(&json_length), 4);
  return 20 + json_length + 8 + bv.byteOffset + a.byteOffset;
}

void overwrite_float(const std::string& path, std::uint64_t offset, float value) {
  std::fstream file(path, std::ios::in | std::ios::out | std::ios::binary);
  file.seekp(static_cast<std::streamoff>(offset));
  file.write(reinterpret_cast<const char*>(&value), sizeof value);
}

int position_accessor(const std::string& path, int target) {
  return load_model(path).meshes[0].primitives[0].targets.at(static_cast<size_t>(target)).at("POSITION");
}

}  // namespace

TEST(ShapeSource, BundledExampleMatchesReadGltfAndTinygltfExactly) {
  for (const char* file : {"source.glb", "target.glb", "reference.glb"})
    expect_lazy_equals_eager(kExample + "/" + file);
}

TEST(ShapeSource, DenseAndSparseTargetsFromWriteGlb) {
  TempDir dir;
  const std::string glb = dir.file("small.glb");
  keysmith::write_glb(small_set(), glb);
  expect_lazy_equals_eager(glb);
}

TEST(ShapeSource, SeveralPrimitivesInGlbAndInGltfWithExternalOrEmbeddedBuffer) {
  TempDir dir;
  const tinygltf::Model model = two_primitive_model();
  const std::string glb = dir.file("two.glb"), external = dir.file("two.gltf"), embedded = dir.file("inline.gltf");
  save(model, glb, true, true);
  save(model, external, false, false);
  save(model, embedded, true, false);
  ASSERT_TRUE(fs::exists(dir.file("two.bin")));
  for (const std::string& path : {glb, external, embedded}) expect_lazy_equals_eager(path);

  // The numbers themselves, so that the comparisons above are not of two
  // equal mistakes: primitive 1's vertices follow primitive 0's.
  const std::unique_ptr<ShapeSource> source = keysmith::open_shape_source(external);
  ASSERT_EQ(source->vertex_count(), 7);
  ASSERT_EQ(source->triangle_count(), 3);
  EXPECT_EQ(source->neutral().F.row(2), Eigen::RowVector3i(4, 5, 6));
  EXPECT_EQ(source->shape(0).row(2), Eigen::RowVector3d(2, 3, 3));       // (1, 1, 0) + sparse (1, 2, 3)
  EXPECT_EQ(source->shape(0).row(4), Eigen::RowVector3d(2, 0, 0));       // no POSITION delta
  EXPECT_EQ(source->shape(1).row(3), Eigen::RowVector3d(0.5, 1, 0.25));  // zeros + sparse (0.5, 0, 0)
  EXPECT_EQ(source->shape(1).row(6), Eigen::RowVector3d(2, 2, 0));
}

TEST(ShapeSource, ReadsEachShapeFromTheFileWhenAskedForIt) {
  TempDir dir;
  const std::string glb = dir.file("small.glb");
  keysmith::write_glb(small_set(), glb);
  const std::unique_ptr<ShapeSource> source = keysmith::open_shape_source(glb);
  // Changed in place after open: the source did not keep a copy.
  const std::uint64_t offset = glb_data_offset(glb, position_accessor(glb, 1));
  overwrite_float(glb, offset + 12 * 7 + 4, 0.75f);
  EXPECT_EQ(source->shape(1)(7, 1), source->neutral().V(7, 1) + 0.75);
}

TEST(ShapeSource, NonFiniteDeltaFailsOnlyItsShapeNamingIt) {
  TempDir dir;
  const BlendshapeSet set = small_set();
  const std::string glb = dir.file("nan_delta.glb");
  keysmith::write_glb(set, glb);
  overwrite_float(glb, glb_data_offset(glb, position_accessor(glb, 1)) + 12 * 7 + 4,
                  std::numeric_limits<float>::quiet_NaN());

  const std::unique_ptr<ShapeSource> source = keysmith::open_shape_source(glb);
  ASSERT_EQ(source->shape_count(), 3);
  EXPECT_EQ(error_of([&] { source->shape(1); }), glb + ": shape 1 'allMoved' vertex 7 has a non-finite coordinate");
  const BlendshapeSet expected = tinygltf_reference(dir.file("nan_delta.glb"));
  EXPECT_EQ(source->shape(0), expected.shapes[0]);
  EXPECT_EQ(source->shape(2), expected.shapes[2]);
  // The whole-set reader refuses the file with the same message.
  EXPECT_EQ(error_of([&] { keysmith::read_gltf(glb); }),
            glb + ": shape 1 'allMoved' vertex 7 has a non-finite coordinate");
}

TEST(ShapeSource, OutOfRangeSparseIndexFailsOnlyItsShapeNamingIt) {
  TempDir dir;
  const std::string glb = dir.file("sparse_range.glb");
  keysmith::write_glb(small_set(), glb);
  tinygltf::Model model = load_model(glb);
  const auto& few = model.accessors[static_cast<size_t>(model.meshes[0].primitives[0].targets[0].at("POSITION"))];
  const auto& view = model.bufferViews[static_cast<size_t>(few.sparse.indices.bufferView)];
  const std::uint16_t beyond = 100;
  std::memcpy(model.buffers[0].data.data() + view.byteOffset + 2, &beyond, sizeof beyond);
  save(model, glb, true, true);

  const std::unique_ptr<ShapeSource> source = keysmith::open_shape_source(glb);
  const std::string what = error_of([&] { source->shape(0); });
  EXPECT_EQ(what.rfind(glb + ": accessor ", 0), 0u) << what;
  EXPECT_NE(what.find("sparse index 100 is out of range (count 100)"), std::string::npos) << what;
  EXPECT_NE(what.find("morph target 0 'fewMoved'"), std::string::npos) << what;
  EXPECT_NO_THROW(source->shape(1));
  EXPECT_NO_THROW(source->shape(2));
}

TEST(ShapeSource, FileCutShortAfterOpenIsInputErrorNamingTheShape) {
  TempDir dir;
  const std::string glb = dir.file("small.glb");
  keysmith::write_glb(small_set(), glb);
  const std::unique_ptr<ShapeSource> source = keysmith::open_shape_source(glb);
  fs::resize_file(glb, 1000);
  const std::string what = error_of([&] { source->shape(1); });
  EXPECT_EQ(what.rfind(glb + ": cannot read ", 0), 0u) << what;
  EXPECT_NE(what.find("morph target 1 'allMoved'"), std::string::npos) << what;
}

TEST(ShapeSource, StructuralProblemsAreFoundWhenOpened) {
  TempDir dir;
  const std::string glb = dir.file("ok.glb");
  keysmith::write_glb(small_set(), glb);
  tinygltf::Model model = load_model(glb);
  model.accessors[static_cast<size_t>(model.meshes[0].primitives[0].targets[1].at("POSITION"))].count -= 1;
  const std::string bad = dir.file("short.glb");
  save(model, bad, true, true);
  EXPECT_EQ(error_of([&] { keysmith::open_shape_source(bad); }),
            bad + ": morph target 1 'allMoved' has 99 vertices, neutral has 100");

  // A morph target's bytes beyond its buffer's end: refused at open, before
  // any shape is read.
  tinygltf::Model past = load_model(glb);
  const int dense = past.meshes[0].primitives[0].targets[1].at("POSITION");
  past.accessors[static_cast<size_t>(dense)].byteOffset = 4;
  const std::string beyond = dir.file("beyond.glb");
  save(past, beyond, true, true);
  const std::string what = error_of([&] { keysmith::open_shape_source(beyond); });
  EXPECT_NE(what.find("reads past the end of bufferView"), std::string::npos) << what;
}

TEST(ShapeSource, ConcurrentReadsGiveTheSameData) {
  const std::unique_ptr<ShapeSource> source = keysmith::open_shape_source(kExample + "/source.glb");
  std::vector<Eigen::MatrixXd> expected;
  for (int k = 0; k < source->shape_count(); ++k) expected.push_back(source->shape(k));
  // Two threads over all shapes in opposite orders, several rounds, so that
  // equal and different shapes are read at the same time.
  std::vector<int> mismatches(2, 0);
  const auto reader = [&](int t) {
    for (int round = 0; round < 4; ++round)
      for (int j = 0; j < source->shape_count(); ++j) {
        const int k = t == 0 ? j : source->shape_count() - 1 - j;
        if (source->shape(k) != expected[static_cast<size_t>(k)]) ++mismatches[static_cast<size_t>(t)];
      }
  };
  std::thread a(reader, 0), b(reader, 1);
  a.join();
  b.join();
  EXPECT_EQ(mismatches, (std::vector<int>{0, 0}));
}

TEST(ShapeSource, IndexOutOfRangeIsMisuse) {
  const std::unique_ptr<ShapeSource> source = keysmith::open_shape_source(kExample + "/target.glb");
  EXPECT_THROW(source->shape(-1), std::out_of_range);
  EXPECT_THROW(source->shape(source->shape_count()), std::out_of_range);
  EXPECT_EQ(source->find("jawOpen"), 0);
  EXPECT_EQ(source->find("noSuchShape"), -1);
}

TEST(ShapeSource, ObjFolderReadsEachFileWhenAsked) {
  TempDir dir;
  const std::string folder = dir.file("set");
  keysmith::write_obj_folder(small_set(), folder);
  const std::unique_ptr<ShapeSource> source = keysmith::open_shape_source(folder);
  expect_source_is(*source, keysmith::read_obj_folder(folder));
  // A broken expression file fails its own shape only.
  std::ofstream(folder + "/fewMoved.obj") << "v 0 0 0\n";
  EXPECT_EQ(error_of([&] { source->shape(source->find("fewMoved")); }),
            folder + "/fewMoved.obj: has 1 vertices, Neutral.obj has 100");
  EXPECT_NO_THROW(source->shape(source->find("still")));
}

TEST(ShapeSource, MemorySourceChecksTheNeutralNowAndEachShapeWhenRead) {
  BlendshapeSet set = small_set();
  set.shapes[1](4, 0) = std::numeric_limits<double>::infinity();
  const std::unique_ptr<ShapeSource> source = keysmith::memory_shape_source(set, "mem.glb");
  EXPECT_EQ(source->shape(0), set.shapes[0]);
  EXPECT_EQ(error_of([&] { source->shape(1); }), "mem.glb: shape 1 'allMoved' vertex 4 has a non-finite coordinate");

  BlendshapeSet duplicate = small_set();
  duplicate.names[2] = "fewMoved";
  EXPECT_EQ(error_of([&] { keysmith::memory_shape_source(duplicate, "mem.glb"); }),
            "mem.glb: duplicate target name 'fewMoved' (shapes 0 and 2)");
}

TEST(ShapeSource, DispatchNamesTheProblem) {
  TempDir dir;
  const std::string ply = dir.file("mesh.ply");
  std::ofstream(ply) << "ply\n";
  EXPECT_EQ(error_of([&] { keysmith::open_shape_source(ply); }).rfind(ply + ": unknown file type '.ply'", 0), 0u);
  EXPECT_EQ(error_of([&] { keysmith::open_shape_source(dir.file("none")); }),
            dir.file("none") + ": no such file or folder");
  EXPECT_EQ(error_of([&] { keysmith::open_shape_source(dir.file("none.glb")); }),
            dir.file("none.glb") + ": cannot open file: No such file or directory");
}

// A capture sequence's frames in an OBJ folder come in frame order, padded or
// not: frame_2 before frame_10.
TEST(ShapeSource, ObjFolderFramesInNaturalOrder) {
  keysmith::testing::TempDir dir;
  keysmith::BlendshapeSet set;
  set.neutral = keysmith::testing::grid(3, 3, 0.1);
  for (const char* name : {"frame_10", "frame_2", "frame_1", "take2_frame_003", "take10_frame_001", "Frame"}) {
    set.names.push_back(name);
    set.shapes.push_back(set.neutral.V);
  }
  keysmith::write_obj_folder(set, dir.file("seq"));
  const auto source = keysmith::open_shape_source(dir.file("seq"));
  EXPECT_EQ(source->names(), (std::vector<std::string>{"Frame", "frame_1", "frame_2", "frame_10", "take2_frame_003",
                                                       "take10_frame_001"}));
}
