// The push constants of every shader, as one member list per kernel: included
// by the shaders (GLSL) and by compute/vulkan/vulkan_backend.cpp (C++), so the
// two declarations of each block are one. Every member is a 32-bit unsigned
// integer, which both languages lay out at consecutive 4-byte offsets; the
// C++ side static_asserts that its struct has exactly that size.
//
// Each list is an X-macro: KEYSMITH_<KERNEL>_COUNTS(M) expands M(name) once
// per member, in block order.
#ifndef KEYSMITH_PUSH_CONSTANTS_H
#define KEYSMITH_PUSH_CONSTANTS_H

#define KEYSMITH_GRADIENT_COUNTS(M) M(triangles) M(vertices) M(shapes)
// sources: rows of each gradient field
#define KEYSMITH_RHS_COUNTS(M) M(vertices) M(sources) M(shapes)
#define KEYSMITH_DECOMPOSE_COUNTS(M) M(triangles) M(examples)
#define KEYSMITH_SUM_COUNTS(M) M(vertices) M(regions) M(examples) M(shapes)
#define KEYSMITH_BLEND_COUNTS(M) M(triangles) M(examples) M(shapes)
// The native chains (compute/chains.h): transfer_changes.comp,
// retarget_changes.comp and vertex_weights.comp; their gathers are
// gradient_rhs.comp's.
#define KEYSMITH_TRANSFER_CHANGE_COUNTS(M) M(triangles) M(vertices) M(shapes)
// mix_dense: 1 when the mixing matrix is stored dense (retarget_changes.comp);
// pose_inverse_width: 1/h of the pose-space kernel, as float bits.
#define KEYSMITH_RETARGET_CHANGE_COUNTS(M) M(triangles) M(vertices) M(regions) M(examples) M(shapes) M(mix_dense) \
  M(pose_inverse_width)
#define KEYSMITH_VERTEX_WEIGHT_COUNTS(M) M(vertices) M(triangles) M(examples) M(shapes)

#endif
