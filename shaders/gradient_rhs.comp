#version 450
// Right-hand side A^T F of the deformation-transfer normal equations
// (docs/method.md §1, §5) for every shape of a chunk, gathered per vertex through
// the vertex_rows table of TrianglePairs: each invocation owns one output row
// and sums its rows in table order, so no floating-point atomics are needed and
// the result is deterministic. Mirrors ReferenceBackend::gradient_rhs
// (compute/cpu/reference_backend.cpp) with tri::gradient_operator.
//
// Bindings (set 0, std430, flat arrays):
//   0 readonly  float G[6 * target triangles]   rows 0 and 1 of each target V^-1
//   1 readonly  int   pairs[2 * rows]           (source, target) triangle of each row
//   2 readonly  int   offset[vertices + 1]      vertex_rows_offset
//   3 readonly  uint  entry[offset[vertices]]   4 * row + corner (vertex_rows_row / _corner)
//   4 readonly  float Q[shapes][9 * sources]    gradients of the source triangles, row-major
//   5 writeonly float rhs[shapes][3 * vertices]
// Dispatch: x over vertices, y over shapes.
#extension GL_GOOGLE_include_directive : require
#include "push_constants.h"
#include "mat3.glsl"

layout(local_size_x_id = 0) in;
#define KEYSMITH_UINT_MEMBER(name) uint name;
layout(push_constant) uniform Counts { KEYSMITH_RHS_COUNTS(KEYSMITH_UINT_MEMBER) } counts;

layout(std430, set = 0, binding = 0) readonly buffer GBuffer { float G[]; };
layout(std430, set = 0, binding = 1) readonly buffer PairBuffer { int pairs[]; };
layout(std430, set = 0, binding = 2) readonly buffer OffsetBuffer { int offset[]; };
layout(std430, set = 0, binding = 3) readonly buffer EntryBuffer { uint entry[]; };
layout(std430, set = 0, binding = 4) readonly buffer QBuffer { float Q[]; };
layout(std430, set = 0, binding = 5) writeonly buffer RhsBuffer { float rhs[]; };

void main() {
  const uint v = gl_GlobalInvocationID.x, k = gl_GlobalInvocationID.y;
  if (v >= counts.vertices || k >= counts.shapes) return;
  vec3 sum = vec3(0.0);
  for (int e = offset[v]; e < offset[v + 1u]; ++e) {
    const uint row = entry[e] >> 2u, corner = entry[e] & 3u;
    const uint source = uint(pairs[2u * row]), target = uint(pairs[2u * row + 1u]);
    // Gradient-operator vector of the corner: g2 = r1, g3 = r2, g1 = -(r1 + r2).
    const vec3 r1 = vec3(G[6u * target], G[6u * target + 1u], G[6u * target + 2u]);
    const vec3 r2 = vec3(G[6u * target + 3u], G[6u * target + 4u], G[6u * target + 5u]);
    const vec3 g = corner == 1u ? r1 : corner == 2u ? r2 : -(r1 + r2);
    float rows[9];
    const uint at = 9u * (k * counts.sources + source);
    for (int c = 0; c < 9; ++c) rows[c] = Q[at + uint(c)];
    sum += mat3_from_rows(rows) * g;
  }
  const uint at = 3u * (k * counts.vertices + v);
  rhs[at] = sum.x;
  rhs[at + 1u] = sum.y;
  rhs[at + 2u] = sum.z;
}
