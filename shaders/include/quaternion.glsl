// Unit quaternions for the rotation part of the blend (docs/method.md §4). In
// registers a quaternion is vec4(x, y, z, w); in storage it is (w, x, y, z)
// (compute/kernels.h). Mirrors tri::rotation_quaternion,
// tri::half_rotation_vector and tri::quaternion_exp of
// compute/math/triangle_math.h, and Eigen's toRotationMatrix.
#ifndef KEYSMITH_QUATERNION_GLSL
#define KEYSMITH_QUATERNION_GLSL

vec4 quat_from_storage(vec4 wxyz) { return vec4(wxyz.y, wxyz.z, wxyz.w, wxyz.x); }
vec4 quat_to_storage(vec4 q) { return vec4(q.w, q.x, q.y, q.z); }

// Quaternion of a rotation matrix (Shepperd's method, as Eigen: the largest of
// w, x, y, z is taken from the diagonal so that no square root of a small
// difference is needed), normalised and on the short arc (w >= 0) so that
// its logarithm (quat_log) takes the smaller angle.
vec4 quat_from_rotation(mat3 R) {
  // R[c][r] is element (r, c).
  const float t = R[0][0] + R[1][1] + R[2][2];
  vec4 q;
  if (t > 0.0) {
    const float s = sqrt(t + 1.0);
    const float h = 0.5 / s;
    q = vec4((R[1][2] - R[2][1]) * h, (R[2][0] - R[0][2]) * h, (R[0][1] - R[1][0]) * h, 0.5 * s);
  } else if (R[0][0] >= R[1][1] && R[0][0] >= R[2][2]) {
    const float s = sqrt(R[0][0] - R[1][1] - R[2][2] + 1.0);
    const float h = 0.5 / s;
    q = vec4(0.5 * s, (R[0][1] + R[1][0]) * h, (R[0][2] + R[2][0]) * h, (R[1][2] - R[2][1]) * h);
  } else if (R[1][1] >= R[2][2]) {
    const float s = sqrt(R[1][1] - R[2][2] - R[0][0] + 1.0);
    const float h = 0.5 / s;
    q = vec4((R[0][1] + R[1][0]) * h, 0.5 * s, (R[1][2] + R[2][1]) * h, (R[2][0] - R[0][2]) * h);
  } else {
    const float s = sqrt(R[2][2] - R[0][0] - R[1][1] + 1.0);
    const float h = 0.5 / s;
    q = vec4((R[0][2] + R[2][0]) * h, (R[1][2] + R[2][1]) * h, 0.5 * s, (R[0][1] - R[1][0]) * h);
  }
  q = normalize(q);
  return q.w < 0.0 ? -q : q;
}

// atan2(y, x) for y >= 0, and (sin h, cos h), to a few float ULP on every
// device. GLSL's atan, sin and cos have implementation-defined accuracy (the
// Vulkan spec allows 4096 ULP for atan and 2^-11 absolute for sin and cos),
// and on lavapipe they cost 5e-6 in a blended rotation. These are Cephes'
// atanf, sinf and cosf: octant reduction and minimax polynomials.
float atan2_upper(float y, float x) {
  const float big = max(y, abs(x)), small = min(y, abs(x));
  float t = big > 0.0 ? small / big : 0.0;  // in [0, 1]
  float base = 0.0;
  if (t > 0.41421356) {  // tan(pi / 8): reduce by pi / 4
    t = (t - 1.0) / (t + 1.0);
    base = 0.78539816;
  }
  const float z = t * t;
  const float p = (((8.05374449538e-2 * z - 1.38776856032e-1) * z + 1.99777106478e-1) * z - 3.33329491539e-1) * z;
  float a = base + (p * t + t);
  if (y > abs(x)) a = 1.57079633 - a;
  return x < 0.0 ? 3.14159265 - a : a;
}

vec2 sin_cos(float h) {
  // h = k pi/2 + r with |r| <= pi/4; pi/2 split in three parts (Cody & Waite)
  // so that r keeps its low bits; `precise` forbids reassociating them.
  const float k = round(h * 0.63661977);
  precise float r = h - k * 1.5703125;
  r = r - k * 4.837512969970703125e-4;
  r = r - k * 7.54978995489188216e-8;
  const float z = r * r;
  const float s = r + r * z * ((-1.9515295891e-4 * z + 8.3321608736e-3) * z - 1.6666654611e-1);
  const float c =
      1.0 - 0.5 * z + z * z * ((2.443315711809948e-5 * z - 1.388731625493765e-3) * z + 4.166664568298827e-2);
  const int quadrant = int(k) & 3;
  if (quadrant == 0) return vec2(s, c);
  if (quadrant == 1) return vec2(c, -s);
  if (quadrant == 2) return vec2(-s, -c);
  return vec2(-c, s);
}

// log q = h a for q = (sin h a, cos h) with w >= 0: half the rotation vector.
// Below a vector part of 1e-6, h / sin h = 1 to float rounding (the neglected
// term is h^2 / 6 < 2e-13), so the vector part itself is returned.
vec3 quat_log(vec4 q) {
  const float s = length(q.xyz);
  if (s < 1e-6) return q.xyz;
  return (atan2_upper(s, q.w) / s) * q.xyz;
}

// exp(v) = (sin |v| v / |v|, cos |v|), the inverse of quat_log. Below 1e-6
// the first-order form (v, 1), normalised, equals it to float rounding (the
// neglected terms are of order |v|^2 = 1e-12); the CPU reference is exact in
// double.
vec4 quat_exp(vec3 v) {
  const float s = length(v);
  if (s < 1e-6) return normalize(vec4(v, 1.0));
  const vec2 sc = sin_cos(s);
  return vec4(sc.x * (v / s), sc.y);
}

// Rotation matrix of a unit quaternion.
mat3 quat_to_mat3(vec4 q) {
  const float x = q.x, y = q.y, z = q.z, w = q.w;
  return mat3(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w),   // column 0
              2.0 * (x * y - z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + x * w),   // column 1
              2.0 * (x * z + y * w), 2.0 * (y * z - x * w), 1.0 - 2.0 * (x * x + y * y));  // column 2
}

#endif
