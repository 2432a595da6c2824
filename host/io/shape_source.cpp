// The format dispatch, the in-memory source and the one-call read over any
// source. The glTF source is in gltf_io.cpp, the OBJ folder source in obj_io.cpp.
#include "host/io/shape_source.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "host/core/errors.h"
#include "host/core/mesh.h"
#include "host/io/validate.h"

namespace keysmith {

namespace {

class MemoryShapeSource final : public ShapeSource {
 public:
  MemoryShapeSource(const BlendshapeSet& set, std::string path) : set_(set), path_(std::move(path)) {
    if (set.names.size() != set.shapes.size())
      throw InputError(path_ + ": " + std::to_string(set.names.size()) + " names for " +
                       std::to_string(set.shapes.size()) + " shapes");
    validate_neutral(set.neutral, path_);
    validate_shape_names(set.names, path_);
    diagonal_ = bounding_box_diagonal(set.neutral.V);
  }

  const std::string& path() const override { return path_; }
  const Mesh& neutral() const override { return set_.neutral; }
  const std::vector<std::string>& names() const override { return set_.names; }

  Eigen::MatrixXd shape(int k) const override {
    if (k < 0 || k >= shape_count())
      throw std::out_of_range(path_ + ": shape " + std::to_string(k) + " of " + std::to_string(shape_count()));
    const auto index = static_cast<size_t>(k);
    validate_expression(set_.shapes[index], set_.neutral, diagonal_, k, set_.names[index], path_);
    return set_.shapes[index];
  }

 private:
  const BlendshapeSet& set_;
  std::string path_;
  double diagonal_ = 0;  // of the neutral, for validate_expression
};

}  // namespace

int ShapeSource::find(const std::string& name) const {
  const std::vector<std::string>& all = names();
  const auto it = std::find(all.begin(), all.end(), name);
  return it == all.end() ? -1 : static_cast<int>(it - all.begin());
}


std::unique_ptr<ShapeSource> memory_shape_source(const BlendshapeSet& set, const std::string& path) {
  return std::make_unique<MemoryShapeSource>(set, path);
}

BlendshapeSet read_all_shapes(const ShapeSource& source) {
  BlendshapeSet set;
  set.neutral = source.neutral();
  set.names = source.names();
  set.shapes.reserve(set.names.size());
  for (int k = 0; k < source.shape_count(); ++k) set.shapes.push_back(source.shape(k));
  validate_blendshape_set(set, source.path());
  return set;
}

}  // namespace keysmith
