// A glTF model built by hand with tinygltf, for the I/O tests that need what
// keysmith's writer never writes (strides, offsets, sparse accessors without a
// bufferView, several primitives): buffer views appended 4-byte aligned to
// buffer 0, accessors over them, sparse entries on an accessor. And a GLB's
// JSON rewritten in place (nodes, meshes, extras a test adds to a written file).
#pragma once

#include <tiny_gltf.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <functional>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace keysmith::testing {

struct GltfBuilder {
  tinygltf::Model model;

  GltfBuilder() {
    model.asset.version = "2.0";
    model.buffers.emplace_back();
  }

  // `size` bytes as a new bufferView (`stride` 0: tightly packed); its index.
  int add_view(const void* bytes, size_t size, size_t stride = 0) {
    std::vector<unsigned char>& data = model.buffers[0].data;
    data.resize((data.size() + 3) / 4 * 4);
    tinygltf::BufferView bv;
    bv.buffer = 0;
    bv.byteOffset = data.size();
    bv.byteLength = size;
    bv.byteStride = stride;
    data.insert(data.end(), static_cast<const unsigned char*>(bytes), static_cast<const unsigned char*>(bytes) + size);
    model.bufferViews.push_back(bv);
    return static_cast<int>(model.bufferViews.size() - 1);
  }

  // `view` -1: an accessor without a bufferView (zeros, then its sparse entries).
  int add_accessor(int view, size_t offset, int component, int type, size_t count) {
    tinygltf::Accessor a;
    a.bufferView = view;
    a.byteOffset = offset;
    a.componentType = component;
    a.type = type;
    a.count = count;
    model.accessors.push_back(a);
    return static_cast<int>(model.accessors.size() - 1);
  }

  // `count` sparse VEC3 float entries on `accessor`: indices of `index_type`
  // (index_bytes in all), then the values.
  void make_sparse(int accessor, const void* indices, size_t index_bytes, int index_type, const float* values,
                   int count) {
    const int index_view = add_view(indices, index_bytes);
    const int value_view = add_view(values, static_cast<size_t>(count) * 12);
    tinygltf::Accessor& a = model.accessors[static_cast<size_t>(accessor)];
    a.sparse.isSparse = true;
    a.sparse.count = count;
    a.sparse.indices.bufferView = index_view;
    a.sparse.indices.byteOffset = 0;
    a.sparse.indices.componentType = index_type;
    a.sparse.values.bufferView = value_view;
    a.sparse.values.byteOffset = 0;
  }
};

// A file's bytes.
inline std::vector<char> read_file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A GLB's JSON chunk, parsed.
inline nlohmann::json json_of(const std::string& glb) {
  const std::vector<char> bytes = read_file_bytes(glb);
  std::uint32_t length = 0;
  std::memcpy(&length, bytes.data() + 12, 4);
  return nlohmann::json::parse(std::string(bytes.begin() + 20, bytes.begin() + 20 + length));
}

// Rewrites a GLB's JSON chunk with `edit`, keeping its BIN chunk.
inline void edit_json(const std::string& glb, const std::function<void(nlohmann::json&)>& edit) {
  const std::vector<char> bytes = read_file_bytes(glb);
  std::uint32_t length = 0;
  std::memcpy(&length, bytes.data() + 12, 4);
  nlohmann::json j = nlohmann::json::parse(std::string(bytes.begin() + 20, bytes.begin() + 20 + length));
  edit(j);
  std::string text = j.dump();
  text.resize((text.size() + 3) / 4 * 4, ' ');
  const std::vector<char> bin(bytes.begin() + 20 + length, bytes.end());
  std::vector<char> out(12 + 8);
  const auto put = [&](size_t at, std::uint32_t v) { std::memcpy(out.data() + at, &v, 4); };
  out.insert(out.end(), text.begin(), text.end());
  out.insert(out.end(), bin.begin(), bin.end());
  std::memcpy(out.data(), "glTF", 4);
  put(4, 2);
  put(8, static_cast<std::uint32_t>(out.size()));
  put(12, static_cast<std::uint32_t>(text.size()));
  put(16, 0x4E4F534A);
  std::ofstream(glb, std::ios::binary).write(out.data(), static_cast<std::streamsize>(out.size()));
}

}  // namespace keysmith::testing
