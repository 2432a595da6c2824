#version 450
// Deformation gradient J = V' V^-1 of every triangle for every shape of a
// chunk (docs/method.md §0). Mirrors ReferenceBackend::deformation_gradients
// (compute/cpu/reference_backend.cpp) with tri::triangle_frame.
//
// Bindings (set 0, std430, all flat arrays; a chunk holds `triangles`
// consecutive triangles and `shapes` shapes):
//   0 readonly  int   F[3 * triangles]            vertex indices
//   1 readonly  float Vinv[9 * triangles]         inverse rest frames, row-major
//   2 readonly  uint  valid[triangles]            0: degenerate rest triangle
//   3 readonly  float X[shapes][3 * vertices]     positions, centred per shape
//   4 writeonly float J[shapes][9 * triangles]    row-major gradients
// Dispatch: x over triangles, y over shapes.
#extension GL_GOOGLE_include_directive : require
#include "push_constants.h"
#include "mat3.glsl"

layout(local_size_x_id = 0) in;
#define KEYSMITH_UINT_MEMBER(name) uint name;
layout(push_constant) uniform Counts { KEYSMITH_GRADIENT_COUNTS(KEYSMITH_UINT_MEMBER) } counts;

layout(std430, set = 0, binding = 0) readonly buffer FBuffer { int F[]; };
layout(std430, set = 0, binding = 1) readonly buffer VinvBuffer { float Vinv[]; };
layout(std430, set = 0, binding = 2) readonly buffer ValidBuffer { uint valid[]; };
layout(std430, set = 0, binding = 3) readonly buffer XBuffer { float X[]; };
layout(std430, set = 0, binding = 4) writeonly buffer JBuffer { float J[]; };

// The same test as tri::kDegenerateRatio: a deformed triangle that collapses
// gets a zero normal column, hence a finite J with det 0 instead of NaN.
const float kDegenerateRatio = 1e-12;

vec3 position(uint shape, int v) {
  const uint at = shape * 3u * counts.vertices + 3u * uint(v);
  return vec3(X[at], X[at + 1u], X[at + 2u]);
}

void main() {
  const uint i = gl_GlobalInvocationID.x, k = gl_GlobalInvocationID.y;
  if (i >= counts.triangles || k >= counts.shapes) return;
  float out_rows[9];
  for (int e = 0; e < 9; ++e) out_rows[e] = 0.0;
  if (valid[i] != 0u) {
    const vec3 v1 = position(k, F[3u * i]), v2 = position(k, F[3u * i + 1u]), v3 = position(k, F[3u * i + 2u]);
    const vec3 e1 = v2 - v1, e2 = v3 - v1, c = cross(e1, e2);
    const float area2 = length(c);
    const bool degenerate = !(area2 > kDegenerateRatio * (dot(e1, e1) + dot(e2, e2)));
    const mat3 frame = mat3(e1, e2, degenerate ? vec3(0.0) : c * inversesqrt(area2));
    float rows[9];
    for (int e = 0; e < 9; ++e) rows[e] = Vinv[9u * i + uint(e)];
    mat3_to_rows(frame * mat3_from_rows(rows), out_rows);
  }
  const uint at = 9u * (k * counts.triangles + i);
  for (int e = 0; e < 9; ++e) J[at + uint(e)] = out_rows[e];
}
