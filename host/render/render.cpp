#include "host/render/render.h"

#include <embree3/rtcore.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <thread>

#include "host/core/embree_scene.h"
#include "host/core/mesh_ops.h"

namespace keysmith {

std::optional<View> view_from_name(const std::string& name) {
  if (name == "front") return View::front;
  if (name == "three-quarter") return View::three_quarter;
  if (name == "side") return View::side;
  return std::nullopt;
}

const char* view_name(View view) {
  switch (view) {
    case View::front: return "front";
    case View::three_quarter: return "three-quarter";
    case View::side: return "side";
  }
  return "?";
}

std::optional<Facing> facing_from_name(const std::string& name) {
  if (name == "+z") return Facing::plus_z;
  if (name == "-z") return Facing::minus_z;
  if (name == "+x") return Facing::plus_x;
  if (name == "-x") return Facing::minus_x;
  return std::nullopt;
}

const char* facing_name(Facing facing) {
  switch (facing) {
    case Facing::plus_z: return "+z";
    case Facing::minus_z: return "-z";
    case Facing::plus_x: return "+x";
    case Facing::minus_x: return "-x";
  }
  return "?";
}

Eigen::Vector3d facing_direction(Facing facing) {
  switch (facing) {
    case Facing::plus_z: return Eigen::Vector3d::UnitZ();
    case Facing::minus_z: return -Eigen::Vector3d::UnitZ();
    case Facing::plus_x: return Eigen::Vector3d::UnitX();
    case Facing::minus_x: return -Eigen::Vector3d::UnitX();
  }
  return Eigen::Vector3d::UnitZ();
}

Camera frame_view(const Eigen::MatrixXd& V, View view, double aspect, const FramingOptions& options) {
  if (V.rows() == 0) throw std::invalid_argument("frame_view: no vertices to frame");
  const Eigen::Vector3d world_up = Eigen::Vector3d::UnitY();
  const Eigen::Vector3d front = facing_direction(options.facing);
  const Eigen::Vector3d left = world_up.cross(front);  // the subject's left
  const double degrees = view == View::front ? 0.0 : view == View::side ? 90.0 : options.three_quarter_degrees;
  const double theta = degrees * std::numbers::pi / 180;
  const Eigen::Vector3d back = std::cos(theta) * front + std::sin(theta) * left;  // from the subject toward the eye

  Camera cam;
  cam.forward = -back;
  cam.right = cam.forward.cross(world_up).normalized();
  cam.up = cam.right.cross(cam.forward);
  cam.aspect = aspect;
  cam.tan_half_height = std::tan(0.5 * options.vertical_fov_degrees * std::numbers::pi / 180);
  const Eigen::Vector3d lo = V.colwise().minCoeff(), hi = V.colwise().maxCoeff();
  cam.scene_diagonal = (hi - lo).norm();

  // Centre on the extent seen from this direction, then back off until every
  // vertex is inside the frame less the margin: |x| / depth <= tan(half fov).
  const Eigen::Vector3d box_centre = 0.5 * (lo + hi);
  Eigen::MatrixXd Q(V.rows(), 3);
  for (Eigen::Index v = 0; v < V.rows(); ++v) {
    const Eigen::Vector3d q = V.row(v).transpose() - box_centre;
    Q.row(v) << q.dot(cam.right), q.dot(cam.up), q.dot(back);
  }
  const double mid_x = 0.5 * (Q.col(0).minCoeff() + Q.col(0).maxCoeff());
  const double mid_y = 0.5 * (Q.col(1).minCoeff() + Q.col(1).maxCoeff());
  const Eigen::Vector3d target = box_centre + mid_x * cam.right + mid_y * cam.up;
  const double tan_y = cam.tan_half_height * (1 - options.margin), tan_x = tan_y * aspect;
  double distance = 0;
  for (Eigen::Index v = 0; v < Q.rows(); ++v)
    distance =
        std::max(distance, Q(v, 2) + std::max(std::abs(Q(v, 0) - mid_x) / tan_x, std::abs(Q(v, 1) - mid_y) / tan_y));
  // A single point or a flat mesh seen edge-on still needs a positive distance.
  distance = std::max(distance, 1e-6 * std::max(cam.scene_diagonal, 1.0));
  cam.eye = target + distance * back;
  return cam;
}

namespace {

// A filmic shoulder, 1 - exp(-x), on the shaded surface (not the background):
// highlights roll off instead of clipping to white, so the lit side of a face
// keeps its form.
Eigen::Vector3f tone(const Eigen::Vector3f& x) { return Eigen::Vector3f::Ones() - (-x.array()).exp().matrix(); }

// PCG-style integer hash (Jarzynski & Olano 2020): decorrelated values from
// (pixel, sample, dimension) without any state shared between threads.
uint32_t hash(uint32_t x) {
  uint32_t state = x * 747796405u + 2891336453u;
  uint32_t word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
  return (word >> 22u) ^ word;
}

float unit_float(uint32_t h) { return static_cast<float>(h >> 8) * (1.0f / 16777216.0f); }

float random(uint32_t pixel, uint32_t dimension) { return unit_float(hash(pixel * 16u + dimension)); }

float radical_inverse(uint32_t i) {
  i = (i << 16u) | (i >> 16u);
  i = ((i & 0x55555555u) << 1u) | ((i & 0xAAAAAAAAu) >> 1u);
  i = ((i & 0x33333333u) << 2u) | ((i & 0xCCCCCCCCu) >> 2u);
  i = ((i & 0x0F0F0F0Fu) << 4u) | ((i & 0xF0F0F0F0u) >> 4u);
  i = ((i & 0x00FF00FFu) << 8u) | ((i & 0xFF00FF00u) >> 8u);
  return static_cast<float>(i) * (1.0f / 4294967296.0f);
}

float fract(float x) { return x - std::floor(x); }

using Vec3 = Eigen::Vector3f;

// Any unit vectors t, b with (t, b, n) orthonormal.
void basis(const Vec3& n, Vec3& t, Vec3& b) {
  t = std::abs(n.x()) > 0.5f ? Vec3(n.y(), -n.x(), 0) : Vec3(0, n.z(), -n.y());
  t.normalize();
  b = n.cross(t);
}

// Everything a worker needs to shade one pixel; read-only while rendering.
struct Shader {
  RTCScene scene;
  const Eigen::MatrixXd& V;
  const Eigen::MatrixXi& F;
  Eigen::MatrixXf N;       // vertex normals
  Eigen::MatrixXf albedo;  // linear, per vertex (#V x 3), or empty
  Vec3 clay;               // linear
  const RenderOptions& o;

