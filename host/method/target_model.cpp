#include "host/method/target_model.h"

#include "host/core/mesh_ops.h"

namespace keysmith {

TargetModel prepare_target(const BlendshapeSet& target) {
  TargetModel t;
  t.set = &target;
  t.diagonal = principal_diagonal(target.neutral.V);
  // Coincident within 1e-9 of the diagonal in every shape: float32 files
  // store seam copies bit-identically, so this only absorbs rounding.
  t.weld = weld_coincident_vertices(target.neutral.V, target.shapes, 1e-9 * t.diagonal);
  t.V0 = t.weld.to_welded_positions(target.neutral.V);
  t.rest = compute_rest_frames(t.V0, t.weld.to_welded_faces(target.neutral.F));
  t.identity_rows = identity_pairs(t.rest, t.weld.welded_count());
  t.identity_system = std::make_unique<PoissonSystem>(t.V0, t.rest, t.identity_rows);
  return t;
}

std::vector<std::string> target_notes(const TargetModel& target, const std::string& target_path) {
  std::vector<std::string> notes;
  if (target.weld.merged_count() > 0)
    notes.push_back(target_path + ": welded " + std::to_string(target.weld.merged_count()) +
                    " coincident vertices for the solve (file vertex order kept)");
  if (target.rest.degenerate_count > 0)
    notes.push_back(target_path + ": " + std::to_string(target.rest.degenerate_count) +
                    " degenerate target triangles were left out of the energy");
  notes.push_back(target_path + ": " + std::to_string(target.identity_system->piece_count()) +
                  " connected piece(s), each anchored to the neutral's place");
  return notes;
}

}  // namespace keysmith
