// The native chains' machinery (compute/vulkan/transfer_chain.cpp,
// retarget_chain.cpp): what a chain needs of its backend, the per-call
// stream of buffers and staging slots, and the static uploads of rows and
// rest frames. Internal to compute/vulkan.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "compute/chains.h"
#include "compute/device_error.h"
#include "compute/vulkan/buffers.h"
#include "compute/vulkan/compute_pipeline.h"
#include "compute/vulkan/context.h"
#include "compute/vulkan/host_data.h"

namespace keysmith::vk {

// The chains of compute/chains.h, one submission per chunk of shapes: the
// shapes' displacements (and the retarget's region weights) go up as floats,
// the per-triangle changes and the gathers run back to back on the device
// with their intermediates in device-local buffers, and only the float
// right-hand sides (and vertex weights) come back, converted to double.
//
// Memory. Static data (rest frames, rows and vertex tables, mappings,
// mixing) is uploaded once, when the chain is made (vk::StaticUpload): into
// device-local buffers through staging copies on a discrete GPU, in place
// where device-local memory is host-visible and cached (lavapipe, integrated
// GPUs: Context::unified_memory). Per call, each chunk's inputs are converted
// into host staging buffers and its outputs read back from others; on a
// discrete GPU the command buffer copies them to and from device-local
// buffers, on unified memory the shaders use the staging buffers themselves.
// VulkanOptions::force_staging takes the discrete path everywhere (the tests
// run it on lavapipe).
//
// Overlap. A batch larger than the buffers allow (chunk_plan.h) streams in
// chunks through two staging slots, each with its own command buffer and
// fence: while the device runs chunk c, the host reads back chunk c - 1 and
// converts chunk c + 1. The device-local buffers are shared by the slots; the
// barrier each submission starts with orders a chunk after the one before.

// What a chain needs of its backend.
struct ChainRuntime {
  vk::Context& context;
  vk::ChunkLimits limits;
  bool direct;  // per-call and static data in mapped memory the shaders use in place
};

// Runs a chain call: `body` with DeviceError naming the chain and device.
template <class Body>
auto reported(const vk::Context& context, const char* what, Body&& body) -> decltype(body()) {
  try {
    return body();
  } catch (const DeviceError& e) {
    throw DeviceError(std::string(what) + " on " + context.device_name() + ": " + e.what());
  }
}

// The per-call buffers of a chain: per shape of a chunk, `inputs` (host ->
// device), `outputs` (device -> host) and `scratch` (device only) of the
// given byte sizes, and the two staging slots.
class ChainStream {
 public:
  static constexpr size_t kSlots = 2;

  ChainStream(const ChainRuntime& runtime, std::vector<size_t> inputs, std::vector<size_t> outputs,
              std::vector<size_t> scratch, std::vector<size_t> statics)
      : runtime_(runtime),
        input_bytes_(std::move(inputs)),
        output_bytes_(std::move(outputs)),
        scratch_bytes_(std::move(scratch)),
        static_bytes_(std::move(statics)) {
    for (size_t s = 0; s < kSlots; ++s) commands_[s] = std::make_unique<vk::Commands>(runtime.context);
  }
  ~ChainStream() { abandon(); }

  // Whether one shape fits the device's limits at all: if not, the backend
  // gives the composed chain instead (it splits triangles where this cannot).
  bool fits() const {
    try {
      vk::plan_chunks(plan_buffers(), 1, 1, runtime_.limits, false);
      return true;
    } catch (const DeviceError&) {
      return false;
    }
  }

  // Shapes per chunk for a call of `count` (> 0) shapes: as many as the
  // buffers take (two slots' staging counted).
  size_t chunk_shapes(size_t count) const {
    return vk::plan_chunks(plan_buffers(), 1, count, runtime_.limits, false).shapes;
  }

