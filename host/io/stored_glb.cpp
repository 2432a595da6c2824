#include "host/io/stored_glb.h"

#include "host/core/errors.h"
#include "host/io/gltf_document.h"
#include "host/io/gltf_io.h"

namespace keysmith {

struct StoredGlb::Impl {
  std::unique_ptr<ShapeSource> source;  // the neutral and names, checked as every reader checks them
  std::unique_ptr<gltf::Document> document;
};

StoredGlb::StoredGlb(const std::string& path) : impl_(std::make_unique<Impl>()) {
  impl_->source = open_gltf_source(path);
  impl_->document = std::make_unique<gltf::Document>(path);
  const auto& mesh = impl_->document->mesh();
  if (!mesh || mesh->primitives.size() != 1)
    throw InputError(path + ": has " + std::to_string(mesh ? mesh->primitives.size() : 0) +
                     " primitives in its first mesh; a file keysmith wrote has one");
  if (mesh->primitives[0].target_positions.size() != impl_->source->names().size())
    throw InputError(path + ": its morph targets and their names do not match");
}

StoredGlb::~StoredGlb() = default;

const std::string& StoredGlb::path() const { return impl_->source->path(); }
const Mesh& StoredGlb::neutral() const { return impl_->source->neutral(); }
const std::vector<std::string>& StoredGlb::names() const { return impl_->source->names(); }
const std::string& StoredGlb::asset_extras() const { return impl_->document->asset_extras(); }
const SceneContext& StoredGlb::scene() const { return *impl_->source->scene(); }

std::vector<float> StoredGlb::delta(int k) const {
  const gltf::Document& doc = *impl_->document;
  const int accessor = doc.mesh()->primitives[0].target_positions.at(static_cast<size_t>(k));
  const std::string what = "morph target " + std::to_string(k) + " '" + names()[static_cast<size_t>(k)] + "'";
  if (accessor < 0) throw InputError(path() + ": " + what + " has no POSITION");
  const gltf::AccessorPlan plan = doc.plan(accessor);
  if (doc.accessors()[static_cast<size_t>(accessor)].component_type != 5126)  // FLOAT
    throw InputError(path() + ": " + what + " is not float32, as keysmith writes it");
  if (plan.components != 3 || plan.count != static_cast<std::uint64_t>(neutral().V.rows()))
    throw InputError(path() + ": " + what + " is not one VEC3 per vertex");
  // Float32 values widened to double are exact, so narrowing them back is too.
  const std::vector<double> values = doc.read(plan, what);
  return std::vector<float>(values.begin(), values.end());
}

}  // namespace keysmith
