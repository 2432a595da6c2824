// Region labels painted on a glTF mesh as the vertex attribute `_REGION`: the
// accepted component types, dense and sparse, the errors, and that such a file
// still reads as a blendshape set.
#include <gtest/gtest.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/io/gltf_labels.h"
#include "host/io/regions.h"
#include "tests/support/test_support.h"

namespace fs = std::filesystem;
using keysmith::InputError;
using keysmith::testing::error_of;
using keysmith::testing::TempDir;

namespace {

// The strip of test_regions.cpp: four triangles over six vertices.
Eigen::MatrixXi strip_F() {
  Eigen::MatrixXi F(4, 3);
  F << 0, 1, 2, 1, 3, 2, 2, 3, 4, 3, 5, 4;
  return F;
}

Eigen::MatrixXd strip_V() {
  Eigen::MatrixXd V(6, 3);
  V << 0, 0, 0, 0, 1, 0, 1, 0, 0, 1, 1, 0, 2, 0, 0, 2, 1, 0;
  return V;
}

// Morph target "smile": vertex 5 moves up by 0.25.
Eigen::MatrixXd smile_delta() {
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(6, 3);
  D(5, 2) = 0.25;
  return D;
}

// A one-primitive GLB of the strip with morph target "smile", built with
// tinygltf so that the label accessor can be anything a file may hold.
class PaintedGlb {
 public:
  PaintedGlb() {
    model_.asset.version = "2.0";
    model_.buffers.emplace_back();
    std::vector<float> positions, delta;
    const Eigen::MatrixXd V = strip_V(), D = smile_delta();
    for (Eigen::Index i = 0; i < V.rows(); ++i)
      for (Eigen::Index c = 0; c < 3; ++c) {
        positions.push_back(static_cast<float>(V(i, c)));
        delta.push_back(static_cast<float>(D(i, c)));
      }
    const Eigen::MatrixXi F = strip_F();
    std::vector<std::uint16_t> indices;
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      for (Eigen::Index c = 0; c < 3; ++c) indices.push_back(static_cast<std::uint16_t>(F(f, c)));

    prim_.mode = TINYGLTF_MODE_TRIANGLES;
    constexpr int kFloat = TINYGLTF_COMPONENT_TYPE_FLOAT;
    prim_.attributes["POSITION"] = add_accessor(add_view(positions), kFloat, TINYGLTF_TYPE_VEC3, 6);
    prim_.indices = add_accessor(add_view(indices), TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_SCALAR, 12);
    prim_.targets = {{{"POSITION", add_accessor(add_view(delta), kFloat, TINYGLTF_TYPE_VEC3, 6)}}};
  }

  // Appends `values` as a bufferView, 4-byte aligned.
  template <class T>
  int add_view(const std::vector<T>& values) {
    std::vector<unsigned char>& data = model_.buffers[0].data;
    data.resize((data.size() + 3) / 4 * 4);
    tinygltf::BufferView bv;
    bv.buffer = 0;
    bv.byteOffset = data.size();
    bv.byteLength = values.size() * sizeof(T);
    const auto* bytes = reinterpret_cast<const unsigned char*>(values.data());
    data.insert(data.end(), bytes, bytes + bv.byteLength);
    model_.bufferViews.push_back(bv);
    return static_cast<int>(model_.bufferViews.size() - 1);
  }

  int add_accessor(int view, int component_type, int type, size_t count) {
    tinygltf::Accessor a;
    a.bufferView = view;
    a.componentType = component_type;
    a.type = type;
    a.count = count;
    model_.accessors.push_back(a);
    return static_cast<int>(model_.accessors.size() - 1);
  }

  // Dense `_REGION` labels of `component_type`; returns the accessor.
  template <class T>
  tinygltf::Accessor& paint(const std::vector<T>& labels, int component_type) {
    const int index = add_accessor(add_view(labels), component_type, TINYGLTF_TYPE_SCALAR, labels.size());
    paint_accessor(index);
    return model_.accessors[static_cast<size_t>(index)];
  }

  // `_REGION` is accessor `index`, already added.
  void paint_accessor(int index) { prim_.attributes["_REGION"] = index; }

