#version 450
// The retarget chain's gradient changes (compute/chains.h, docs/method.md
// §3-§5) for every triangle of every shape of a chunk: the triangle weights
// w = mixing.row(i) * W (soft or hard region borders: dense or sparse rows), the
// blend Blend = Rot Sym of the examples (§4) as Blend - I, and the corrected
// gradient's change C = Blend J - I in delta form, from the displacement D
// (X = X0 + D):
//   Blend - I = (R - I)(I + E) + E,  E = exp(L) - I (sym_expm1), R - I from the quaternion,
//   C = (Blend - I)(I + dJ) + dJ,    dJ = de1 r1^T + de2 r2^T,
// with r1, r2 the first two rows of V^-1. dJ leaves out J's normal column:
// only C g_c for the gradient-operator vectors g_c (which lie in the rest
// triangle's plane, where the normal column's row r3 vanishes) reaches the
// right-hand side, and there this C gives (Blend J - I) g_c exactly, so float
// rounds the correction rather than the identity. Mirrors retarget_blocks of
// compute/cpu/cpu_backend.cpp; gradient_rhs.comp then gathers A^T C through
// the identity rows and vertex_weights.comp averages w per vertex.
//
// Pose-space weights (compute/pose_space.h, mix_pose_space_row), for the
// shapes pose_of marks: w_m += s (k_m / (k_0 + sum k) - w_m) per triangle,
// k_0 = exp(-|J - I|^2 / h^2), k_m = exp(-|J - S_m|^2 / h^2) relative to the
// nearest, with J - I = [de1 de2 dn] V^-1 in full (gradient_change.glsl) and
// scaled by 1/h, as the planes (S_m - I) / h are, so that the exponents are
// the squared distances. The kernel's sum comes first, over every example;
// each weight is then mixed as its block of examples is formed.
//
// Bindings (set 0, std430, flat arrays):
//   0 readonly  int   F[3 * triangles]                    vertex indices
//   1 readonly  float G[6 * triangles]                    rows r1, r2 of each V^-1
//   2 readonly  float maps[examples][10][triangles]       planes: half rotation angle h (q = (cos h, sin h a)),
//                                                         axis a (3), log Y (6: xx, yy, zz, xy, xz, yz)
//   3 readonly  int   mix_offset[triangles + 1]           sparse: where each row's entries start
//   4 readonly  uint  mix[]                               the mixing matrix: dense (mix_dense = 1),
//                                                         float bits, mix[r * triangles + i] = M(i, r)
//                                                         (most regions in every row: soft borders);
//                                                         sparse, (region, float bits) pairs from
//                                                         2 mix_offset[i] (hard borders: one per row)
//   5 readonly  float W[shapes][regions * examples]       region weights, row-major
//   6 readonly  float D[shapes][3 * vertices]             displacements
//   7 writeonly float C[shapes][9 * triangles]            Blend J - I as above, row-major
//   8 writeonly float weights[shapes][triangles * examples]
//   9 readonly  float pose_rest[16 * triangles]           per triangle: e1 (3), e2 (3), c = e1 x e2 (3), |c|,
//                                                         sqrt|c|, valid, row r3 of V^-1 (3), s = share x
//                                                         evidence (0: no pose-space weights there)
//  10 readonly  float pose_examples[examples][9][triangles]  planes of (S_m - I) / h, row-major entries
//  11 readonly  uint  pose_of[shapes]                     1 where a shape mixes in the pose-space weights
// Dispatch: x over triangles, y over shapes (local size 1 in y).
#extension GL_GOOGLE_include_directive : require
#include "push_constants.h"
#include "gradient_change.glsl"
#include "kernel_exp.glsl"
#include "mat3.glsl"
#include "quaternion.glsl"
#include "symmetric.glsl"

layout(local_size_x_id = 0) in;
#define KEYSMITH_UINT_MEMBER(name) uint name;
layout(push_constant) uniform Counts { KEYSMITH_RETARGET_CHANGE_COUNTS(KEYSMITH_UINT_MEMBER) } counts;

