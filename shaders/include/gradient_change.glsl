// The change of Sumner's normal column for a triangle whose edges change by
// a1 = de1 and a2 = de2 (transfer_changes.comp, and retarget_changes.comp for
// its pose-space weights; gradient_change of compute/cpu/cpu_backend.cpp):
// taken from the change of the cross product, so it is exact zero for an
// undeformed triangle and accurate for a small change. e1, e2 are the rest
// edges, c = e1 x e2, c_norm = |c|, s = sqrt|c|. A deformed triangle that
// collapses has a zero normal column (tri::triangle_frame): dn = -n.
#ifndef KEYSMITH_GRADIENT_CHANGE_GLSL
#define KEYSMITH_GRADIENT_CHANGE_GLSL

// tri::kDegenerateRatio, the test of shaders/deformation_gradients.comp.
const float kDegenerateRatio = 1e-12;

vec3 normal_change(vec3 e1, vec3 e2, vec3 c, float c_norm, float s, vec3 a1, vec3 a2) {
  // dc = e1 x de2 + de1 x e2 + de1 x de2 = (e1 + de1) x (e2 + de2) - c.
  const vec3 dc = cross(e1, a2) + cross(a1, e2) + cross(a1, a2);
  const vec3 q = c + dc;  // c' of the deformed triangle
  const float q_norm = length(q);
  const vec3 f1 = e1 + a1, f2 = e2 + a2;
  if (!(q_norm > kDegenerateRatio * (dot(f1, f1) + dot(f2, f2)))) return -c / s;
  // n' - n = dc / s' + c (1/s' - 1/s), s = sqrt|c|, with
  // 1/s' - 1/s = -(|c'|^2 - |c|^2) / ((|c| + |c'|)(s + s') s s').
  const float s2 = sqrt(q_norm);
  const float grow = 2.0 * dot(c, dc) + dot(dc, dc);
  return dc / s2 - c * (grow / ((c_norm + q_norm) * (s + s2) * s * s2));
}

#endif
