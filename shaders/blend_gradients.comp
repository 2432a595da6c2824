#version 450
// The corrected gradient Blend_i * J_i of every triangle for every shape of a
// chunk (docs/method.md §4-5): Rot = exp(sum over m of w_m log q_m);
// Sym = exp(sum over m of w_m log Y_m), both independent of the example order;
// Blend = Rot * Sym, with the triangle's own weights w. Mirrors
// ReferenceBackend::blend_gradients (compute/cpu/reference_backend.cpp) with
// tri::blend_mapping.
//
// Bindings (set 0, std430, flat arrays; a chunk holds `triangles` consecutive
// triangles and `shapes` shapes):
//   0 readonly  vec4  quat[examples][triangles]          (w, x, y, z)
//   1 readonly  float log_sym[examples][6 * triangles]   (xx, yy, zz, xy, xz, yz)
//   2 readonly  float weights[shapes][triangles][examples]
//   3 readonly  float J[shapes][9 * triangles]           row-major
//   4 writeonly float blended[shapes][9 * triangles]     row-major
// Dispatch: x over triangles, y over shapes.
#extension GL_GOOGLE_include_directive : require
#include "push_constants.h"
#include "mat3.glsl"
#include "quaternion.glsl"
#include "symmetric.glsl"

layout(local_size_x_id = 0) in;
#define KEYSMITH_UINT_MEMBER(name) uint name;
layout(push_constant) uniform Counts { KEYSMITH_BLEND_COUNTS(KEYSMITH_UINT_MEMBER) } counts;

layout(std430, set = 0, binding = 0) readonly buffer QuatBuffer { vec4 quat[]; };
layout(std430, set = 0, binding = 1) readonly buffer LogBuffer { float log_sym[]; };
layout(std430, set = 0, binding = 2) readonly buffer WeightBuffer { float weights[]; };
layout(std430, set = 0, binding = 3) readonly buffer JBuffer { float J[]; };
layout(std430, set = 0, binding = 4) writeonly buffer BlendBuffer { float blended[]; };

void main() {
  const uint i = gl_GlobalInvocationID.x, k = gl_GlobalInvocationID.y;
  if (i >= counts.triangles || k >= counts.shapes) return;
  const uint w_at = (k * counts.triangles + i) * counts.examples;
  vec3 v = vec3(0.0);
  Sym L = Sym(vec3(0.0), vec3(0.0));
  for (uint m = 0u; m < counts.examples; ++m) {
    const float w = weights[w_at + m];
    const uint item = m * counts.triangles + i;
    v += w * quat_log(quat_from_storage(quat[item]));
    L.d += w * vec3(log_sym[6u * item], log_sym[6u * item + 1u], log_sym[6u * item + 2u]);
    L.o += w * vec3(log_sym[6u * item + 3u], log_sym[6u * item + 4u], log_sym[6u * item + 5u]);
  }
  const mat3 blend = quat_to_mat3(quat_exp(v)) * sym_to_mat3(sym_exp(L));
  float rows[9];
  const uint at = 9u * (k * counts.triangles + i);
  for (int e = 0; e < 9; ++e) rows[e] = J[at + uint(e)];
  mat3_to_rows(blend * mat3_from_rows(rows), rows);
  for (int e = 0; e < 9; ++e) blended[at + uint(e)] = rows[e];
}
