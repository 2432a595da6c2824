#version 450
// The transfer chain's gradient changes (compute/chains.h, docs/method.md
// §0-§1): dQ = Q - I of every source triangle for every shape of a chunk,
// from the shape's displacement D (X = X0 + D), in the accurate delta form
// [de1, de2, dn] V^-1 with dn the change of Sumner's normal column
// (gradient_change.glsl), so float rounds the (small) change rather than the
// gradient. Mirrors transfer_gradient_changes of
// compute/cpu/cpu_backend.cpp. gradient_rhs.comp then gathers A^T dQ.
//
// Bindings (set 0, std430, flat arrays):
//   0 readonly  int   F[3 * triangles]           source vertex indices
//   1 readonly  float rest[12 * triangles]       per rest triangle: e1 (3), e2 (3), c = e1 x e2 (3),
//                                                |c|, sqrt|c|, valid (1 or 0)
//   2 readonly  float Vinv[9 * triangles]        inverse rest frames, row-major
//   3 readonly  float D[shapes][3 * vertices]    displacements
//   4 writeonly float dQ[shapes][9 * triangles]  row-major; zero for a degenerate rest triangle
// Dispatch: x over triangles, y over shapes.
#extension GL_GOOGLE_include_directive : require
#include "push_constants.h"
#include "gradient_change.glsl"

layout(local_size_x_id = 0) in;
#define KEYSMITH_UINT_MEMBER(name) uint name;
layout(push_constant) uniform Counts { KEYSMITH_TRANSFER_CHANGE_COUNTS(KEYSMITH_UINT_MEMBER) } counts;

layout(std430, set = 0, binding = 0) readonly buffer FBuffer { int F[]; };
layout(std430, set = 0, binding = 1) readonly buffer RestBuffer { float rest[]; };
layout(std430, set = 0, binding = 2) readonly buffer VinvBuffer { float Vinv[]; };
layout(std430, set = 0, binding = 3) readonly buffer DBuffer { float D[]; };
layout(std430, set = 0, binding = 4) writeonly buffer DQBuffer { float dQ[]; };

vec3 displacement(uint shape, int v) {
  const uint at = shape * 3u * counts.vertices + 3u * uint(v);
  return vec3(D[at], D[at + 1u], D[at + 2u]);
}

vec3 rest_vec3(uint i, uint at) { return vec3(rest[12u * i + at], rest[12u * i + at + 1u], rest[12u * i + at + 2u]); }

void main() {
  const uint i = gl_GlobalInvocationID.x, k = gl_GlobalInvocationID.y;
  if (i >= counts.triangles || k >= counts.shapes) return;
  const uint at = 9u * (k * counts.triangles + i);
  if (rest[12u * i + 11u] == 0.0) {
    for (uint e = 0u; e < 9u; ++e) dQ[at + e] = 0.0;
    return;
  }
  const vec3 p0 = displacement(k, F[3u * i]);
  const vec3 a1 = displacement(k, F[3u * i + 1u]) - p0, a2 = displacement(k, F[3u * i + 2u]) - p0;  // de1, de2
  const vec3 e1 = rest_vec3(i, 0u), e2 = rest_vec3(i, 3u), c = rest_vec3(i, 6u);
  const float c_norm = rest[12u * i + 9u], s = rest[12u * i + 10u];
  const vec3 dn = normal_change(e1, e2, c, c_norm, s, a1, a2);
  // [de1 de2 dn] V^-1, row r of the result = (a1[r], a2[r], dn[r]) V^-1.
  const vec3 r1 = vec3(Vinv[9u * i], Vinv[9u * i + 1u], Vinv[9u * i + 2u]);
  const vec3 r2 = vec3(Vinv[9u * i + 3u], Vinv[9u * i + 4u], Vinv[9u * i + 5u]);
  const vec3 r3 = vec3(Vinv[9u * i + 6u], Vinv[9u * i + 7u], Vinv[9u * i + 8u]);
  for (int r = 0; r < 3; ++r) {
    const vec3 row = a1[r] * r1 + a2[r] * r2 + dn[r] * r3;
    dQ[at + 3u * uint(r)] = row.x;
    dQ[at + 3u * uint(r) + 1u] = row.y;
    dQ[at + 3u * uint(r) + 2u] = row.z;
  }
}