layout(std430, set = 0, binding = 0) readonly buffer FBuffer { int F[]; };
layout(std430, set = 0, binding = 1) readonly buffer GBuffer { float G[]; };
layout(std430, set = 0, binding = 2) readonly buffer MapBuffer { float maps[]; };
layout(std430, set = 0, binding = 3) readonly buffer MixOffsetBuffer { int mix_offset[]; };
layout(std430, set = 0, binding = 4) readonly buffer MixBuffer { uint mix[]; };
layout(std430, set = 0, binding = 5) readonly buffer WBuffer { float W[]; };
layout(std430, set = 0, binding = 6) readonly buffer DBuffer { float D[]; };
layout(std430, set = 0, binding = 7) writeonly buffer CBuffer { float C[]; };
layout(std430, set = 0, binding = 8) writeonly buffer WeightBuffer { float weights[]; };
layout(std430, set = 0, binding = 9) readonly buffer PoseRestBuffer { float pose_rest[]; };
layout(std430, set = 0, binding = 10) readonly buffer PoseExampleBuffer { float pose_examples[]; };
layout(std430, set = 0, binding = 11) readonly buffer PoseOfBuffer { uint pose_of[]; };

// Examples whose weights one pass over the mixing row accumulates: the row is
// read once per kBlock examples (a face has about 5 to 8), and the weights
// stay in registers.
const uint kBlock = 8u;

vec3 displacement(uint shape, int v) {
  const uint at = shape * 3u * counts.vertices + 3u * uint(v);
  return vec3(D[at], D[at + 1u], D[at + 2u]);
}

float map_plane(uint m, uint plane, uint i) { return maps[(m * 10u + plane) * counts.triangles + i]; }

vec3 pose_vec3(uint i, uint at) {
  return vec3(pose_rest[16u * i + at], pose_rest[16u * i + at + 1u], pose_rest[16u * i + at + 2u]);
}

// |(J - I) / h - (S_m - I) / h|^2 of triangle i.
float pose_distance(uint m, uint i, float dJ[9]) {
  float d = 0.0;
  for (uint a = 0u; a < 9u; ++a) {
    const float e = dJ[a] - pose_examples[(m * 9u + a) * counts.triangles + i];
    d += e * e;
  }
  return d;
}