  // Lights in camera space (right, up, toward the eye), turned into world
  // space per camera: a key from the upper left, a dimmer fill from the right,
  // a rim from behind that separates the silhouette from the background.
  static constexpr float key_intensity = 1.8f, fill_intensity = 0.14f, rim_intensity = 0.40f;
  static constexpr float ambient_intensity = 0.20f, specular_intensity = 0.08f, specular_power = 30.0f;
  static constexpr float key_softness = 0.06f;  // radius of the key's cone (radians): a soft shadow edge

  Vec3 background(float t) const {
    Vec3 c;
    for (int k = 0; k < 3; ++k)
      c[k] = srgb_to_linear((1 - t) * o.background_top[static_cast<size_t>(k)] +
                            t * o.background_bottom[static_cast<size_t>(k)]);
    return c;
  }

  bool occluded(const Vec3& origin, const Vec3& direction, float far) const {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRay ray{};
    ray.org_x = origin.x(), ray.org_y = origin.y(), ray.org_z = origin.z();
    ray.dir_x = direction.x(), ray.dir_y = direction.y(), ray.dir_z = direction.z();
    ray.tnear = 0, ray.tfar = far, ray.mask = 0xFFFFFFFFu, ray.flags = 0;
    rtcOccluded1(scene, &context, &ray);
    return ray.tfar < 0;  // Embree sets tfar to -inf on a hit
  }

