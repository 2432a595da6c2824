// Ray-traced images of a mesh through Embree 3, for judging shapes by eye and
// catching regressions by comparing pictures (image_diff.h).
//
// Primary rays from a pinhole camera, several per pixel on a jittered grid;
// smooth shading from area-weighted vertex normals interpolated across each
// triangle; a key light with a soft shadow, a fill and a rim light placed
// relative to the camera (so every view is lit alike); ambient occlusion over
// the hemisphere. All random numbers come from a hash of the pixel and sample
// index, and each pixel is computed by exactly one thread from its own samples,
// so the same input gives the same pixels whatever the thread count.
//
// Cameras are framed from a set's NEUTRAL and reused for every shape, so the
// images of one set line up pixel for pixel.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "host/render/image.h"

namespace keysmith {

enum class View { front, three_quarter, side };

// "front", "three-quarter", "side"; nullopt for any other name.
std::optional<View> view_from_name(const std::string& name);
const char* view_name(View view);

// The direction the subject looks, in model axes. glTF's convention is +Z
// with +Y up, and the default; assets made for engines whose forward is -Z
// (Godot: the Godette face) need -Z. Not guessed from the mesh: neither the
// vector area nor the silhouette tells a face's front reliably once hair,
// ears or a neck are part of it.
enum class Facing { plus_z, minus_z, plus_x, minus_x };

std::optional<Facing> facing_from_name(const std::string& name);  // "+z", "-z", "+x", "-x"
const char* facing_name(Facing facing);
Eigen::Vector3d facing_direction(Facing facing);

struct Camera {
  Eigen::Vector3d eye = Eigen::Vector3d::Zero();
  Eigen::Vector3d forward = -Eigen::Vector3d::UnitZ();  // into the scene; forward, right, up orthonormal
  Eigen::Vector3d right = Eigen::Vector3d::UnitX();
  Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  double tan_half_height = 0.2;  // tan of half the vertical field of view
  double aspect = 1.0;           // width / height
  // The framed neutral's bounding-box diagonal. Sets the occlusion radius and
  // ray offsets, so every shape of a set is shaded at the same scale.
  double scene_diagonal = 1.0;
};

struct FramingOptions {
  Facing facing = Facing::plus_z;
  double vertical_fov_degrees = 24;  // a portrait lens: little perspective distortion of a face
  double margin = 0.1;  // share of the half-frame left free: room for expressions that leave the neutral's extent
  // three-quarter: this many degrees from the front, toward the subject's left
  // cheek (side is 90). Up is +Y.
  double three_quarter_degrees = 40;
};

// A camera that sees all of `V` (the neutral) from `view`, centred on its
// extent as seen from there, at the distance where the outermost vertex
// touches the margin. Throws std::invalid_argument for an empty V.
Camera frame_view(const Eigen::MatrixXd& V, View view, double aspect, const FramingOptions& options);

struct RenderOptions {
  int width = 512, height = 512;
  int threads = 0;                 // worker threads; 0: std::thread::hardware_concurrency()
  int pixel_samples = 3;           // n: an n x n jittered grid of primary rays per pixel (antialiasing)
  int occlusion_samples = 4;       // ambient-occlusion rays per primary ray hit (0: no occlusion)
  double occlusion_radius = 0.08;  // fraction of Camera::scene_diagonal: creases and sockets, not the whole head
  bool shadows = true;             // soft shadow of the key light
  Rgba background_top = {0.26f, 0.27f, 0.29f, 0.0f};  // sRGB, a vertical gradient behind the subject
  Rgba background_bottom = {0.13f, 0.135f, 0.145f, 0.0f};
  Rgba albedo = {0.72f, 0.69f, 0.65f, 1.0f};  // sRGB; a warm clay grey, when no vertex colours are given
};

// Renders the triangles F of V from each camera. `colors` (#V x 3, sRGB in
// [0, 1]), when given, replaces the albedo per vertex (heat maps). Throws
// std::invalid_argument for an empty mesh, bad sizes or indices out of range,
// and NumericalError carrying Embree's message when Embree fails (its error
// callback only records; the error is thrown after the call returns). Shading
// normals are vertex_normals(V, F, Seams::shared) (host/core/mesh_ops.h).
std::vector<Image> render_views(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const std::vector<Camera>& cameras,
                                const RenderOptions& options, const Eigen::MatrixXf* colors = nullptr);

}  // namespace keysmith