  // Makes room for chunks of `shapes` in slots [0, slots). True when a
  // buffer was made anew: the caller must then rebind its descriptor sets.
  bool reserve(size_t shapes, size_t slots) {
    bool made = false;
    if (shapes > capacity_) {
      wait_all();
      // The old buffers go first (memory for the new ones), and capacity_
      // changes last, so a failed allocation leaves a state the next call
      // rebuilds rather than one that names missing buffers.
      capacity_ = 0;
      device_inputs_.clear(), device_outputs_.clear(), scratch_.clear();
      for (Slot& slot : slots_) slot = Slot{};
      device_inputs_ = make(input_bytes_, runtime_.direct ? 0 : shapes, vk::Memory::device);
      device_outputs_ = make(output_bytes_, runtime_.direct ? 0 : shapes, vk::Memory::device);
      scratch_ = make(scratch_bytes_, shapes, vk::Memory::device);
      capacity_ = shapes;
      made = true;
    }
    for (size_t s = 0; s < slots; ++s) {
      if (slots_[s].ready) continue;
      // On unified memory the shaders write the outputs in place, so they
      // are host buffers (device-local there); else readback buffers, which
      // are host-cached where the device offers it.
      slots_[s].in = make(input_bytes_, capacity_, vk::Memory::host);
      slots_[s].out = make(output_bytes_, capacity_, runtime_.direct ? vk::Memory::host : vk::Memory::readback);
      slots_[s].ready = true;
      made = true;
    }
    return made;
  }

  // What the shaders bind in slot s.
  const Buffer& input(size_t s, size_t i) const { return runtime_.direct ? *slots_[s].in[i] : *device_inputs_[i]; }
  const Buffer& output(size_t s, size_t o) const { return runtime_.direct ? *slots_[s].out[o] : *device_outputs_[o]; }
  const Buffer& scratch(size_t j) const { return *scratch_[j]; }
  // The slot's host side.
  float* staging_input(size_t s, size_t i) const { return slots_[s].in[i]->data<float>(); }
  const float* staging_output(size_t s, size_t o) const { return slots_[s].out[o]->data<float>(); }

  // Streams `count` shapes in chunks of `chunk`: per chunk, fill(slot, first,
  // shapes) converts its inputs into the slot's staging, record(cb, slot,
  // shapes) records its kernels, and read(slot, first, shapes), once the
  // chunk is done, converts its outputs. fill and read of one chunk overlap
  // the device's work on the chunk before or after it.
  template <class Fill, class Record, class Read>
  void run(size_t count, size_t chunk, Fill&& fill, Record&& record, Read&& read) {
    struct InFlight {
      size_t first = 0, shapes = 0;
    };
    InFlight flight[kSlots];
    size_t c = 0;
    try {
      for (size_t first = 0; first < count; first += chunk, ++c) {
        const size_t s = c % kSlots, kc = std::min(chunk, count - first);
        if (flight[s].shapes > 0) {
          commands_[s]->wait();
          read(s, flight[s].first, flight[s].shapes);
          flight[s].shapes = 0;
        }
        fill(s, first, kc);
        const VkCommandBuffer cb = commands_[s]->begin();
        // After the previous chunk (whose device buffers this one reuses)
        // and after the static data's upload.
        vk::full_barrier(cb);
        if (!runtime_.direct) {
          for (size_t i = 0; i < input_bytes_.size(); ++i)
            vk::copy(cb, *slots_[s].in[i], *device_inputs_[i], kc * input_bytes_[i]);
          vk::full_barrier(cb);
        }
        record(cb, s, kc);
        if (!runtime_.direct) {
          vk::full_barrier(cb);
          for (size_t o = 0; o < output_bytes_.size(); ++o)
            vk::copy(cb, *device_outputs_[o], *slots_[s].out[o], kc * output_bytes_[o]);
        }
        vk::host_read_barrier(cb);
        commands_[s]->submit();
        flight[s] = {first, kc};
      }
      // The older chunk first.
      for (size_t d = 0; d < kSlots; ++d) {
        const size_t s = (c + d) % kSlots;
        if (flight[s].shapes == 0) continue;
        commands_[s]->wait();
        read(s, flight[s].first, flight[s].shapes);
      }
    } catch (...) {
      abandon();
      throw;
    }
  }

