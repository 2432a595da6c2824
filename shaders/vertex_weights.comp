#version 450
// Each vertex's mean of its triangles' blend weights (vertex_triangle_share of
// compute/chains.h: the weights the keyshape's translation anchor blends the
// examples' corrections with, docs/method.md "Per-piece translation anchor"),
// for every vertex of every shape of a chunk, from the triangle weights
// retarget_changes.comp wrote. A triangle that names a vertex twice counts
// twice, as in the reference's sparse share matrix; a vertex of no triangle
// gets 0. Mirrors FastRetargetChain::vertex_mean_weights
// (compute/cpu/cpu_backend.cpp).
//
// Bindings (set 0, std430, flat arrays):
//   0 readonly  int   offset[vertices + 1]                 vertex -> triangle table ...
//   1 readonly  int   triangle[offset[vertices]]           ... one entry per corner
//   2 readonly  float weights[shapes][triangles * examples]
//   3 writeonly float vertex_weights[shapes][vertices * examples]
// Dispatch: x over vertices, y over shapes.
#extension GL_GOOGLE_include_directive : require
#include "push_constants.h"

layout(local_size_x_id = 0) in;
#define KEYSMITH_UINT_MEMBER(name) uint name;
layout(push_constant) uniform Counts { KEYSMITH_VERTEX_WEIGHT_COUNTS(KEYSMITH_UINT_MEMBER) } counts;

layout(std430, set = 0, binding = 0) readonly buffer OffsetBuffer { int offset[]; };
layout(std430, set = 0, binding = 1) readonly buffer TriangleBuffer { int triangle[]; };
layout(std430, set = 0, binding = 2) readonly buffer WeightBuffer { float weights[]; };
layout(std430, set = 0, binding = 3) writeonly buffer VertexWeightBuffer { float vertex_weights[]; };

void main() {
  const uint v = gl_GlobalInvocationID.x, k = gl_GlobalInvocationID.y;
  if (v >= counts.vertices || k >= counts.shapes) return;
  const uint P = counts.examples;
  const int begin = offset[v], end = offset[v + 1u];
  // GLSL's division may err by 2.5 ulp: relative, and the weights are at
  // most 1, so far inside the chain's tolerance.
  const float share = end > begin ? 1.0 / float(end - begin) : 0.0;
  const uint out_at = (k * counts.vertices + v) * P, w_at = k * counts.triangles * P;
  for (uint m = 0u; m < P; ++m) {
    float sum = 0.0;
    for (int e = begin; e < end; ++e) sum += weights[w_at + uint(triangle[e]) * P + m];
    vertex_weights[out_at + m] = sum * share;
  }
}