  // Writes the GLB with its buffer embedded and returns `path`.
  std::string save(const std::string& path) {
    tinygltf::Model model = model_;
    tinygltf::Mesh mesh;
    mesh.primitives = {prim_};
    mesh.weights = {0.0};
    const tinygltf::Value::Array names{tinygltf::Value(std::string("smile"))};
    mesh.extras = tinygltf::Value(tinygltf::Value::Object{{"targetNames", tinygltf::Value(names)}});
    model.meshes = {mesh};
    tinygltf::Node node;
    node.mesh = 0;
    model.nodes = {node};
    model.scenes.emplace_back();
    model.scenes[0].nodes = {0};
    model.defaultScene = 0;
    tinygltf::TinyGLTF writer;
    EXPECT_TRUE(writer.WriteGltfSceneToFile(&model, path, /*embedImages=*/false, /*embedBuffers=*/true,
                                            /*prettyPrint=*/false, /*writeBinary=*/true));
    return path;
  }

  tinygltf::Model& model() { return model_; }

 private:
  tinygltf::Model model_;
  tinygltf::Primitive prim_;
};

Eigen::VectorXi ints(std::initializer_list<int> values) {
  Eigen::VectorXi v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (const int x : values) v(i++) = x;
  return v;
}

}  // namespace

