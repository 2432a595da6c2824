// Blendshapes (include/keysmith/blendshapes.h): load, save, check, and the
// method's views of a set (host/api/blendshapes_data.h).
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "host/api/blendshapes_data.h"
#include "host/batch/output_writer.h"
#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/io/glb_writer.h"
#include "host/io/obj_folder_writer.h"

namespace keysmith {
namespace {

// Checks the neutral and names as a file's are, and every delta finite.
std::shared_ptr<Blendshapes::Data> make_data(Blendshapes::Vertices vertices, Blendshapes::Triangles triangles,
                                             std::vector<std::string> names, std::shared_ptr<const double> deltas,
                                             const std::string& label) {
  auto d = std::make_shared<Blendshapes::Data>();
  d->mesh.V = vertices;
  d->mesh.F = triangles;
  validate_neutral(d->mesh, label);
  validate_shape_names(names, label);
  const Eigen::Index n = vertices.rows();
  if (!names.empty() && !deltas) throw InputError(label + ": " + std::to_string(names.size()) + " names but no deltas");
  if (deltas) {
    const Eigen::Map<const Blendshapes::Deltas> D(deltas.get(), static_cast<Eigen::Index>(names.size()), 3 * n);
    for (Eigen::Index k = 0; k < D.rows(); ++k)
      if (!D.row(k).allFinite()) {
        Eigen::Index i = 0;
        while (i < D.cols() && std::isfinite(D(k, i))) ++i;
        throw InputError(label + ": shape " + std::to_string(k) + " '" + names[static_cast<size_t>(k)] + "' vertex " +
                         std::to_string(i / 3) + " has a non-finite coordinate");
      }
  }
  d->vertices = std::move(vertices);
  d->triangles = std::move(triangles);
  d->names = std::move(names);
  d->deltas = std::move(deltas);
  d->label = label;
  return d;
}

class BlendshapesSource final : public ShapeSource {
 public:
  explicit BlendshapesSource(const Blendshapes::Data& d) : d_(d) {}
  const std::string& path() const override { return d_.label; }
  const Mesh& neutral() const override { return d_.mesh; }
  const std::vector<std::string>& names() const override { return d_.names; }
  Eigen::MatrixXd shape(int k) const override {
    if (k < 0 || k >= shape_count()) throw std::out_of_range("shape index " + std::to_string(k));
    const Eigen::Index n = d_.mesh.V.rows();
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> delta(
        d_.deltas.get() + static_cast<Eigen::Index>(k) * 3 * n, n, 3);
    return d_.mesh.V + delta;
  }
  const SceneContext* scene() const override { return d_.scene ? &*d_.scene : nullptr; }

