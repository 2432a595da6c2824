// Rendering the shapes of a blendshape set: shapes picked by name, cameras
// framed once from the set's neutral (so every shape's images line up), and
// per-vertex distances to a reference set for heat maps.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/pairs.h"
#include "host/render/heat_map.h"
#include "host/render/render.h"

namespace keysmith {

// The name that selects a set's neutral, unless one of its shapes has it.
inline constexpr const char* kNeutralName = "neutral";

// The vertex positions of shape `name` of `set`, or of the neutral for
// "neutral". Throws InputError("<path>: no shape 'x' (it has: a, b, ...)").
const Eigen::MatrixXd& shape_positions(const BlendshapeSet& set, const std::string& path, const std::string& name);

// Gives `set` the result names of `pairs` (output_name) that it lacks, so that
// one row of a sheet shows one expression in every column: a source
// character's expression under its result's name (MakeHuman's eyeBlinkLeft as
// eyeBlink_L), and a split pair's halves added up under the source's name, as
// retarget names that result (ICT's cheekPuff_L and cheekPuff_R as cheekPuff).
// Returns the names added, in the pairs' order.
std::vector<std::string> add_paired_names(BlendshapeSet& set, const std::vector<NamePair>& pairs);

struct SetRenderOptions {
  RenderOptions render;
  FramingOptions framing;
  std::vector<View> views = {View::front};
};

struct SetCameras {
  std::vector<View> views;
  std::vector<Camera> cameras;  // one per view, framed from the neutral
};

SetCameras frame_set(const Mesh& neutral, const SetRenderOptions& options);

// Images of shape `name` (one per camera); `colors` as in render_views.
std::vector<Image> render_shape(const BlendshapeSet& set, const std::string& path, const std::string& name,
                                const SetCameras& cameras, const RenderOptions& options,
                                const Eigen::MatrixXf* colors = nullptr);

// Per-vertex distance (#V) of shape `name` of `set` to the shape of the same
// name in `reference` (neutral to neutral for "neutral"), in % of the
// reference neutral's bounding-box diagonal; HeatMode::split: negative where
// the shape moves the vertex less far from its neutral than the reference
// does (signed_distance_percent). Throws InputError when the reference lacks
// the shape or the vertex counts differ.
Eigen::VectorXd distance_to_reference(const BlendshapeSet& set, const std::string& path, const std::string& name,
                                      const BlendshapeSet& reference, const std::string& reference_path,
                                      HeatMode mode = HeatMode::distance);

}  // namespace keysmith
