#version 450
// Training mappings f = T S^-1 (docs/method.md §2), their polar decomposition
// f = R Y, the quaternion of R (real part >= 0) and log Y (§4), for every
// triangle of every example of a chunk. A triangle whose mapping cannot be
// decomposed (det S = 0, det f <= 0, a non-finite value) gets the identity
// (q = 1, log Y = 0) and is flagged, so it is reported and never passed to log.
// Mirrors ReferenceBackend::decompose_mappings (compute/cpu/reference_backend.cpp).
//
// Bindings (set 0, std430, flat arrays; a chunk holds `triangles` consecutive
// triangles and `examples` examples):
//   0 readonly  float S[examples][9 * triangles]    transferred gradients, row-major
//   1 readonly  float T[examples][9 * triangles]    artist's gradients, row-major
//   2 writeonly vec4  quat[examples][triangles]     (w, x, y, z)
//   3 writeonly float log_sym[examples][6 * triangles]  (xx, yy, zz, xy, xz, yz)
//   4 writeonly uint  flagged[examples][triangles]
// Dispatch: x over triangles, y over examples.
#extension GL_GOOGLE_include_directive : require
#include "push_constants.h"
#include "mat3.glsl"
#include "polar.glsl"
#include "quaternion.glsl"
#include "symmetric.glsl"

layout(local_size_x_id = 0) in;
#define KEYSMITH_UINT_MEMBER(name) uint name;
layout(push_constant) uniform Counts { KEYSMITH_DECOMPOSE_COUNTS(KEYSMITH_UINT_MEMBER) } counts;

layout(std430, set = 0, binding = 0) readonly buffer SBuffer { float S[]; };
layout(std430, set = 0, binding = 1) readonly buffer TBuffer { float T[]; };
layout(std430, set = 0, binding = 2) writeonly buffer QuatBuffer { vec4 quat[]; };
layout(std430, set = 0, binding = 3) writeonly buffer LogBuffer { float log_sym[]; };
layout(std430, set = 0, binding = 4) writeonly buffer FlagBuffer { uint flagged[]; };

void main() {
  const uint i = gl_GlobalInvocationID.x, m = gl_GlobalInvocationID.y;
  if (i >= counts.triangles || m >= counts.examples) return;
  const uint item = m * counts.triangles + i;
  float s_rows[9], t_rows[9];
  for (int e = 0; e < 9; ++e) {
    s_rows[e] = S[9u * item + uint(e)];
    t_rows[e] = T[9u * item + uint(e)];
  }
  const mat3 Si = mat3_from_rows(s_rows), Ti = mat3_from_rows(t_rows);
  const mat3 C = cofactor(Si);
  const float det = dot(Si[0], C[0]);
  bool ok = abs(det) > 0.0 && is_finite(Si) && is_finite(Ti);
  mat3 R, Y;
  Sym L;
  // S^-1 = cofactor(S)^T / det S.
  if (ok) ok = polar_decomposition(Ti * (transpose(C) * (1.0 / det)), R, Y);
  if (ok) ok = sym_log(sym_from_mat3(Y), L);
  vec4 q = vec4(0.0, 0.0, 0.0, 1.0);
  if (ok) {
    q = quat_from_rotation(R);
  } else {
    L = Sym(vec3(0.0), vec3(0.0));
  }
  quat[item] = quat_to_storage(q);
  log_sym[6u * item] = L.d.x;
  log_sym[6u * item + 1u] = L.d.y;
  log_sym[6u * item + 2u] = L.d.z;
  log_sym[6u * item + 3u] = L.o.x;
  log_sym[6u * item + 4u] = L.o.y;
  log_sym[6u * item + 5u] = L.o.z;
  flagged[item] = ok ? 0u : 1u;
}
