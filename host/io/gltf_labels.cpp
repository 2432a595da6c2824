// Per-vertex integer labels of a glTF mesh, decoded by the same document and
// accessor code as the shapes (gltf_document.h).
#include "host/io/gltf_labels.h"

#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "host/core/errors.h"
#include "host/io/gltf_document.h"

namespace keysmith {

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& cause) { throw InputError(path + ": " + cause); }

bool is_label_type(int component_type) {
  return component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
         component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ||
         component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT || component_type == TINYGLTF_COMPONENT_TYPE_FLOAT;
}

}  // namespace

std::optional<Eigen::VectorXi> read_gltf_vertex_labels(const std::string& path, const std::string& attribute) {
  const gltf::Document doc(path);
  if (!doc.mesh()) fail(path, "the file has no mesh");
  const std::vector<gltf::Primitive>& primitives = doc.mesh()->primitives;
  const auto has_attribute = [&](const gltf::Primitive& prim) { return prim.attributes.count(attribute) > 0; };
  if (std::none_of(primitives.begin(), primitives.end(), has_attribute)) return std::nullopt;

  // Concatenated in primitive order, so label i belongs to vertex i of read_gltf.
  std::vector<int> labels;
  const bool several = primitives.size() > 1;
  const std::vector<gltf::Accessor>& accessors = doc.accessors();
  for (size_t p = 0; p < primitives.size(); ++p) {
    const gltf::Primitive& prim = primitives[p];
    const std::string what = several ? "primitive " + std::to_string(p) + " " + attribute : attribute;
    const auto found = prim.attributes.find(attribute);
    if (found == prim.attributes.end())
      fail(path, "primitive " + std::to_string(p) + " has no " + attribute + " attribute, other primitives do");
    const int index = found->second;
    if (index < 0 || static_cast<size_t>(index) >= accessors.size())
      fail(path, what + " refers to missing accessor " + std::to_string(index));
    const gltf::Accessor& a = accessors[static_cast<size_t>(index)];
    if (a.type != TINYGLTF_TYPE_SCALAR || !is_label_type(a.component_type))
      fail(path, what + " is not an unsigned byte/short/int or float SCALAR accessor");
    // A normalized accessor means fractions in [0, 1], not labels.
    if (a.normalized) fail(path, what + " is normalized; labels must be plain integers");
    // Only a count equal to POSITION's lines the labels up with vertices.
    const auto position = prim.attributes.find("POSITION");
    if (position != prim.attributes.end() && position->second >= 0 &&
        static_cast<size_t>(position->second) < accessors.size() &&
        accessors[static_cast<size_t>(position->second)].count != a.count)
      fail(path, what + " has " + std::to_string(a.count) + " elements, POSITION has " +
                     std::to_string(accessors[static_cast<size_t>(position->second)].count));

    for (const double value : doc.read_accessor(index)) {
      // NaN fails every comparison, so it is caught here too.
      if (!(value >= 0.0 && value <= static_cast<double>(std::numeric_limits<int>::max()) &&
            value == std::floor(value))) {
        std::ostringstream shown;
        shown << std::setprecision(10) << value;
        fail(path, attribute + " vertex " + std::to_string(labels.size()) + " has label " + shown.str() +
                       ", not a whole number in 0.." + std::to_string(std::numeric_limits<int>::max()));
      }
      labels.push_back(static_cast<int>(value));
    }
  }
  return Eigen::Map<const Eigen::VectorXi>(labels.data(), static_cast<Eigen::Index>(labels.size()));
}

}  // namespace keysmith
