// Builds the bundled example in examples/ict_face from data/ict:
// the ICT-FaceKit narrow face area (vertices 0..6705, the same cut as
// ict_face.glb) of two characters with the same topology.
//   source.glb     identity 000's neutral and 20 expressions
//   target.glb     the generic neutral and the 5 "artist" training examples
//   reference.glb  the generic neutral and all 20 expressions (ICT's own
//                  shapes: the ground truth that held-out results are scored on)
// Usage: make_example SHARED_DATA_DIR OUT_DIR
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "host/core/errors.h"
#include "host/io/blendshape_io.h"

namespace ks = keysmith;

namespace {

constexpr int kFaceVertices = 6706;  // ICT's narrow face area, README of the data

const std::vector<std::string> kTraining = {"jawOpen", "eyeBlink_L", "mouthSmile_L", "mouthPucker", "browInnerUp_L"};
const std::vector<std::string> kHeldOut = {"browDown_L",     "browOuterUp_R", "cheekSquint_L",    "eyeBlink_R",
                                           "eyeSquint_L",    "eyeWide_R",     "jawLeft",          "mouthClose",
                                           "mouthFrown_L",   "mouthFunnel",   "mouthLowerDown_R", "mouthSmile_R",
                                           "mouthStretch_L", "noseSneer_L",   "mouthRollLower"};

ks::BlendshapeSet cut(const ks::BlendshapeSet& full, const std::vector<std::string>& names) {
  ks::BlendshapeSet out;
  out.neutral.V = full.neutral.V.topRows(kFaceVertices);
  std::vector<int> keep;
  for (int i = 0; i < full.triangle_count(); ++i)
    if (full.neutral.F.row(i).maxCoeff() < kFaceVertices) keep.push_back(i);
  out.neutral.F.resize(static_cast<Eigen::Index>(keep.size()), 3);
  for (size_t r = 0; r < keep.size(); ++r)
    out.neutral.F.row(static_cast<Eigen::Index>(r)) = full.neutral.F.row(keep[r]);
  for (const std::string& name : names) {
    const int k = full.find(name);
    if (k < 0) throw ks::InputError("no shape '" + name + "'");
    out.names.push_back(name);
    out.shapes.push_back(full.shapes[static_cast<size_t>(k)].topRows(kFaceVertices));
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  constexpr const char* usage =
      "usage: make_example SHARED_DATA_DIR OUT_DIR\n"
      "Cuts the bundled example (ICT face: source, 5-example target, reference) from\n"
      "ICT-FaceKit's files in SHARED_DATA_DIR/ict and writes it to OUT_DIR.\n";
  if (argc == 2 && (std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h")) {
    std::fputs(usage, stdout);
    return 0;
  }
  if (argc != 3) {
    std::fputs(usage, stderr);
    return 1;
  }
  try {
    const std::string data = argv[1], out = argv[2];
    std::filesystem::create_directories(out);
    const ks::BlendshapeSet identity = ks::read_gltf(data + "/ict/ict_identity000.glb");
    const ks::BlendshapeSet generic = ks::read_gltf(data + "/ict/ict.glb");
    std::vector<std::string> all = kTraining;
    all.insert(all.end(), kHeldOut.begin(), kHeldOut.end());
    ks::write_glb(cut(identity, all), out + "/source.glb");
    ks::write_glb(cut(generic, kTraining), out + "/target.glb");
    ks::write_glb(cut(generic, all), out + "/reference.glb");
    std::printf("wrote %s/{source,target,reference}.glb\n", out.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
  return 0;
}
