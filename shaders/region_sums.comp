#version 450
// The sums of the region blend-weight solve (docs/method.md §3) for every shape of
// a chunk: for region r, Btv[r][m] = <B_r column m, v_r> over the region's
// vertices and vtv[r] = <v_r, v_r>, v the shape's displacement and B the
// examples'. One workgroup per (region, shape): each invocation sums a fixed,
// strided subset of the region's vertices, then a tree in shared memory adds
// the partial sums in a fixed order, so the result does not depend on timing.
// Mirrors ReferenceBackend::region_sums (compute/cpu/reference_backend.cpp).
//
// Bindings (set 0, std430, flat arrays):
//   0 readonly  int   offset[regions + 1]              RegionVertices::offset
//   1 readonly  int   vertex[offset[regions]]          RegionVertices::vertex
//   2 readonly  float E[examples][3 * vertices]        example displacements
//   3 readonly  float D[shapes][3 * vertices]          displacements
//   4 writeonly float sums[shapes][regions][examples + 1]  Btv[r][0..P-1], then vtv[r]
// Dispatch: x over regions, y over shapes; the group size is a power of two
// and at least kColumns.

#extension GL_GOOGLE_include_directive : require
#include "push_constants.h"

layout(local_size_x_id = 0) in;
#define KEYSMITH_UINT_MEMBER(name) uint name;
layout(push_constant) uniform Counts { KEYSMITH_SUM_COUNTS(KEYSMITH_UINT_MEMBER) } counts;

layout(std430, set = 0, binding = 0) readonly buffer OffsetBuffer { int offset[]; };
layout(std430, set = 0, binding = 1) readonly buffer VertexBuffer { int vertex[]; };
layout(std430, set = 0, binding = 2) readonly buffer EBuffer { float E[]; };
layout(std430, set = 0, binding = 3) readonly buffer DBuffer { float D[]; };
layout(std430, set = 0, binding = 4) writeonly buffer SumBuffer { float sums[]; };

// Columns summed per pass: the examples' and then v's own, 8 at a time, so a
// region's vertices are read once per 8 columns and each pass costs one
// reduction tree (barriers are what a workgroup waits on).
const uint kColumns = 8u;
shared float partial[kColumns][gl_WorkGroupSize.x];

void main() {
  const uint r = gl_WorkGroupID.x, k = gl_WorkGroupID.y, t = gl_LocalInvocationID.x;
  const int begin = offset[r], end = offset[r + 1u];
  // Column c < examples is <E_c, D>, column c == examples is <D, D>.
  for (uint c0 = 0u; c0 <= counts.examples; c0 += kColumns) {
    float acc[kColumns];
    for (uint c = 0u; c < kColumns; ++c) acc[c] = 0.0;
    for (int e = begin + int(t); e < end; e += int(gl_WorkGroupSize.x)) {
      const uint v = uint(vertex[e]);
      const uint at = 3u * (k * counts.vertices + v);
      const vec3 d = vec3(D[at], D[at + 1u], D[at + 2u]);
      for (uint c = 0u; c < kColumns; ++c) {
        const uint column = c0 + c;
        vec3 b = d;
        if (column < counts.examples) {
          const uint b_at = 3u * (column * counts.vertices + v);
          b = vec3(E[b_at], E[b_at + 1u], E[b_at + 2u]);
        }
        if (column <= counts.examples) acc[c] += dot(b, d);
      }
    }
    for (uint c = 0u; c < kColumns; ++c) partial[c][t] = acc[c];
    barrier();
    for (uint half_size = gl_WorkGroupSize.x / 2u; half_size > 0u; half_size /= 2u) {
      if (t < half_size)
        for (uint c = 0u; c < kColumns; ++c) partial[c][t] += partial[c][t + half_size];
      barrier();
    }
    if (t < kColumns && c0 + t <= counts.examples)
      sums[(k * counts.regions + r) * (counts.examples + 1u) + c0 + t] = partial[t][0];
    // The next pass overwrites `partial`; wait until it has been read.
    barrier();
  }
}