TEST(PaintedRegions, UnsignedShortLabelsBecomeTriangleMajorityRenumbered) {
  // Triangles: (0,1,2) -> 7,7,3: 7; (1,3,2) -> 7,3,3: 3; (2,3,4) -> 3,3,9: 3;
  // (3,5,4) -> 3,9,9: 9. Labels 3 < 7 < 9 become 0, 1, 2.
  TempDir dir;
  PaintedGlb glb;
  glb.paint(std::vector<std::uint16_t>{7, 7, 3, 3, 9, 9}, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
  const std::string path = glb.save(dir.file("painted.glb"));
  const keysmith::Regions r = keysmith::read_regions(path, strip_F(), 6);
  EXPECT_EQ(r.count, 3);
  EXPECT_EQ(r.triangle_region, ints({1, 0, 0, 2}));
  EXPECT_EQ(r.source, "painted labels (_REGION of " + path + ")");
  EXPECT_EQ(keysmith::read_gltf_vertex_labels(path, "_REGION"), ints({7, 7, 3, 3, 9, 9}));
}

TEST(PaintedRegions, FloatLabelsThatAreWholeNumbersAreAccepted) {
  // (3,5,4) -> 0,1,5 all differ: the first vertex's label, 0.
  TempDir dir;
  PaintedGlb glb;
  glb.paint(std::vector<float>{2, 2, 0, 0, 5, 1}, TINYGLTF_COMPONENT_TYPE_FLOAT);
  const keysmith::Regions r = keysmith::read_regions(glb.save(dir.file("painted.glb")), strip_F(), 6);
  EXPECT_EQ(r.count, 2);
  EXPECT_EQ(r.triangle_region, ints({1, 0, 0, 0}));
}

TEST(PaintedRegions, UnsignedByteAndIntLabelsAndUppercaseExtension) {
  TempDir dir;
  PaintedGlb bytes;
  bytes.paint(std::vector<std::uint8_t>{1, 1, 1, 1, 200, 200}, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE);
  EXPECT_EQ(keysmith::read_regions(bytes.save(dir.file("bytes.GLB")), strip_F(), 6).triangle_region,
            ints({0, 0, 0, 1}));
  PaintedGlb words;
  words.paint(std::vector<std::uint32_t>{70000, 70000, 4, 4, 4, 4}, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT);
  EXPECT_EQ(keysmith::read_regions(words.save(dir.file("words.Glb")), strip_F(), 6).triangle_region,
            ints({1, 0, 0, 0}));
}

TEST(PaintedRegions, SparseAccessorWithoutBufferViewIsZerosPlusEntries) {
  // Every vertex 0 except 4 and 5, which are 2: only triangle (3,5,4) is 2.
  TempDir dir;
  PaintedGlb glb;
  const int index = glb.add_accessor(-1, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_TYPE_SCALAR, 6);
  const int indices_view = glb.add_view(std::vector<std::uint8_t>{4, 5});
  const int values_view = glb.add_view(std::vector<std::uint8_t>{2, 2});
  tinygltf::Accessor& a = glb.model().accessors[static_cast<size_t>(index)];
  a.sparse.isSparse = true;
  a.sparse.count = 2;
  a.sparse.indices.bufferView = indices_view;
  a.sparse.indices.byteOffset = 0;
  a.sparse.indices.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
  a.sparse.values.bufferView = values_view;
  a.sparse.values.byteOffset = 0;
  glb.paint_accessor(index);
  const std::string path = dir.file("sparse.glb");
  const keysmith::Regions r = keysmith::read_regions(glb.save(path), strip_F(), 6);
  EXPECT_EQ(r.count, 2);
  EXPECT_EQ(r.triangle_region, ints({0, 0, 0, 1}));
}

TEST(PaintedRegions, FileWithoutRegionAttributeIsInputError) {
  TempDir dir;
  keysmith::BlendshapeSet set;
  set.neutral.V = strip_V();
  set.neutral.F = strip_F();
  set.names = {"smile"};
  set.shapes = {strip_V() + smile_delta()};
  const std::string path = dir.file("plain.glb");
  keysmith::write_glb(set, path);
  EXPECT_EQ(keysmith::read_gltf_vertex_labels(path, "_REGION"), std::nullopt);
  EXPECT_EQ(error_of([&] { keysmith::read_regions(path, strip_F(), 6); }),
            path + ": no _REGION vertex attribute (painted region labels)");
}

TEST(PaintedRegions, LabelCountDifferentFromTargetIsInputError) {
  // Labels painted on another mesh than the target: 6 labels, 7 target vertices.
  TempDir dir;
  PaintedGlb glb;
  glb.paint(std::vector<std::uint16_t>{7, 7, 3, 3, 9, 9}, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
  const std::string path = glb.save(dir.file("painted.glb"));
  EXPECT_EQ(error_of([&] { keysmith::read_regions(path, strip_F(), 7); }),
            path + ": _REGION has 6 labels for 7 target vertices");
}

TEST(PaintedRegions, AccessorCountDifferentFromPositionIsInputError) {
  TempDir dir;
  PaintedGlb glb;
  glb.paint(std::vector<std::uint16_t>{7, 7, 3, 3, 9}, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
  const std::string path = glb.save(dir.file("short.glb"));
  EXPECT_EQ(error_of([&] { keysmith::read_regions(path, strip_F(), 6); }),
            path + ": _REGION has 5 elements, POSITION has 6");
}

TEST(PaintedRegions, NonIntegerOrNegativeFloatLabelIsInputErrorNamingTheVertex) {
  TempDir dir;
  PaintedGlb fraction;
  fraction.paint(std::vector<float>{0, 1, 2, 1.5f, 0, 0}, TINYGLTF_COMPONENT_TYPE_FLOAT);
  const std::string a = fraction.save(dir.file("fraction.glb"));
  EXPECT_EQ(error_of([&] { keysmith::read_regions(a, strip_F(), 6); }),
            a + ": _REGION vertex 3 has label 1.5, not a whole number in 0..2147483647");
  PaintedGlb negative;
  negative.paint(std::vector<float>{0, 1, 2, 3, 4, -1}, TINYGLTF_COMPONENT_TYPE_FLOAT);
  const std::string b = negative.save(dir.file("negative.glb"));
  EXPECT_EQ(error_of([&] { keysmith::read_regions(b, strip_F(), 6); }),
            b + ": _REGION vertex 5 has label -1, not a whole number in 0..2147483647");
}

TEST(PaintedRegions, NormalizedOrSignedAccessorIsInputError) {
  TempDir dir;
  PaintedGlb normalized;
  normalized.paint(std::vector<std::uint8_t>{0, 0, 255, 255, 0, 0}, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE).normalized =
      true;
  const std::string a = normalized.save(dir.file("normalized.glb"));
  EXPECT_EQ(error_of([&] { keysmith::read_regions(a, strip_F(), 6); }),
            a + ": _REGION is normalized; labels must be plain integers");
  PaintedGlb signed_short;
  signed_short.paint(std::vector<std::int16_t>{0, 0, 1, 1, 0, 0}, TINYGLTF_COMPONENT_TYPE_SHORT);
  const std::string b = signed_short.save(dir.file("signed.glb"));
  EXPECT_EQ(error_of([&] { keysmith::read_regions(b, strip_F(), 6); }),
            b + ": _REGION is not an unsigned byte/short/int or float SCALAR accessor");
}

TEST(PaintedRegions, TargetWithRegionAttributeStillReadsAsBlendshapeSet) {
  TempDir dir;
  PaintedGlb glb;
  glb.paint(std::vector<std::uint16_t>{7, 7, 3, 3, 9, 9}, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
  const keysmith::BlendshapeSet set = keysmith::read_blendshape_set(glb.save(dir.file("target.glb")));
  EXPECT_EQ(set.neutral.V, strip_V());
  EXPECT_EQ(set.neutral.F, strip_F());
  EXPECT_EQ(set.names, std::vector<std::string>{"smile"});
  ASSERT_EQ(set.shapes.size(), 1u);
  EXPECT_EQ(set.shapes[0], strip_V() + smile_delta());
}