  // Linear radiance of the pixel's sample `s` of `samples` (a jittered grid
  // cell), and whether it hit the mesh.
  Vec3 sample(const Camera& cam, int px, int py, int s, bool& hit_mesh) const {
    const uint32_t pixel = static_cast<uint32_t>(py) * static_cast<uint32_t>(o.width) + static_cast<uint32_t>(px);
    const int n = o.pixel_samples;
    const uint32_t seed = hash(pixel * 64u + static_cast<uint32_t>(s));
    const float sx = (static_cast<float>(s % n) + unit_float(hash(seed ^ 0x1234567u))) / static_cast<float>(n);
    const float sy = (static_cast<float>(s / n) + unit_float(hash(seed ^ 0x7654321u))) / static_cast<float>(n);
    const float ndc_x = 2 * (static_cast<float>(px) + sx) / static_cast<float>(o.width) - 1;
    const float ndc_y = 1 - 2 * (static_cast<float>(py) + sy) / static_cast<float>(o.height);
    const Vec3 forward = cam.forward.cast<float>(), right = cam.right.cast<float>(), up = cam.up.cast<float>();
    const float th = static_cast<float>(cam.tan_half_height), tw = th * static_cast<float>(cam.aspect);
    const Vec3 dir = (forward + ndc_x * tw * right + ndc_y * th * up).normalized();
    const Vec3 eye = cam.eye.cast<float>();

    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRayHit rh{};
    rh.ray.org_x = eye.x(), rh.ray.org_y = eye.y(), rh.ray.org_z = eye.z();
    rh.ray.dir_x = dir.x(), rh.ray.dir_y = dir.y(), rh.ray.dir_z = dir.z();
    rh.ray.tnear = 0, rh.ray.tfar = std::numeric_limits<float>::infinity();
    rh.ray.mask = 0xFFFFFFFFu, rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &context, &rh);
    hit_mesh = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
    if (!hit_mesh) return background((static_cast<float>(py) + sy) / static_cast<float>(o.height));

    const unsigned f = rh.hit.primID;
    const float u = rh.hit.u, v = rh.hit.v, w = 1 - u - v;
    const int i0 = F(f, 0), i1 = F(f, 1), i2 = F(f, 2);
    const Vec3 p0 = V.row(i0).cast<float>(), p1 = V.row(i1).cast<float>(), p2 = V.row(i2).cast<float>();
    const Vec3 p = w * p0 + u * p1 + v * p2;
    Vec3 ng = (p1 - p0).cross(p2 - p0).normalized();
    Vec3 ns = w * N.row(i0).transpose() + u * N.row(i1).transpose() + v * N.row(i2).transpose();
    // Two-sided: the inside of an open mask or a mouth bag is shaded as seen.
    if (ng.dot(dir) > 0) ng = -ng;
    if (ns.squaredNorm() == 0) ns = ng;
    ns.normalize();
    if (ns.dot(ng) < 0) ns = -ns;
    const Vec3 a =
        albedo.rows()
            ? Vec3(w * albedo.row(i0).transpose() + u * albedo.row(i1).transpose() + v * albedo.row(i2).transpose())
            : clay;

    const Vec3 toward_eye = -dir;
    const Vec3 back = -forward;
    const Vec3 key = (-0.65f * right + 0.55f * up + 0.55f * back).normalized();
    const Vec3 fill = (0.75f * right + 0.05f * up + 0.66f * back).normalized();
    const Vec3 rim = (0.45f * right + 0.55f * up - 0.70f * back).normalized();
    const float diagonal = static_cast<float>(cam.scene_diagonal);
    const Vec3 origin = p + 1e-5f * diagonal * ng;

    float key_visible = 1;
    if (o.shadows && ns.dot(key) > 0) {
      Vec3 t, b;
      basis(key, t, b);
      // Stratified over the pixel's samples like the occlusion rays below.
      const uint32_t m = static_cast<uint32_t>(s);
      const float u1 = fract((static_cast<float>(m) + 0.5f) / static_cast<float>(n * n) + random(pixel, 3));
      const float u2 = fract(radical_inverse(m) + random(pixel, 4));
      const float r = key_softness * std::sqrt(u1), phi = 2 * std::numbers::pi_v<float> * u2;
      const Vec3 l = (key + r * (std::cos(phi) * t + std::sin(phi) * b)).normalized();
      key_visible = occluded(origin, l, std::numeric_limits<float>::infinity()) ? 0.0f : 1.0f;
    }

    // Ambient occlusion: cosine-weighted directions from a stratified set
    // spread over all of the pixel's samples, rotated per pixel (Cranley-
    // Patterson) so neighbouring pixels do not share a pattern.
    float open = 1;
    if (o.occlusion_samples > 0) {
      Vec3 t, b;
      basis(ns, t, b);
      const int k_count = o.occlusion_samples;
      const uint32_t total = static_cast<uint32_t>(n * n * k_count);
      const float rot1 = random(pixel, 1), rot2 = random(pixel, 2);
      int blocked = 0;
      for (int k = 0; k < k_count; ++k) {
        const uint32_t m = static_cast<uint32_t>(s * k_count + k);
        const float u1 = fract((static_cast<float>(m) + 0.5f) / static_cast<float>(total) + rot1);
        const float u2 = fract(radical_inverse(m) + rot2);
        const float r = std::sqrt(u1), phi = 2 * std::numbers::pi_v<float> * u2;
        const Vec3 d =
            (r * std::cos(phi) * t + r * std::sin(phi) * b + std::sqrt(std::max(0.0f, 1 - u1)) * ns).normalized();
        if (d.dot(ng) <= 0) {
          ++blocked;  // below the true surface: the shading normal bent past it
          continue;
        }
        if (occluded(origin, d, static_cast<float>(o.occlusion_radius) * diagonal)) ++blocked;
      }
      open = 1 - static_cast<float>(blocked) / static_cast<float>(k_count);
    }