 private:
  const Blendshapes::Data& d_;
};

}  // namespace

Blendshapes::Blendshapes() : Blendshapes(std::make_shared<Data>()) {}

Blendshapes::Blendshapes(std::shared_ptr<const Data> data) : data_(std::move(data)) {}

Blendshapes::Blendshapes(Vertices vertices, Triangles triangles, std::vector<std::string> names, Deltas deltas,
                         const std::string& label) {
  if (deltas.rows() != static_cast<Eigen::Index>(names.size()) ||
      (deltas.rows() > 0 && deltas.cols() != 3 * vertices.rows()))
    throw InputError(label + ": deltas are " + std::to_string(deltas.rows()) + " x " + std::to_string(deltas.cols()) +
                     ", expected " + std::to_string(names.size()) + " x " + std::to_string(3 * vertices.rows()) +
                     " (one row of 3n values per name)");
  std::shared_ptr<const double> block;
  if (deltas.size() > 0) {
    auto owned = std::make_shared<Deltas>(std::move(deltas));
    block = std::shared_ptr<const double>(owned, owned->data());
  }
  data_ = make_data(std::move(vertices), std::move(triangles), std::move(names), std::move(block), label);
}

Blendshapes Blendshapes::borrow(Vertices vertices, Triangles triangles, std::vector<std::string> names,
                                const double* deltas, std::shared_ptr<const void> owner, const std::string& label) {
  std::shared_ptr<const double> block;
  if (!names.empty()) block = std::shared_ptr<const double>(std::move(owner), deltas);
  return Blendshapes(make_data(std::move(vertices), std::move(triangles), std::move(names), std::move(block), label));
}

Blendshapes Blendshapes::load(const std::string& path, const std::string& mesh) {
  const std::unique_ptr<ShapeSource> source = open_shape_source(path, mesh);
  const Eigen::Index n = source->vertex_count();
  auto deltas = std::make_shared<Deltas>(source->shape_count(), 3 * n);
  for (int k = 0; k < source->shape_count(); ++k) {
    const Eigen::MatrixXd X = source->shape(k) - source->neutral().V;
    Eigen::Map<Vertices>(deltas->row(k).data(), n, 3) = X;
  }
  std::shared_ptr<const double> block;
  if (deltas->size() > 0) block = std::shared_ptr<const double>(deltas, deltas->data());
  auto d = make_data(source->neutral().V, source->neutral().F, source->names(), std::move(block), path);
  if (source->scene()) d->scene = *source->scene();
  return Blendshapes(std::move(d));
}

void Blendshapes::save(const std::string& path, bool normals) const {
  const Data& d = *data_;
  GlbWriter::Storage storage;
  storage.normals = normals;
  if (d.scene) storage.scene = *d.scene;
  storage.reserve_json = GlbWriter::json_reserve_for(vertex_count(), d.names);
  if (!is_glb_output(path)) {
    if (!std::filesystem::path(path).extension().empty())
      throw InputError(path + ": cannot write: name a .glb file, or a folder (for OBJ files)");
    if (std::string why; !obj_folder_replaceable(path, why))
      throw InputError(path + ": cannot write: " + why +
                       "; give a new or empty folder (keysmith replaces only its own OBJ folder output)");
  }
  const std::unique_ptr<OutputWriter> out = open_output(path, d.mesh, storage);
  for (int k = 0; k < shape_count(); ++k) {
    const Eigen::MatrixXd X = shape(k);  // the writers take column-major positions: converted once
    const std::string& name = d.names[static_cast<size_t>(k)];
    out->add(name, X, out->prepare(name, X, k));
  }
  out->finish();
}

const Blendshapes::Vertices& Blendshapes::vertices() const { return data_->vertices; }
const Blendshapes::Triangles& Blendshapes::triangles() const { return data_->triangles; }
const std::vector<std::string>& Blendshapes::names() const { return data_->names; }
Eigen::Map<const Blendshapes::Deltas> Blendshapes::deltas() const {
  return {data_->deltas.get(), static_cast<Eigen::Index>(data_->names.size()), 3 * data_->vertices.rows()};
}
Blendshapes::Vertices Blendshapes::shape(int k) const { return BlendshapesSource(*data_).shape(k); }
int Blendshapes::find(const std::string& name) const {
  for (size_t k = 0; k < data_->names.size(); ++k)
    if (data_->names[k] == name) return static_cast<int>(k);
  return -1;
}
int Blendshapes::vertex_count() const { return static_cast<int>(data_->vertices.rows()); }
int Blendshapes::triangle_count() const { return static_cast<int>(data_->triangles.rows()); }
int Blendshapes::shape_count() const { return static_cast<int>(data_->names.size()); }
const std::string& Blendshapes::label() const { return data_->label; }

std::unique_ptr<ShapeSource> blendshapes_source(const Blendshapes& shapes) {
  return std::make_unique<BlendshapesSource>(shapes.data());
}

BlendshapeSet to_blendshape_set(const Blendshapes& shapes) {
  BlendshapeSet set;
  set.neutral = shapes.data().mesh;
  set.names = shapes.names();
  const BlendshapesSource source(shapes.data());
  for (int k = 0; k < shapes.shape_count(); ++k) set.shapes.push_back(source.shape(k));
  return set;
}

Blendshapes from_positions(const Blendshapes& neutral, const std::vector<std::string>& names,
                           const std::vector<const Eigen::MatrixXd*>& positions) {
  const Blendshapes::Data& n = neutral.data();
  const Eigen::Index count = n.mesh.V.rows();
  auto deltas = std::make_shared<Blendshapes::Deltas>(static_cast<Eigen::Index>(positions.size()), 3 * count);
  for (size_t k = 0; k < positions.size(); ++k)
    Eigen::Map<Blendshapes::Vertices>(deltas->row(static_cast<Eigen::Index>(k)).data(), count, 3) =
        *positions[k] - n.mesh.V;
  auto d = std::make_shared<Blendshapes::Data>(n);
  d->names = names;
  d->deltas = deltas->size() > 0 ? std::shared_ptr<const double>(deltas, deltas->data()) : nullptr;
  return Blendshapes(std::move(d));
}

}  // namespace keysmith