void main() {
  // The group's shape: gl_WorkGroupID.y (local size 1 in y), the same for
  // the whole group, so the dense loop's W loads below have one address per
  // group (a broadcast on a GPU).
  const uint i = gl_GlobalInvocationID.x, k = gl_WorkGroupID.y;
  if (i >= counts.triangles || k >= counts.shapes) return;
  const uint P = counts.examples;
  const uint W_at = k * counts.regions * P, w_at = (k * counts.triangles + i) * P;
  const vec3 p0 = displacement(k, F[3u * i]);
  const vec3 d1 = displacement(k, F[3u * i + 1u]) - p0, d2 = displacement(k, F[3u * i + 2u]) - p0;
  const vec3 r1 = vec3(G[6u * i], G[6u * i + 1u], G[6u * i + 2u]);
  const vec3 r2 = vec3(G[6u * i + 3u], G[6u * i + 4u], G[6u * i + 5u]);
  // The pose-space kernel: the nearest exponent and the sum, over all examples.
  const float share = pose_of[k] != 0u ? pose_rest[16u * i + 15u] : 0.0;
  float dJ[9];
  float nearest = 0.0, inv_sum = 0.0;
  if (share > 0.0) {
    const vec3 dn = normal_change(pose_vec3(i, 0u), pose_vec3(i, 3u), pose_vec3(i, 6u), pose_rest[16u * i + 9u],
                                  pose_rest[16u * i + 10u], d1, d2);
    const vec3 r3 = pose_vec3(i, 12u);
    const float inv_h = uintBitsToFloat(counts.pose_inverse_width);
    float d0 = 0.0;
    for (int r = 0; r < 3; ++r) {
      const vec3 row = (d1[r] * r1 + d2[r] * r2 + dn[r] * r3) * inv_h;
      dJ[3 * r] = row.x, dJ[3 * r + 1] = row.y, dJ[3 * r + 2] = row.z;
      d0 += dot(row, row);
    }
    nearest = d0;
    for (uint m = 0u; m < P; ++m) nearest = min(nearest, pose_distance(m, i, dJ));
    float sum = exp_nonpositive(nearest - d0);
    for (uint m = 0u; m < P; ++m) sum += exp_nonpositive(nearest - pose_distance(m, i, dJ));
    inv_sum = 1.0 / sum;
  }
  // Rot = exp(v), v = sum of w_m log q_m, L = sum of w_m log Y_m: sums, so
  // the order of the examples does not matter.
  vec3 v = vec3(0.0);
  Sym L = Sym(vec3(0.0), vec3(0.0));
  for (uint m0 = 0u; m0 < P; m0 += kBlock) {
    float w[kBlock];
    for (uint j = 0u; j < kBlock; ++j) w[j] = 0.0;
    if (counts.mix_dense != 0u) {
      // Every region in step across the group: one W entry for all, and the
      // group's mixing values side by side.
      for (uint r = 0u; r < counts.regions; ++r) {
        const float value = uintBitsToFloat(mix[r * counts.triangles + i]);
        const uint at = W_at + r * P + m0;
        for (uint j = 0u; j < kBlock; ++j)
          if (m0 + j < P) w[j] += value * W[at + j];
      }
    } else {
      for (int e = mix_offset[i]; e < mix_offset[i + 1u]; ++e) {
        const float value = uintBitsToFloat(mix[2u * uint(e) + 1u]);
        const uint at = W_at + mix[2u * uint(e)] * P + m0;
        for (uint j = 0u; j < kBlock; ++j)
          if (m0 + j < P) w[j] += value * W[at + j];
      }
    }
    for (uint j = 0u; j < kBlock && m0 + j < P; ++j) {
      const uint m = m0 + j;
      if (share > 0.0) w[j] += share * (exp_nonpositive(nearest - pose_distance(m, i, dJ)) * inv_sum - w[j]);
      weights[w_at + m] = w[j];
      // log q_m = h a: h and a come from the host in double (no arc tangent here).
      const vec3 axis = vec3(map_plane(m, 1u, i), map_plane(m, 2u, i), map_plane(m, 3u, i));
      v += (w[j] * map_plane(m, 0u, i)) * axis;
      L.d += w[j] * vec3(map_plane(m, 4u, i), map_plane(m, 5u, i), map_plane(m, 6u, i));
      L.o += w[j] * vec3(map_plane(m, 7u, i), map_plane(m, 8u, i), map_plane(m, 9u, i));
    }
  }
  const Sym E = sym_expm1(L);
  // R - I of the unit quaternion (v, a): 2 a [v]x + 2 [v]x^2; GLSL's mat3 is
  // column-major, so each vec3 below is a column.
  const vec4 q = quat_exp(v);
  const float x = q.x, y = q.y, z = q.z, a = q.w;
  const mat3 Rm = mat3(-2.0 * (y * y + z * z), 2.0 * (x * y + a * z), 2.0 * (x * z - a * y),   // column 0
                       2.0 * (x * y - a * z), -2.0 * (x * x + z * z), 2.0 * (y * z + a * x),   // column 1
                       2.0 * (x * z + a * y), 2.0 * (y * z - a * x), -2.0 * (x * x + y * y));  // column 2
  const mat3 Em = sym_to_mat3(E);
  const mat3 B = Rm + Em + Rm * Em;  // Blend - I = (R - I)(I + E) + E

  // C = B + (B de1 + de1) r1^T + (B de2 + de2) r2^T.
  const vec3 u1 = B * d1 + d1, u2 = B * d2 + d2;
  const uint at = 9u * (k * counts.triangles + i);
  for (int r = 0; r < 3; ++r) {
    const vec3 row = vec3(B[0][r], B[1][r], B[2][r]) + u1[r] * r1 + u2[r] * r2;
    C[at + 3u * uint(r)] = row.x;
    C[at + 3u * uint(r) + 1u] = row.y;
    C[at + 3u * uint(r) + 2u] = row.z;
  }
}
