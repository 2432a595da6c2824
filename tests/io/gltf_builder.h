// A glTF model built by hand with tinygltf, for the I/O tests that need what
// keysmith's writer never writes (strides, offsets, sparse accessors without a
// bufferView, several primitives): buffer views appended 4-byte aligned to
// buffer 0, accessors over them, sparse entries on an accessor.
#pragma once

#include <tiny_gltf.h>

#include <cstddef>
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

}  // namespace keysmith::testing
