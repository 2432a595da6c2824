// Region labels: one region for the whole mesh, or labels read from a file.
#include "host/regions.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <string_view>
#include <vector>

#include "host/errors.h"

namespace keysmith {

namespace {

std::string_view trim(std::string_view s) {
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; };
  while (!s.empty() && blank(s.front())) s.remove_prefix(1);
  while (!s.empty() && blank(s.back())) s.remove_suffix(1);
  return s;
}

// Label of a triangle from its vertices' labels: the majority, else (all three
// differ) the first vertex's.
int majority(int a, int b, int c) { return (b == c && a != b) ? b : a; }

}  // namespace

Regions single_region(int triangle_count) {
  Regions regions;
  regions.triangle_region = Eigen::VectorXi::Zero(triangle_count);
  regions.count = 1;
  regions.source = "whole mesh";
  return regions;
}

Regions read_regions(const std::string& path, const Eigen::MatrixXi& F, int vertex_count) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open file: " + std::strerror(errno));
  std::vector<int> labels;
  std::string raw;
  int line_number = 0;
  while (std::getline(in, raw)) {
    ++line_number;
    const std::string_view line = trim(std::string_view(raw).substr(0, raw.find('#')));
    if (line.empty()) continue;
    int label = 0;
    const auto [ptr, ec] = std::from_chars(line.data(), line.data() + line.size(), label);
    if (ec != std::errc() || ptr != line.data() + line.size())
      throw InputError(path + ": line " + std::to_string(line_number) + ": '" + std::string(line) +
                       "' is not an integer label");
    labels.push_back(label);
  }
  if (in.bad()) throw InputError(path + ": cannot read file");

  const auto triangle_count = static_cast<size_t>(F.rows());
  Regions regions;
  regions.source = path;  // callers prefix their own errors with it
  regions.triangle_region.resize(F.rows());
  // A count that fits both (#F == #V) is read per triangle, the direct form.
  if (labels.size() == triangle_count) {
    for (size_t f = 0; f < triangle_count; ++f) regions.triangle_region(static_cast<Eigen::Index>(f)) = labels[f];
  } else if (labels.size() == static_cast<size_t>(vertex_count)) {
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      regions.triangle_region(f) = majority(labels[static_cast<size_t>(F(f, 0))], labels[static_cast<size_t>(F(f, 1))],
                                            labels[static_cast<size_t>(F(f, 2))]);
  } else {
    throw InputError(path + ": " + std::to_string(labels.size()) + " labels, expected " +
                     std::to_string(triangle_count) + " (one per triangle) or " + std::to_string(vertex_count) +
                     " (one per vertex)");
  }

  // Renumber over the labels triangles actually carry, so no region is empty.
  std::vector<int> used(regions.triangle_region.data(), regions.triangle_region.data() + regions.triangle_region.size());
  std::sort(used.begin(), used.end());
  used.erase(std::unique(used.begin(), used.end()), used.end());
  for (Eigen::Index f = 0; f < regions.triangle_region.size(); ++f)
    regions.triangle_region(f) = static_cast<int>(
        std::lower_bound(used.begin(), used.end(), regions.triangle_region(f)) - used.begin());
  regions.count = std::max<int>(1, static_cast<int>(used.size()));
  return regions;
}

}  // namespace keysmith
