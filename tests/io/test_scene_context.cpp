// A glTF file's context kept from target to output (scene_context.h): node
// and mesh names, extras and the node's transform applied on read and
// written back, so an object comes back where and as large as it was; the
// choice among several meshes (--source-mesh / --target-mesh).
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <functional>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/io/glb_writer.h"
#include "host/io/shape_source.h"
#include "tests/io/gltf_builder.h"
#include "tests/io/gltf_validator.h"
#include "tests/io/io_test_sets.h"
#include "tests/support/test_support.h"

namespace ks = keysmith;
using json = nlohmann::json;
using ks::testing::edit_json;
using ks::testing::error_of;
using ks::testing::json_of;
using ks::testing::TempDir;

namespace {

// small_set written, then given a node that scales by 0.01 and lifts by 1.6
// (a Blender object in centimetres placed on a body), names and extras.
std::string transformed_file(TempDir& dir, const std::string& name) {
  const std::string glb = dir.file(name);
  ks::write_glb(ks::testing::small_set(), glb);
  edit_json(glb, [](json& j) {
    j["nodes"][0] = {{"mesh", 0}, {"name", "Head"}, {"scale", {0.01, 0.01, 0.01}}, {"translation", {0.0, 1.6, 0.0}}};
    j["meshes"][0]["name"] = "HeadMesh";
    j["meshes"][0]["extras"]["rig"] = "v2";
    j["asset"]["extras"] = {{"units", "metres"}, {"licence", "CC0"}};
  });
  return glb;
}

}  // namespace

// Read: the node's transform is applied to the neutral and to every shape.
// Written back: the same node (name, the transform as the file spelled it),
// mesh name and extras beside targetNames, asset.extras, and the positions
// stored in the mesh's own coordinates, as they were.
TEST(SceneContext, NodeTransformIsAppliedOnReadAndWrittenBack) {
  TempDir dir;
  const std::string in = transformed_file(dir, "in.glb");
  const ks::BlendshapeSet local = ks::read_gltf(in);  // through the transform
  const ks::BlendshapeSet raw = ks::testing::small_set();
  const Eigen::RowVector3d lift(0.0, 1.6, 0.0);
  for (Eigen::Index v = 0; v < raw.neutral.V.rows(); ++v) {
    const Eigen::RowVector3d stored = raw.neutral.V.row(v).cast<float>().cast<double>();
    EXPECT_LT((local.neutral.V.row(v) - (0.01 * stored + lift)).norm(), 1e-12) << v;
  }
  const std::unique_ptr<ks::ShapeSource> source = ks::open_shape_source(in);
  ASSERT_NE(source->scene(), nullptr);
  const ks::SceneContext& scene = *source->scene();
  EXPECT_EQ(scene.node_name, "Head");
  EXPECT_EQ(scene.mesh_name, "HeadMesh");
  EXPECT_EQ(json::parse(scene.mesh_extras), json({{"rig", "v2"}}));
  EXPECT_TRUE(scene.note.empty());

  ks::GlbWriter::Storage storage;
  storage.scene = scene;
  ks::GlbWriter writer(dir.file("out.glb"), source->neutral(), storage);
  for (int k = 0; k < source->shape_count(); ++k) writer.add(source->names()[static_cast<size_t>(k)], source->shape(k));
  writer.finish();

  const json j = json_of(dir.file("out.glb"));
  EXPECT_EQ(j["nodes"][0],
            json({{"mesh", 0}, {"name", "Head"}, {"scale", {0.01, 0.01, 0.01}}, {"translation", {0.0, 1.6, 0.0}}}));
  EXPECT_EQ(j["meshes"][0]["name"], "HeadMesh");
  EXPECT_EQ(j["meshes"][0]["extras"]["rig"], "v2");
  EXPECT_EQ(j["meshes"][0]["extras"]["targetNames"], json(source->names()));
  EXPECT_EQ(j["asset"]["extras"], json({{"units", "metres"}, {"licence", "CC0"}}));
  // Stored as it was: the mesh's own coordinates, to float32 precision.
  const std::unique_ptr<ks::ShapeSource> out = ks::open_shape_source(dir.file("out.glb"));
  const double diagonal = ks::bounding_box_diagonal(source->neutral().V);
  EXPECT_LT((out->neutral().V - source->neutral().V).cwiseAbs().maxCoeff(), 1e-6 * diagonal);
  for (int k = 0; k < out->shape_count(); ++k)
    EXPECT_LT((out->shape(k) - source->shape(k)).cwiseAbs().maxCoeff(), 1e-6 * diagonal) << k;
  if (ks::testing::validator_missing().empty()) ks::testing::expect_valid_glb(dir.file("out.glb"));
}