 private:
  struct Slot {
    std::vector<std::unique_ptr<Buffer>> in, out;
    bool ready = false;
  };

  std::vector<vk::BufferSize> plan_buffers() const {
    std::vector<vk::BufferSize> out;
    for (size_t b : static_bytes_) out.push_back({b, 0, false});
    // Staging of both slots, and the device copies where they exist.
    const size_t copies = kSlots + (runtime_.direct ? 0 : 1);
    for (const std::vector<size_t>* list : {&input_bytes_, &output_bytes_})
      for (size_t b : *list)
        for (size_t k = 0; k < copies; ++k) out.push_back({b, 0, true});
    for (size_t b : scratch_bytes_) out.push_back({b, 0, true});
    return out;
  }

  std::vector<std::unique_ptr<Buffer>> make(const std::vector<size_t>& bytes, size_t shapes, vk::Memory memory) const {
    std::vector<std::unique_ptr<Buffer>> out;
    if (shapes == 0) return out;
    for (size_t b : bytes) out.push_back(std::make_unique<Buffer>(runtime_.context, shapes * b, memory));
    return out;
  }

  void wait_all() {
    for (auto& c : commands_) c->wait();
  }
  // After a failure: lets pending work finish (errors ignored: the first
  // one is what propagates), so a later call starts clean.
  void abandon() noexcept {
    for (auto& c : commands_) {
      try {
        c->wait();
      } catch (const DeviceError&) {}
    }
  }

