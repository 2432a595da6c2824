// Region labels: one region for the whole mesh, or labels read from a text
// file or painted on a glTF mesh.
#include "host/io/regions.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <filesystem>
#include <optional>
#include <string_view>
#include <vector>

#include "host/core/errors.h"
#include "host/core/text_lines.h"
#include "host/io/gltf_labels.h"

namespace keysmith {

namespace {

// Label of a triangle from its vertices' labels: the majority, else (all three
// differ) the first vertex's.
int majority(int a, int b, int c) { return (b == c && a != b) ? b : a; }

// Triangle labels from vertex labels (#V), by majority().
Eigen::VectorXi triangle_majority(const Eigen::Ref<const Eigen::VectorXi>& vertex_labels, const Eigen::MatrixXi& F) {
  Eigen::VectorXi triangle_labels(F.rows());
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    triangle_labels(f) = majority(vertex_labels(F(f, 0)), vertex_labels(F(f, 1)), vertex_labels(F(f, 2)));
  return triangle_labels;
}

// Renumbers over the labels triangles actually carry, so no region is empty.
Regions renumbered(const Eigen::Ref<const Eigen::VectorXi>& triangle_labels, std::string source) {
  std::vector<int> used(triangle_labels.begin(), triangle_labels.end());
  std::sort(used.begin(), used.end());
  used.erase(std::unique(used.begin(), used.end()), used.end());
  Regions regions;
  regions.triangle_region.resize(triangle_labels.size());
  for (Eigen::Index f = 0; f < triangle_labels.size(); ++f)
    regions.triangle_region(f) =
        static_cast<int>(std::lower_bound(used.begin(), used.end(), triangle_labels(f)) - used.begin());
  regions.count = std::max<int>(1, static_cast<int>(used.size()));
  regions.source = std::move(source);
  return regions;
}

// `.glb` / `.gltf` in any case, as read_blendshape_set would read it.
bool is_gltf_path(const std::string& path) {
  std::string extension = std::filesystem::path(path).extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension == ".glb" || extension == ".gltf";
}

// Labels painted per vertex on a glTF mesh, usually the target itself.
Regions read_painted_regions(const std::string& path, const Eigen::MatrixXi& F, int vertex_count) {
  const std::string attribute(kPaintedRegionAttribute);
  const std::optional<Eigen::VectorXi> labels = read_gltf_vertex_labels(path, attribute);
  if (!labels) throw InputError(path + ": no " + attribute + " vertex attribute (painted region labels)");
  if (labels->size() != vertex_count)
    throw InputError(path + ": " + attribute + " has " + std::to_string(labels->size()) + " labels for " +
                     std::to_string(vertex_count) + " target vertices");
  return renumbered(triangle_majority(*labels, F), "painted labels (" + attribute + " of " + path + ")");
}

}  // namespace

void check_region_count(const Regions& regions, Eigen::Index triangle_count, const std::string& mesh) {
  if (regions.triangle_region.size() != triangle_count)
    throw InputError(regions.source + ": " + std::to_string(regions.triangle_region.size()) + " region labels for " +
                     std::to_string(triangle_count) + " " + mesh + " triangles");
  for (Eigen::Index i = 0; i < triangle_count; ++i)
    if (regions.triangle_region(i) < 0 || regions.triangle_region(i) >= regions.count)
      throw InputError(regions.source + ": triangle " + std::to_string(i) + " has region " +
                       std::to_string(regions.triangle_region(i)) + ", expected 0.." +
                       std::to_string(regions.count - 1));
}

Regions single_region(int triangle_count) {
  Regions regions;
  regions.triangle_region = Eigen::VectorXi::Zero(triangle_count);
  regions.count = 1;
  regions.source = "whole mesh";
  return regions;
}

Regions read_regions(const std::string& path, const Eigen::MatrixXi& F, int vertex_count) {
  if (is_gltf_path(path)) return read_painted_regions(path, F, vertex_count);

  std::vector<int> labels;
  read_text_lines(path, Comments::trailing, [&](int line_number, std::string_view line) {
    int label = 0;
    const auto [ptr, ec] = std::from_chars(line.data(), line.data() + line.size(), label);
    if (ec != std::errc() || ptr != line.data() + line.size())
      throw InputError(path + ": line " + std::to_string(line_number) + ": '" + std::string(line) +
                       "' is not an integer label");
    labels.push_back(label);
  });

  const auto triangle_count = static_cast<size_t>(F.rows());
  const Eigen::Map<const Eigen::VectorXi> read(labels.data(), static_cast<Eigen::Index>(labels.size()));
  // A count that fits both (#F == #V) is read per triangle, the direct form.
  // The source is the bare path: callers prefix their own errors with it.
  if (labels.size() == triangle_count) return renumbered(read, path);
  if (labels.size() == static_cast<size_t>(vertex_count)) return renumbered(triangle_majority(read, F), path);
  throw InputError(path + ": " + std::to_string(labels.size()) + " labels, expected " + std::to_string(triangle_count) +
                   " (one per triangle) or " + std::to_string(vertex_count) + " (one per vertex)");
}

}  // namespace keysmith