// A parent that moves the node too: the whole transform is applied and
// written back as one matrix. A transform that flattens the mesh is refused.
TEST(SceneContext, ParentTransformsComposeAndAFlatteningOneIsRefused) {
  TempDir dir;
  const std::string glb = dir.file("parented.glb");
  ks::write_glb(ks::testing::small_set(), glb);
  edit_json(glb, [](json& j) {
    j["nodes"] = {{{"name", "Body"}, {"translation", {1.0, 2.0, 3.0}}, {"children", {1}}},
                  {{"name", "Face"}, {"mesh", 0}, {"scale", {2.0, 2.0, 2.0}}}};
    j["scenes"][0]["nodes"] = {0};
  });
  const std::unique_ptr<ks::ShapeSource> source = ks::open_shape_source(glb);
  const Eigen::RowVector3d v0 = ks::testing::small_set().neutral.V.row(0).cast<float>().cast<double>();
  EXPECT_LT((source->neutral().V.row(0) - (2.0 * v0 + Eigen::RowVector3d(1.0, 2.0, 3.0))).norm(), 1e-12);
  EXPECT_EQ(json::parse(source->scene()->transform_json),
            json({{"matrix", {2.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 1.0, 2.0, 3.0, 1.0}}}));

  const std::string flat = dir.file("flat.glb");
  ks::write_glb(ks::testing::small_set(), flat);
  edit_json(flat, [](json& j) { j["nodes"][0]["scale"] = {1.0, 0.0, 1.0}; });
  const std::string message = error_of([&] { ks::open_shape_source(flat); });
  EXPECT_NE(message.find("has a transform that flattens the mesh"), std::string::npos) << message;
}

// Several meshes: the only one with morph targets is read, and a note says
// so; two with morph targets are refused with their names until one is
// chosen, by its mesh or node name, Blender's ".001" copies matching too.
TEST(SceneContext, SeveralMeshesAreChosenByNameOrRefused) {
  TempDir dir;
  const std::string glb = dir.file("two.glb");
  ks::write_glb(ks::testing::small_set(), glb);
  edit_json(glb, [](json& j) {
    json eyes = j["meshes"][0];
    eyes["name"] = "Eyes";
    eyes["primitives"][0].erase("targets");
    eyes.erase("weights");
    eyes["extras"].erase("targetNames");
    j["meshes"] = {eyes, j["meshes"][0]};
    j["meshes"][1]["name"] = "Face.001";
    j["nodes"] = {{{"mesh", 0}, {"name", "EyesNode"}}, {{"mesh", 1}, {"name", "FaceNode"}}};
    j["scenes"][0]["nodes"] = {0, 1};
  });
  const std::unique_ptr<ks::ShapeSource> chosen = ks::open_shape_source(glb);
  EXPECT_EQ(chosen->scene()->mesh_name, "Face.001");
  EXPECT_EQ(chosen->shape_count(), 3);
  EXPECT_NE(chosen->scene()->note.find("read 'Face.001', the only one with morph targets"), std::string::npos)
      << chosen->scene()->note;
  EXPECT_EQ(ks::open_shape_source(glb, "Eyes")->shape_count(), 0);
  EXPECT_EQ(ks::open_shape_source(glb, "EyesNode")->scene()->mesh_name, "Eyes");
  EXPECT_EQ(ks::open_shape_source(glb, "Face")->scene()->mesh_name, "Face.001");  // Blender's copy name
  EXPECT_EQ(error_of([&] { ks::open_shape_source(glb, "Teeth"); }),
            glb + ": has no mesh called 'Teeth' (its meshes: Eyes, Face.001)");

  edit_json(glb, [](json& j) {
    j["meshes"][0] = j["meshes"][1];
    j["meshes"][0]["name"] = "Face2";
  });
  EXPECT_EQ(error_of([&] { ks::open_shape_source(glb); }),
            glb + ": has 2 meshes (Face2, Face.001): choose one with --source-mesh or --target-mesh NAME");
  EXPECT_EQ(ks::open_shape_source(glb, "Face2")->scene()->node_name, "EyesNode");
}