  ChainRuntime runtime_;
  std::vector<size_t> input_bytes_, output_bytes_, scratch_bytes_, static_bytes_;
  size_t capacity_ = 0;
  std::vector<std::unique_ptr<Buffer>> device_inputs_, device_outputs_, scratch_;
  Slot slots_[kSlots];
  // Last: destroyed first, so their destructors' waits come before any
  // buffer goes.
  std::unique_ptr<vk::Commands> commands_[kSlots];
};

// The pipelines the chains record; owned by the backend, which outlives its
// chains.
struct ChainPipelines {
  const vk::Pipeline& transfer_changes;
  const vk::Pipeline& retarget_changes;
  const vk::Pipeline& vertex_weights;
  const vk::Pipeline& rhs;
};

template <class T>
size_t bytes_of(size_t count) {
  return count * sizeof(T);
}

// The checks of gradient_rhs on a chain's rows, for a target of `vertices`
// vertices and `targets` triangles and rows naming `sources` triangles.
inline void require_rows(const TrianglePairs& rows, size_t vertices, Eigen::Index sources, Eigen::Index targets,
                  const char* what) {
  const std::string prefix = std::string(what) + ": ";
  require(rows.vertex_rows_offset.size() == vertices + 1 && rows.target.size() == rows.rows(),
          (prefix + "rows need a vertex table of #V + 1 offsets and one target per row").c_str());
  // Rows are packed as 4 * row + corner in 32 bits.
  require(rows.rows() < (Eigen::Index{1} << 30), (prefix + "too many rows").c_str());
  require(
      valid_offsets(rows.vertex_rows_offset, rows.vertex_rows_row.size()) &&
          rows.vertex_rows_corner.size() == rows.vertex_rows_row.size() &&
          all_in_range(rows.vertex_rows_row, rows.rows()) &&
          std::all_of(rows.vertex_rows_corner.begin(), rows.vertex_rows_corner.end(), [](uint8_t c) { return c < 3; }),
      (prefix + "the vertex_rows table is inconsistent (run index_pair_vertices)").c_str());
  require(all_in_range(rows.source, sources) && all_in_range(rows.target, targets),
          (prefix + "a row names a triangle out of range").c_str());
}

// Static buffers of the rows' gather (gradient_rhs.comp bindings 1-3).
struct RowBuffers {
  std::unique_ptr<Buffer> pairs, offset, entry;
};
inline RowBuffers upload_rows_table(vk::StaticUpload& upload, const TrianglePairs& rows) {
  const auto R = static_cast<size_t>(rows.rows());
  const size_t entries = rows.vertex_rows_row.size();
  RowBuffers b;
  b.pairs = upload.add(bytes_of<int32_t>(2 * R), [&](void* p) {
    auto* out = static_cast<int32_t*>(p);
    for (size_t r = 0; r < R; ++r) {
      out[2 * r] = rows.source[static_cast<Eigen::Index>(r)];
      out[2 * r + 1] = rows.target[static_cast<Eigen::Index>(r)];
    }
  });
  b.offset = upload.add(bytes_of<int32_t>(rows.vertex_rows_offset.size()), [&](void* p) {
    std::copy(rows.vertex_rows_offset.begin(), rows.vertex_rows_offset.end(), static_cast<int32_t*>(p));
  });
  b.entry = upload.add(bytes_of<uint32_t>(entries), [&](void* p) {
    auto* out = static_cast<uint32_t*>(p);
    for (size_t e = 0; e < entries; ++e)
      out[e] = static_cast<uint32_t>(rows.vertex_rows_row[e]) * 4u + rows.vertex_rows_corner[e];
  });
  return b;
}

// Rows 0 and 1 of each V^-1 (gradient_rhs.comp binding 0, retarget_changes.comp binding 1).
inline std::unique_ptr<Buffer> upload_gradient_rows(vk::StaticUpload& upload, const Eigen::MatrixXd& Vinv) {
  return upload.add(bytes_of<float>(6 * static_cast<size_t>(Vinv.rows())), [&](void* p) {
    Eigen::Map<RowMajorF>(static_cast<float*>(p), Vinv.rows(), 6) = Vinv.leftCols(6).cast<float>();
  });
}

// Triangle j's rest record (transfer_changes.comp binding 1, the first 12
// floats of retarget_changes.comp's pose_rest): the rest edges, their cross
// product, its norm and square root in double, then float, and whether the
// rest triangle has a gradient (1 or 0).
inline void write_rest_record(const RestFrames& rest, const Eigen::MatrixXd& X0, size_t j, float* t) {
  const auto J = static_cast<Eigen::Index>(j);
  const Eigen::Vector3d p0 = X0.row(rest.F(J, 0)), e1 = X0.row(rest.F(J, 1)).transpose() - p0,
                        e2 = X0.row(rest.F(J, 2)).transpose() - p0, c = e1.cross(e2);
  const bool valid = rest.valid[j] != 0;
  for (int a = 0; a < 3; ++a) {
    t[a] = static_cast<float>(e1(a));
    t[3 + a] = static_cast<float>(e2(a));
    t[6 + a] = static_cast<float>(c(a));
  }
  t[9] = valid ? static_cast<float>(c.norm()) : 1.0f;
  t[10] = valid ? static_cast<float>(std::sqrt(c.norm())) : 1.0f;
  t[11] = valid ? 1.0f : 0.0f;
}

// The native chains of compute/chains.h on the backend's device, each with
// its data checked first (std::invalid_argument); null when the static data
// and one shape do not fit the device, where the backend composes its single
// kernels instead.
std::unique_ptr<TransferChain> make_transfer_chain(const ChainRuntime& runtime, const ChainPipelines& pipelines,
                                                   const TransferChainData& data);
std::unique_ptr<RetargetChain> make_retarget_chain(const ChainRuntime& runtime, const ChainPipelines& pipelines,
                                                   const RetargetChainData& data);

}  // namespace keysmith::vk