    const float diffuse_key = std::max(0.0f, ns.dot(key)) * key_visible;
    const float diffuse_fill = std::max(0.0f, ns.dot(fill)) * (0.4f + 0.6f * open);
    const float diffuse_rim = std::max(0.0f, ns.dot(rim));
    const float sky = 0.75f + 0.25f * ns.dot(up);  // a hemisphere light: brighter from above
    const Vec3 h = (key + toward_eye).normalized();
    const float spec = specular_intensity * std::pow(std::max(0.0f, ns.dot(h)), specular_power) * key_visible;
    const float diffuse = key_intensity * diffuse_key + fill_intensity * diffuse_fill + rim_intensity * diffuse_rim +
                          ambient_intensity * sky * open;
    return tone(diffuse * a + Vec3::Constant(spec));
  }
};

}  // namespace

std::vector<Image> render_views(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const std::vector<Camera>& cameras,
                                const RenderOptions& options, const Eigen::MatrixXf* colors) {
  if (V.rows() == 0 || F.rows() == 0) throw std::invalid_argument("render: empty mesh");
  if (V.cols() != 3 || F.cols() != 3) throw std::invalid_argument("render: V and F must have 3 columns");
  if (F.minCoeff() < 0 || F.maxCoeff() >= V.rows()) throw std::invalid_argument("render: triangle index out of range");
  if (colors && (colors->rows() != V.rows() || colors->cols() != 3))
    throw std::invalid_argument("render: colours must be #V x 3");
  if (options.width < 1 || options.height < 1 || options.pixel_samples < 1 || options.pixel_samples > 8 ||
      options.occlusion_samples < 0)
    throw std::invalid_argument("render: bad image size or sample counts");

  // One build thread: a BVH built the same way every time, so ties between
  // triangles that share an edge resolve the same way every time.
  EmbreeScene embree("render", "threads=1");
  rtcSetSceneBuildQuality(embree.scene(), RTC_BUILD_QUALITY_HIGH);
  embree.add_triangles(V, F);
  embree.commit();
  Shader shader{embree.scene(),    V,      F,      vertex_normals(V, F, Seams::shared).cast<float>(),
                Eigen::MatrixXf(), Vec3(), options};
  for (int k = 0; k < 3; ++k) shader.clay[k] = srgb_to_linear(options.albedo[static_cast<size_t>(k)]);
  if (colors) shader.albedo = colors->unaryExpr([](float c) { return srgb_to_linear(c); });

  constexpr int tile = 16;
  const int tiles_x = (options.width + tile - 1) / tile, tiles_y = (options.height + tile - 1) / tile;
  const int tile_count = tiles_x * tiles_y;
  int threads = options.threads > 0 ? options.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, tile_count);
  const int samples = options.pixel_samples * options.pixel_samples;

  std::vector<Image> images;
  for (const Camera& cam : cameras) {
    Image image(options.width, options.height, {0, 0, 0, 0});
    std::atomic<int> next{0};
    auto work = [&] {
      for (int t = next++; t < tile_count; t = next++) {
        const int x0 = (t % tiles_x) * tile, y0 = (t / tiles_x) * tile;
        for (int y = y0; y < std::min(y0 + tile, options.height); ++y)
          for (int x = x0; x < std::min(x0 + tile, options.width); ++x) {
            Vec3 sum = Vec3::Zero();
            int hits = 0;
            for (int s = 0; s < samples; ++s) {
              bool hit = false;
              sum += shader.sample(cam, x, y, s, hit);
              hits += hit;
            }
            float* px = image.pixel(x, y);
            for (int k = 0; k < 3; ++k) px[k] = linear_to_srgb(sum[k] / static_cast<float>(samples));
            px[3] = static_cast<float>(hits) / static_cast<float>(samples);
          }
      }
    };
    std::vector<std::thread> pool;
    for (int i = 1; i < threads; ++i) pool.emplace_back(work);
    work();
    for (std::thread& th : pool) th.join();
    embree.check("tracing rays");
    images.push_back(std::move(image));
  }
  return images;
}

}  // namespace keysmith
