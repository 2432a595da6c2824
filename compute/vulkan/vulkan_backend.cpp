// The Vulkan backend (compute/vulkan/vulkan_backend.h). Each kernel method
// validates what a shader would index with (an index out of range would read
// outside a buffer), plans its chunks (chunk_plan.h), and per chunk converts
// the double inputs to float in mapped buffers, dispatches its shader
// (shaders/<kernel>.comp, whose header lists the bindings) and converts the
// float outputs back. Loops over chunks run triangles outermost, so the data
// shared by all shapes is uploaded once per triangle chunk.
#include "compute/vulkan/vulkan_backend.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

#include "compute/chains.h"
#include "compute/device_error.h"
#include "compute/math/parallel_for.h"
#include "compute/vulkan/buffers.h"
#include "compute/vulkan/chunk_plan.h"
#include "compute/vulkan/compute_pipeline.h"
#include "compute/vulkan/context.h"
#include "keysmith_spirv.h"
#include "shaders/include/push_constants.h"

namespace keysmith {
namespace {

using vk::Buffer;
using vk::BufferSize;
using vk::ChunkPlan;
using RowMajorF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMajorI = Eigen::Matrix<int32_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

void require(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("vulkan backend: ") + what);
}

uint32_t u32(Eigen::Index n) { return static_cast<uint32_t>(n); }
uint32_t u32(size_t n) { return static_cast<uint32_t>(n); }
uint32_t groups(size_t items) { return u32((items + vk::kGroupSize - 1) / vk::kGroupSize); }

// Rows [first, first + count) of M, as row-major floats at dst: the #F x 9
// (and #V x 3) layout of compute/kernels.h, which the shaders read flat.
void upload_rows(const Eigen::MatrixXd& M, Eigen::Index first, Eigen::Index count, float* dst) {
  Eigen::Map<RowMajorF>(dst, count, M.cols()) = M.middleRows(first, count).cast<float>();
}
void download_rows(const float* src, Eigen::Index count, Eigen::MatrixXd& M, Eigen::Index first) {
  M.middleRows(first, count) = Eigen::Map<const RowMajorF>(src, count, M.cols()).cast<double>();
}

// Positions minus the centroid of their finite rows, as floats. J depends on
// edge vectors only (docs/method.md §0), and float positions far from the origin
// lose the low bits of short edges: centring keeps them.
void upload_centred(const Eigen::MatrixXd& X, float* dst) {
  Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
  Eigen::Index finite = 0;
  for (Eigen::Index v = 0; v < X.rows(); ++v)
    if (X.row(v).allFinite()) sum += X.row(v), ++finite;
  const Eigen::RowVector3d centre = finite > 0 ? Eigen::RowVector3d(sum / static_cast<double>(finite)) : sum;
  Eigen::Map<RowMajorF>(dst, X.rows(), 3) = (X.rowwise() - centre).cast<float>();
}

// Converts the shapes of a chunk in parallel: each writes its own slice of a
// buffer and its own output matrix.
template <class Body>
void for_each_shape(size_t count, Body&& body) {
  parallel_for(
      static_cast<long>(count), [&](long j) { body(static_cast<size_t>(j)); }, 1);
}

bool same_shape(const std::vector<Eigen::MatrixXd>& Ms, Eigen::Index rows, Eigen::Index cols) {
  return std::all_of(Ms.begin(), Ms.end(),
                     [&](const Eigen::MatrixXd& M) { return M.rows() == rows && M.cols() == cols; });
}

// An offset table (RegionVertices::offset, TrianglePairs::vertex_rows_offset):
// starts at 0, never decreases, ends at the entry count.
bool valid_offsets(const std::vector<int>& offset, size_t entries) {
  if (offset.empty() || offset.front() != 0 || static_cast<size_t>(offset.back()) != entries) return false;
  return std::is_sorted(offset.begin(), offset.end());
}

template <class Indices>
bool all_in_range(const Indices& indices, Eigen::Index end) {
  return std::all_of(indices.begin(), indices.end(), [&](auto i) { return i >= 0 && i < end; });
}

// Push constants: the shaders' `Counts` blocks, from the same member lists
// (shaders/include/push_constants.h).
#define KEYSMITH_U32_MEMBER(name) uint32_t name;
#define KEYSMITH_ONE_MORE(name) +1
#define KEYSMITH_COUNTS_STRUCT(Name, LIST)                                      \
  struct Name {                                                                 \
    LIST(KEYSMITH_U32_MEMBER)                                                   \
  };                                                                            \
  static_assert(sizeof(Name) == (0 LIST(KEYSMITH_ONE_MORE)) * sizeof(uint32_t), \
                #Name " must be laid out as its shader's block: 32-bit members, no padding");
KEYSMITH_COUNTS_STRUCT(GradientCounts, KEYSMITH_GRADIENT_COUNTS)
KEYSMITH_COUNTS_STRUCT(RhsCounts, KEYSMITH_RHS_COUNTS)
KEYSMITH_COUNTS_STRUCT(DecomposeCounts, KEYSMITH_DECOMPOSE_COUNTS)
KEYSMITH_COUNTS_STRUCT(SumCounts, KEYSMITH_SUM_COUNTS)
KEYSMITH_COUNTS_STRUCT(BlendCounts, KEYSMITH_BLEND_COUNTS)
KEYSMITH_COUNTS_STRUCT(TransferChangeCounts, KEYSMITH_TRANSFER_CHANGE_COUNTS)
KEYSMITH_COUNTS_STRUCT(RetargetChangeCounts, KEYSMITH_RETARGET_CHANGE_COUNTS)
KEYSMITH_COUNTS_STRUCT(VertexWeightCounts, KEYSMITH_VERTEX_WEIGHT_COUNTS)
#undef KEYSMITH_COUNTS_STRUCT
#undef KEYSMITH_ONE_MORE
#undef KEYSMITH_U32_MEMBER

// Where the device selection comes from, as a user names it in messages: the
// option (--device on the command line), else $KEYSMITH_DEVICE.
std::pair<std::string, std::string> wanted_device(const VulkanOptions& options) {
  if (!options.device.empty()) return {options.device, "--device"};
  if (const char* env = std::getenv("KEYSMITH_DEVICE"); env && *env) return {env, "$KEYSMITH_DEVICE"};
  return {"", ""};
}

// ---------------------------------------------------------------- native chains
//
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
void require_rows(const TrianglePairs& rows, size_t vertices, Eigen::Index sources, Eigen::Index targets,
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
RowBuffers upload_rows_table(vk::StaticUpload& upload, const TrianglePairs& rows) {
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
std::unique_ptr<Buffer> upload_gradient_rows(vk::StaticUpload& upload, const Eigen::MatrixXd& Vinv) {
  return upload.add(bytes_of<float>(6 * static_cast<size_t>(Vinv.rows())), [&](void* p) {
    Eigen::Map<RowMajorF>(static_cast<float*>(p), Vinv.rows(), 6) = Vinv.leftCols(6).cast<float>();
  });
}

// Triangle j's rest record (transfer_changes.comp binding 1, the first 12
// floats of retarget_changes.comp's pose_rest): the rest edges, their cross
// product, its norm and square root in double, then float, and whether the
// rest triangle has a gradient (1 or 0).
void write_rest_record(const RestFrames& rest, const Eigen::MatrixXd& X0, size_t j, float* t) {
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

// The transfer chain: transfer_changes.comp over the source triangles, then
// gradient_rhs.comp over the energy rows, gathering A^T (Q - I).
class VulkanTransferChain final : public TransferChain {
 public:
  VulkanTransferChain(const ChainRuntime& runtime, const ChainPipelines& pipelines, const TransferChainData& data)
      : runtime_(runtime), pipelines_(pipelines) {
    const RestFrames& src = *data.source;
    const Eigen::MatrixXd& S0 = *data.source_positions;
    const TrianglePairs& rows = *data.rows;
    triangles_ = static_cast<size_t>(src.F.rows());
    source_vertices_ = static_cast<size_t>(S0.rows());
    target_vertices_ = rows.vertex_rows_offset.size() - 1;
    const size_t targets = static_cast<size_t>(data.target->Vinv.rows());
    stream_ = std::make_unique<ChainStream>(
        runtime, std::vector<size_t>{bytes_of<float>(3 * source_vertices_)},
        std::vector<size_t>{bytes_of<float>(3 * target_vertices_)},
        std::vector<size_t>{bytes_of<float>(9 * triangles_)},
        std::vector<size_t>{bytes_of<int32_t>(3 * triangles_), bytes_of<float>(12 * triangles_),
                            bytes_of<float>(9 * triangles_), bytes_of<float>(6 * targets),
                            bytes_of<int32_t>(2 * static_cast<size_t>(rows.rows())),
                            bytes_of<int32_t>(target_vertices_ + 1), bytes_of<uint32_t>(rows.vertex_rows_row.size())});
    const size_t max_groups = runtime.context.limits().max_groups_x;
    fits_ = stream_->fits() && groups(triangles_) <= max_groups && groups(target_vertices_) <= max_groups;
    if (!fits_) return;

    vk::StaticUpload upload(runtime.context, runtime.direct);
    F_ = upload.add(bytes_of<int32_t>(3 * triangles_),
                    [&](void* p) { Eigen::Map<RowMajorI>(static_cast<int32_t*>(p), src.F.rows(), 3) = src.F; });
    // Per source triangle, what transfer_changes.comp takes the changes from.
    rest_ = upload.add(bytes_of<float>(12 * triangles_), [&](void* p) {
      for (size_t j = 0; j < triangles_; ++j) write_rest_record(src, S0, j, static_cast<float*>(p) + 12 * j);
    });
    Vinv_ = upload.add(bytes_of<float>(9 * triangles_),
                       [&](void* p) { upload_rows(src.Vinv, 0, src.Vinv.rows(), static_cast<float*>(p)); });
    G_ = upload_gradient_rows(upload, data.target->Vinv);
    rows_ = upload_rows_table(upload, rows);
    upload.finish();
    sets_ = std::make_unique<vk::DescriptorSets>(runtime.context, 2 * ChainStream::kSlots, 11 * ChainStream::kSlots);
  }

  bool fits() const { return fits_; }

  void rhs(const std::vector<Eigen::MatrixXd>& D, std::vector<Eigen::MatrixXd>& rhs) override {
    reported(runtime_.context, "transfer_chain", [&] {
      const auto n = static_cast<Eigen::Index>(source_vertices_), nt = static_cast<Eigen::Index>(target_vertices_);
      require(same_shape(D, n, 3), "transfer_chain: every displacement must be #V(source) x 3");
      rhs.resize(D.size());
      if (D.empty()) return 0;
      const size_t chunk = stream_->chunk_shapes(D.size());
      const size_t slots = std::min(ChainStream::kSlots, (D.size() + chunk - 1) / chunk);
      if (stream_->reserve(chunk, slots))
        for (size_t s = 0; s < slots; ++s) bind(s);
      stream_->run(
          D.size(), chunk,
          [&](size_t s, size_t first, size_t kc) {
            // Not centred as positions are (upload_centred): an expression
            // leaves most vertices (nearly) still, and rounding each
            // displacement relative to itself keeps their edges' changes
            // exact where a common offset would round them all.
            float* dst = stream_->staging_input(s, 0);
            for_each_shape(kc, [&](size_t j) {
              Eigen::Map<RowMajorF>(dst + j * 3 * source_vertices_, n, 3) = D[first + j].cast<float>();
            });
          },
          [&](VkCommandBuffer cb, size_t s, size_t kc) {
            const TransferChangeCounts changes{u32(triangles_), u32(source_vertices_), u32(kc)};
            pipelines_.transfer_changes.record(cb, sets_for_[s][0], &changes, groups(triangles_), u32(kc));
            vk::full_barrier(cb);
            const RhsCounts gather{u32(target_vertices_), u32(triangles_), u32(kc)};
            pipelines_.rhs.record(cb, sets_for_[s][1], &gather, groups(target_vertices_), u32(kc));
          },
          [&](size_t s, size_t first, size_t kc) {
            const float* src = stream_->staging_output(s, 0);
            for_each_shape(kc, [&](size_t j) {
              rhs[first + j] = Eigen::Map<const RowMajorF>(src + j * 3 * target_vertices_, nt, 3).cast<double>();
            });
          });
      return 0;
    });
  }

 private:
  // Binds slot s's descriptor sets to its buffers (made anew by reserve).
  void bind(size_t s) {
    const std::vector<const Buffer*> changes{F_.get(), rest_.get(), Vinv_.get(), &stream_->input(s, 0),
                                             &stream_->scratch(0)};
    const std::vector<const Buffer*> gather{G_.get(),          rows_.pairs.get(),    rows_.offset.get(),
                                            rows_.entry.get(), &stream_->scratch(0), &stream_->output(s, 0)};
    auto& sets = sets_for_[s];
    if (sets.empty()) {
      sets = {sets_->bind(pipelines_.transfer_changes, changes), sets_->bind(pipelines_.rhs, gather)};
    } else {
      sets_->rebind(pipelines_.transfer_changes, sets[0], changes);
      sets_->rebind(pipelines_.rhs, sets[1], gather);
    }
  }

  ChainRuntime runtime_;
  ChainPipelines pipelines_;
  size_t triangles_ = 0, source_vertices_ = 0, target_vertices_ = 0;
  bool fits_ = false;
  std::unique_ptr<Buffer> F_, rest_, Vinv_, G_;
  RowBuffers rows_;
  std::unique_ptr<vk::DescriptorSets> sets_;
  std::vector<VkDescriptorSet> sets_for_[ChainStream::kSlots];
  // Last: its destructor waits for pending work before any buffer goes.
  std::unique_ptr<ChainStream> stream_;
};

// The retarget chain: retarget_changes.comp over the target triangles, then
// gradient_rhs.comp over the identity rows (A^T (Blend J - I)) and
// vertex_weights.comp over the vertices.
class VulkanRetargetChain final : public RetargetChain {
 public:
  VulkanRetargetChain(const ChainRuntime& runtime, const ChainPipelines& pipelines, const RetargetChainData& data)
      : runtime_(runtime), pipelines_(pipelines) {
    const RestFrames& rest = *data.target;
    const MappingDecomposition& maps = *data.maps;
    const auto& M = *data.mixing;
    const TrianglePairs& rows = *data.rows;
    triangles_ = static_cast<size_t>(rest.F.rows());
    vertices_ = static_cast<size_t>(data.target_positions->rows());
    examples_ = static_cast<size_t>(maps.examples());
    regions_ = static_cast<size_t>(M.cols());
    const size_t T = triangles_, V = vertices_, P = examples_, R = regions_;
    const auto nnz = static_cast<size_t>(M.nonZeros());
    // Dense where that is no larger than the (region, value) pairs: soft
    // borders, whose rows touch most regions, run in step (retarget_changes.comp).
    dense_mixing_ = R > 0 && 2 * nnz >= T * R;
    const size_t mix_words = dense_mixing_ ? T * R : 2 * nnz;
    // Without a pose-space model its two buffers hold one record each (bound,
    // never read: every shape's pose_of is 0).
    pose_ = data.pose && data.pose_share > 0;
    const size_t pose_records = pose_ ? T : 1;
    stream_ = std::make_unique<ChainStream>(
        runtime, std::vector<size_t>{bytes_of<float>(3 * V), bytes_of<float>(R * P), bytes_of<uint32_t>(1)},
        std::vector<size_t>{bytes_of<float>(3 * V), bytes_of<float>(V * P)},
        std::vector<size_t>{bytes_of<float>(9 * T), bytes_of<float>(T * P)},
        std::vector<size_t>{bytes_of<int32_t>(3 * T), bytes_of<float>(6 * T), bytes_of<float>(10 * P * T),
                            bytes_of<int32_t>(T + 1), bytes_of<uint32_t>(mix_words),
                            bytes_of<int32_t>(2 * static_cast<size_t>(rows.rows())), bytes_of<int32_t>(V + 1),
                            bytes_of<uint32_t>(rows.vertex_rows_row.size()), bytes_of<int32_t>(V + 1),
                            bytes_of<int32_t>(3 * T), bytes_of<float>(16 * pose_records),
                            bytes_of<float>(9 * std::max<size_t>(P, 1) * pose_records)});
    const size_t max_groups = runtime.context.limits().max_groups_x;
    fits_ = stream_->fits() && groups(T) <= max_groups && groups(V) <= max_groups;
    if (!fits_) return;

    vk::StaticUpload upload(runtime.context, runtime.direct);
    F_ = upload.add(bytes_of<int32_t>(3 * T),
                    [&](void* p) { Eigen::Map<RowMajorI>(static_cast<int32_t*>(p), rest.F.rows(), 3) = rest.F; });
    G_ = upload_gradient_rows(upload, rest.Vinv);
    // q = (cos h, sin h a) as h and a, from double (atan2 there, so the
    // shader needs no arc tangent), and log Y; planes per example.
    maps_ = upload.add(bytes_of<float>(10 * P * T), [&](void* p) {
      auto* out = static_cast<float*>(p);
      for (size_t m = 0; m < P; ++m)
        for (size_t i = 0; i < T; ++i) {
          const auto I = static_cast<Eigen::Index>(i);
          const Eigen::MatrixXd& q = maps.quat[m];
          const Eigen::Vector3d v(q(I, 1), q(I, 2), q(I, 3));
          const double s = v.norm();
          float* plane = out + m * 10 * T + i;
          plane[0] = static_cast<float>(std::atan2(s, q(I, 0)));
          for (int a = 0; a < 3; ++a) plane[(1 + a) * T] = s > 0 ? static_cast<float>(v(a) / s) : 0.0f;
          for (int e = 0; e < 6; ++e) plane[(4 + e) * T] = static_cast<float>(maps.log_sym[m](I, e));
        }
    });
    // The mixing rows: offsets of the sparse entries (bound either way), and
    // the entries as float bits, planes per region (dense) or (region,
    // value) pairs (sparse).
    mix_offset_ = upload.add(bytes_of<int32_t>(T + 1), [&](void* p) {
      auto* out = static_cast<int32_t*>(p);
      out[0] = 0;
      for (Eigen::Index i = 0; i < M.outerSize(); ++i) {
        int32_t count = 0;
        for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(M, i); it; ++it) ++count;
        out[i + 1] = out[i] + count;
      }
    });
    mix_ = upload.add(bytes_of<uint32_t>(mix_words), [&](void* p) {
      auto* out = static_cast<uint32_t*>(p);
      if (dense_mixing_) std::fill(out, out + mix_words, 0u);  // the bits of 0.0f
      size_t e = 0;
      for (Eigen::Index i = 0; i < M.outerSize(); ++i)
        for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(M, i); it; ++it, ++e) {
          const auto value = static_cast<float>(it.value());
          const auto region = static_cast<size_t>(it.col());
          if (dense_mixing_) {
            std::memcpy(&out[region * T + static_cast<size_t>(i)], &value, sizeof value);
          } else {
            out[2 * e] = static_cast<uint32_t>(region);
            std::memcpy(&out[2 * e + 1], &value, sizeof value);
          }
        }
    });
    rows_ = upload_rows_table(upload, rows);
    // Vertex -> triangles, one entry per corner (a triangle naming a vertex
    // twice counts twice, as in the reference's share matrix).
    std::vector<int32_t> start(V + 1, 0), triangle(3 * T);
    for (size_t i = 0; i < T; ++i)
      for (int c = 0; c < 3; ++c) ++start[static_cast<size_t>(rest.F(static_cast<Eigen::Index>(i), c)) + 1];
    for (size_t v = 0; v < V; ++v) start[v + 1] += start[v];
    std::vector<int32_t> fill(start.begin(), start.end() - 1);
    for (size_t i = 0; i < T; ++i)
      for (int c = 0; c < 3; ++c)
        triangle[static_cast<size_t>(fill[static_cast<size_t>(rest.F(static_cast<Eigen::Index>(i), c))]++)] =
            static_cast<int32_t>(i);
    vertex_offset_ = upload.add(bytes_of<int32_t>(V + 1),
                                [&](void* p) { std::copy(start.begin(), start.end(), static_cast<int32_t*>(p)); });
    vertex_triangle_ = upload.add(bytes_of<int32_t>(3 * T), [&](void* p) {
      std::copy(triangle.begin(), triangle.end(), static_cast<int32_t*>(p));
    });
    upload_pose_space(upload, data);
    upload.finish();
    sets_ = std::make_unique<vk::DescriptorSets>(runtime.context, 3 * ChainStream::kSlots, 22 * ChainStream::kSlots);
  }

  bool fits() const { return fits_; }

  void rhs(const std::vector<Eigen::MatrixXd>& D, const std::vector<Eigen::MatrixXd>& W,
           const std::vector<uint8_t>& pose_space, std::vector<Eigen::MatrixXd>& rhs,
           std::vector<Eigen::MatrixXd>& vertex_weights) override {
    reported(runtime_.context, "retarget_chain", [&] {
      const auto n = static_cast<Eigen::Index>(vertices_), P = static_cast<Eigen::Index>(examples_),
                 R = static_cast<Eigen::Index>(regions_);
      require(same_shape(D, n, 3), "retarget_chain: every displacement must be #V x 3");
      require(W.size() == D.size() && same_shape(W, R, P),
              "retarget_chain: one #regions x P weight matrix per displacement");
      rhs.resize(D.size());
      vertex_weights.resize(D.size());
      if (D.empty()) return 0;
      const size_t chunk = stream_->chunk_shapes(D.size());
      const size_t slots = std::min(ChainStream::kSlots, (D.size() + chunk - 1) / chunk);
      if (stream_->reserve(chunk, slots))
        for (size_t s = 0; s < slots; ++s) bind(s);
      const size_t V = vertices_, RP = regions_ * examples_, VP = vertices_ * examples_;
      stream_->run(
          D.size(), chunk,
          [&](size_t s, size_t first, size_t kc) {
            float *d = stream_->staging_input(s, 0), *w = stream_->staging_input(s, 1);
            auto* pose_of = reinterpret_cast<uint32_t*>(stream_->staging_input(s, 2));
            for_each_shape(kc, [&](size_t j) {
              Eigen::Map<RowMajorF>(d + j * 3 * V, n, 3) =
                  D[first + j].cast<float>();  // not centred: see the transfer chain
              Eigen::Map<RowMajorF>(w + j * RP, R, P) = W[first + j].cast<float>();
              const size_t k = first + j;
              pose_of[j] = uses_pose_space(pose_, pose_space, k) ? 1u : 0u;
            });
          },
          [&](VkCommandBuffer cb, size_t s, size_t kc) {
            const RetargetChangeCounts changes{u32(triangles_),         u32(vertices_), u32(regions_),
                                               u32(examples_),          u32(kc),        dense_mixing_ ? 1u : 0u,
                                               pose_inverse_width_bits_};
            pipelines_.retarget_changes.record(cb, sets_for_[s][0], &changes, groups(triangles_), u32(kc));
            vk::full_barrier(cb);
            // Both read what retarget_changes wrote and write apart.
            const RhsCounts gather{u32(vertices_), u32(triangles_), u32(kc)};
            pipelines_.rhs.record(cb, sets_for_[s][1], &gather, groups(vertices_), u32(kc));
            const VertexWeightCounts mean{u32(vertices_), u32(triangles_), u32(examples_), u32(kc)};
            pipelines_.vertex_weights.record(cb, sets_for_[s][2], &mean, groups(vertices_), u32(kc));
          },
          [&](size_t s, size_t first, size_t kc) {
            const float *r = stream_->staging_output(s, 0), *wv = stream_->staging_output(s, 1);
            for_each_shape(kc, [&](size_t j) {
              rhs[first + j] = Eigen::Map<const RowMajorF>(r + j * 3 * V, n, 3).cast<double>();
              vertex_weights[first + j] = Eigen::Map<const RowMajorF>(wv + j * VP, n, P).cast<double>();
            });
          });
      return 0;
    });
  }

 private:
  void bind(size_t s) {
    const std::vector<const Buffer*> changes{F_.get(),
                                             G_.get(),
                                             maps_.get(),
                                             mix_offset_.get(),
                                             mix_.get(),
                                             &stream_->input(s, 1),
                                             &stream_->input(s, 0),
                                             &stream_->scratch(0),
                                             &stream_->scratch(1),
                                             pose_rest_.get(),
                                             pose_examples_.get(),
                                             &stream_->input(s, 2)};
    const std::vector<const Buffer*> gather{G_.get(),          rows_.pairs.get(),    rows_.offset.get(),
                                            rows_.entry.get(), &stream_->scratch(0), &stream_->output(s, 0)};
    const std::vector<const Buffer*> mean{vertex_offset_.get(), vertex_triangle_.get(), &stream_->scratch(1),
                                          &stream_->output(s, 1)};
    auto& sets = sets_for_[s];
    if (sets.empty()) {
      sets = {sets_->bind(pipelines_.retarget_changes, changes), sets_->bind(pipelines_.rhs, gather),
              sets_->bind(pipelines_.vertex_weights, mean)};
    } else {
      sets_->rebind(pipelines_.retarget_changes, sets[0], changes);
      sets_->rebind(pipelines_.rhs, sets[1], gather);
      sets_->rebind(pipelines_.vertex_weights, sets[2], mean);
    }
  }

  // retarget_changes.comp's pose_rest and pose_examples (bindings 9, 10).
  void upload_pose_space(vk::StaticUpload& upload, const RetargetChainData& data) {
    const size_t T = triangles_, P = examples_;
    if (!pose_) {
      pose_rest_ = upload.add(bytes_of<float>(16), [](void* p) { std::fill_n(static_cast<float*>(p), 16, 0.0f); });
      pose_examples_ = upload.add(bytes_of<float>(9 * std::max<size_t>(P, 1)), [&](void* p) {
        std::fill_n(static_cast<float*>(p), 9 * std::max<size_t>(P, 1), 0.0f);
      });
      return;
    }
    const PoseSpaceModel& model = *data.pose;
    const auto inverse_width = static_cast<float>(1.0 / model.width);
    std::memcpy(&pose_inverse_width_bits_, &inverse_width, sizeof inverse_width);
    pose_rest_ = upload.add(bytes_of<float>(16 * T), [&](void* p) {
      for (size_t i = 0; i < T; ++i) {
        const auto I = static_cast<Eigen::Index>(i);
        float* t = static_cast<float*>(p) + 16 * i;
        write_rest_record(*data.target, *data.target_positions, i, t);
        for (int a = 0; a < 3; ++a) t[12 + a] = static_cast<float>(data.target->Vinv(I, 6 + a));
        t[15] =
            model.evidence(I) >= kNoPoseSpaceEvidence ? static_cast<float>(data.pose_share * model.evidence(I)) : 0.0f;
      }
    });
    pose_examples_ = upload.add(bytes_of<float>(9 * P * T), [&](void* p) {
      auto* out = static_cast<float*>(p);
      for (size_t m = 0; m < P; ++m)
        for (size_t a = 0; a < 9; ++a)
          for (size_t i = 0; i < T; ++i)
            out[(9 * m + a) * T + i] = static_cast<float>(
                (model.gradients(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(9 * m + a)) -
                 (a % 4 == 0 ? 1.0 : 0.0)) /
                model.width);
    });
  }

  ChainRuntime runtime_;
  ChainPipelines pipelines_;
  size_t triangles_ = 0, vertices_ = 0, examples_ = 0, regions_ = 0;
  bool dense_mixing_ = false;
  bool fits_ = false;
  bool pose_ = false;
  uint32_t pose_inverse_width_bits_ = 0;
  std::unique_ptr<Buffer> F_, G_, maps_, mix_offset_, mix_, vertex_offset_, vertex_triangle_, pose_rest_,
      pose_examples_;
  RowBuffers rows_;
  std::unique_ptr<vk::DescriptorSets> sets_;
  std::vector<VkDescriptorSet> sets_for_[ChainStream::kSlots];
  // Last: its destructor waits for pending work before any buffer goes.
  std::unique_ptr<ChainStream> stream_;
};

// The checks a chain's static data must pass before a shader indexes with
// it (std::invalid_argument otherwise, as the single kernels).
void validate(const TransferChainData& data) {
  require(data.source && data.source_positions && data.target && data.rows,
          "transfer_chain: the chain data needs source, source_positions, target and rows");
  const RestFrames& src = *data.source;
  const Eigen::Index m = src.F.rows();
  require(
      src.F.cols() == 3 && src.Vinv.rows() == m && src.Vinv.cols() == 9 && src.valid.size() == static_cast<size_t>(m),
      "transfer_chain: source rest frames need F #F x 3, Vinv #F x 9 and one valid flag per triangle");
  require(data.source_positions->cols() == 3 && all_in_range(src.F.reshaped(), data.source_positions->rows()),
          "transfer_chain: a source triangle names a vertex the source positions lack");
  require(data.target->Vinv.cols() == 9, "transfer_chain: target Vinv must be #F x 9");
  require(!data.rows->vertex_rows_offset.empty(), "transfer_chain: vertex_rows_offset needs #V + 1 entries");
  require_rows(*data.rows, data.rows->vertex_rows_offset.size() - 1, m, data.target->Vinv.rows(), "transfer_chain");
}

void validate(const RetargetChainData& data) {
  require(data.target && data.target_positions && data.rows && data.maps && data.mixing,
          "retarget_chain: the chain data needs target, target_positions, rows, maps and mixing");
  const RestFrames& rest = *data.target;
  const Eigen::Index m = rest.F.rows(), n = data.target_positions->rows();
  require(rest.F.cols() == 3 && rest.Vinv.rows() == m && rest.Vinv.cols() == 9,
          "retarget_chain: target rest frames need F #F x 3 and Vinv #F x 9");
  require(all_in_range(rest.F.reshaped(), n), "retarget_chain: a triangle names a vertex the target positions lack");
  const MappingDecomposition& maps = *data.maps;
  require(maps.log_sym.size() == maps.quat.size() && same_shape(maps.quat, m, 4) && same_shape(maps.log_sym, m, 6),
          "retarget_chain: the mappings need a #F x 4 quat and a #F x 6 log_sym per example");
  require(data.mixing->rows() == m, "retarget_chain: the mixing matrix needs one row per triangle");
  require_rows(*data.rows, static_cast<size_t>(n), m, m, "retarget_chain");
  if (data.pose)
    require(data.pose->examples == maps.examples() && data.pose->gradients.rows() == m &&
                data.pose->gradients.cols() == 9 * maps.examples() && data.pose->evidence.size() == m &&
                data.pose->width > 0,
            "retarget_chain: the pose-space model needs #F x 9P gradients, #F evidence and a positive width");
}

class VulkanBackend final : public KernelBackend {
 public:
  explicit VulkanBackend(const VulkanOptions& options) : VulkanBackend(options, wanted_device(options)) {}

  std::string name() const override { return "vulkan (" + context_.device_name() + ")"; }

  std::vector<Eigen::MatrixXd> deformation_gradients(const RestFrames& rest,
                                                     const std::vector<Eigen::MatrixXd>& shapes) override {
    return reported("deformation_gradients", [&] {
      const Eigen::Index m = rest.F.rows(), n = shapes.empty() ? 0 : shapes[0].rows();
      require(rest.F.cols() == 3 && rest.Vinv.rows() == m && rest.Vinv.cols() == 9 &&
                  rest.valid.size() == static_cast<size_t>(m),
              "deformation_gradients: rest frames need F #F x 3, Vinv #F x 9 and one valid flag per triangle");
      require(same_shape(shapes, n, 3), "deformation_gradients: every shape must be #V x 3 with the same #V");
      // Every row is written below (zero rows by the shader).
      std::vector<Eigen::MatrixXd> out(shapes.size(), Eigen::MatrixXd(m, 9));
      if (shapes.empty() || m == 0) return out;
      require(all_in_range(rest.F.reshaped(), n), "deformation_gradients: a triangle names a vertex the shapes lack");

      const size_t vertex_bytes = static_cast<size_t>(n) * 3 * sizeof(float);
      const ChunkPlan plan = vk::plan_chunks({{0, 3 * sizeof(int32_t), false},
                                              {0, 9 * sizeof(float), false},
                                              {0, sizeof(uint32_t), false},
                                              {vertex_bytes, 0, true},
                                              {0, 9 * sizeof(float), true}},
                                             static_cast<size_t>(m), shapes.size(), limits(per_item_groups()), true);
      Buffer F(context_, plan.items * 3 * sizeof(int32_t)), Vinv(context_, plan.items * 9 * sizeof(float)),
          valid(context_, plan.items * sizeof(uint32_t)), X(context_, plan.shapes * vertex_bytes),
          J(context_, plan.shapes * plan.items * 9 * sizeof(float));
      for (Eigen::Index t0 = 0; t0 < m; t0 += static_cast<Eigen::Index>(plan.items)) {
        const Eigen::Index tc = std::min<Eigen::Index>(static_cast<Eigen::Index>(plan.items), m - t0);
        Eigen::Map<RowMajorI>(F.data<int32_t>(), tc, 3) = rest.F.middleRows(t0, tc);
        upload_rows(rest.Vinv, t0, tc, Vinv.data<float>());
        std::copy_n(rest.valid.begin() + t0, tc, valid.data<uint32_t>());
        for (size_t k0 = 0; k0 < shapes.size(); k0 += plan.shapes) {
          const size_t kc = std::min(plan.shapes, shapes.size() - k0);
          for_each_shape(kc, [&](size_t j) { upload_centred(shapes[k0 + j], X.data<float>() + j * 3 * n); });
          const GradientCounts counts{u32(tc), u32(n), u32(kc)};
          gradients_.dispatch({&F, &Vinv, &valid, &X, &J}, &counts, groups(static_cast<size_t>(tc)), u32(kc));
          for_each_shape(kc, [&](size_t j) { download_rows(J.data<float>() + j * 9 * tc, tc, out[k0 + j], t0); });
        }
      }
      return out;
    });
  }

  std::vector<Eigen::MatrixXd> gradient_rhs(const RestFrames& target, const TrianglePairs& pairs,
                                            const std::vector<Eigen::MatrixXd>& gradients) override {
    return reported("gradient_rhs", [&] {
      const std::vector<int>& offset = pairs.vertex_rows_offset;
      require(!offset.empty(), "gradient_rhs: vertex_rows_offset needs #V + 1 entries");
      const Eigen::Index n = static_cast<Eigen::Index>(offset.size()) - 1, rows = pairs.rows();
      const Eigen::Index targets = target.Vinv.rows(), sources = gradients.empty() ? 0 : gradients[0].rows();
      const size_t entries = pairs.vertex_rows_row.size();
      require(pairs.target.size() == rows && target.Vinv.cols() == 9, "gradient_rhs: pairs.target or Vinv malformed");
      require(same_shape(gradients, sources, 9), "gradient_rhs: every gradient field must be #F x 9 with the same #F");
      // Rows are packed as 4 * row + corner in 32 bits.
      require(rows < (Eigen::Index{1} << 30), "gradient_rhs: too many rows");
      require(valid_offsets(offset, entries) && pairs.vertex_rows_corner.size() == entries &&
                  all_in_range(pairs.vertex_rows_row, rows) &&
                  std::all_of(pairs.vertex_rows_corner.begin(), pairs.vertex_rows_corner.end(),
                              [](uint8_t c) { return c < 3; }),
              "gradient_rhs: the vertex_rows table is inconsistent (run index_pair_vertices)");
      std::vector<Eigen::MatrixXd> out(gradients.size(), Eigen::MatrixXd(n, 3));
      if (gradients.empty() || n == 0) return out;
      require(all_in_range(pairs.source, sources) && all_in_range(pairs.target, targets),
              "gradient_rhs: a pair names a triangle out of range");

      const size_t vertex_bytes = static_cast<size_t>(n) * 3 * sizeof(float);
      const size_t source_bytes = static_cast<size_t>(sources) * 9 * sizeof(float);
      const ChunkPlan plan =
          vk::plan_chunks({{static_cast<size_t>(targets) * 6 * sizeof(float), 0, false},
                           {static_cast<size_t>(rows) * 2 * sizeof(int32_t), 0, false},
                           {offset.size() * sizeof(int32_t), 0, false},
                           {entries * sizeof(uint32_t), 0, false},
                           {source_bytes, 0, true},
                           {vertex_bytes, 0, true}},
                          static_cast<size_t>(n), gradients.size(), limits(per_item_groups()), false);
      // Rows 0 and 1 of each target V^-1: all tri::gradient_operator needs.
      Buffer G(context_, static_cast<size_t>(targets) * 6 * sizeof(float));
      Eigen::Map<RowMajorF>(G.data<float>(), targets, 6) = target.Vinv.leftCols(6).cast<float>();
      Buffer pair_buffer(context_, static_cast<size_t>(rows) * 2 * sizeof(int32_t));
      for (Eigen::Index p = 0; p < rows; ++p) {
        pair_buffer.data<int32_t>()[2 * p] = pairs.source[p];
        pair_buffer.data<int32_t>()[2 * p + 1] = pairs.target[p];
      }
      Buffer offset_buffer(context_, offset.size() * sizeof(int32_t));
      std::copy(offset.begin(), offset.end(), offset_buffer.data<int32_t>());
      Buffer entry_buffer(context_, entries * sizeof(uint32_t));
      for (size_t e = 0; e < entries; ++e)
        entry_buffer.data<uint32_t>()[e] =
            static_cast<uint32_t>(pairs.vertex_rows_row[e]) * 4u + pairs.vertex_rows_corner[e];
      Buffer Q(context_, plan.shapes * source_bytes), rhs(context_, plan.shapes * vertex_bytes);
      for (size_t k0 = 0; k0 < gradients.size(); k0 += plan.shapes) {
        const size_t kc = std::min(plan.shapes, gradients.size() - k0);
        for_each_shape(
            kc, [&](size_t j) { upload_rows(gradients[k0 + j], 0, sources, Q.data<float>() + j * 9 * sources); });
        const RhsCounts counts{u32(n), u32(sources), u32(kc)};
        rhs_.dispatch({&G, &pair_buffer, &offset_buffer, &entry_buffer, &Q, &rhs}, &counts,
                      groups(static_cast<size_t>(n)), u32(kc));
        for_each_shape(kc, [&](size_t j) { download_rows(rhs.data<float>() + j * 3 * n, n, out[k0 + j], 0); });
      }
      return out;
    });
  }

  MappingDecomposition decompose_mappings(const std::vector<Eigen::MatrixXd>& S,
                                          const std::vector<Eigen::MatrixXd>& T) override {
    return reported("decompose_mappings", [&] {
      const size_t P = S.size();
      const Eigen::Index m = S.empty() ? 0 : S[0].rows();
      require(T.size() == P && same_shape(S, m, 9) && same_shape(T, m, 9),
              "decompose_mappings: S and T need one #F x 9 matrix per example, all with the same #F");
      MappingDecomposition maps;
      maps.quat.assign(P, Eigen::MatrixXd(m, 4));
      maps.log_sym.assign(P, Eigen::MatrixXd(m, 6));
      maps.flagged.assign(P, std::vector<uint8_t>(static_cast<size_t>(m), 0));
      if (P == 0 || m == 0) return maps;

      const ChunkPlan plan = vk::plan_chunks({{0, 9 * sizeof(float), true},
                                              {0, 9 * sizeof(float), true},
                                              {0, 4 * sizeof(float), true},
                                              {0, 6 * sizeof(float), true},
                                              {0, sizeof(uint32_t), true}},
                                             static_cast<size_t>(m), P, limits(per_item_groups()), true);
      const size_t cells = plan.shapes * plan.items;
      Buffer Sb(context_, cells * 9 * sizeof(float)), Tb(context_, cells * 9 * sizeof(float)),
          quat(context_, cells * 4 * sizeof(float)), log_sym(context_, cells * 6 * sizeof(float)),
          flagged(context_, cells * sizeof(uint32_t));
      for (Eigen::Index t0 = 0; t0 < m; t0 += static_cast<Eigen::Index>(plan.items)) {
        const Eigen::Index tc = std::min<Eigen::Index>(static_cast<Eigen::Index>(plan.items), m - t0);
        for (size_t m0 = 0; m0 < P; m0 += plan.shapes) {
          const size_t mc = std::min(plan.shapes, P - m0);
          for_each_shape(mc, [&](size_t j) {
            upload_rows(S[m0 + j], t0, tc, Sb.data<float>() + j * 9 * tc);
            upload_rows(T[m0 + j], t0, tc, Tb.data<float>() + j * 9 * tc);
          });
          const DecomposeCounts counts{u32(tc), u32(mc)};
          decompose_.dispatch({&Sb, &Tb, &quat, &log_sym, &flagged}, &counts, groups(static_cast<size_t>(tc)), u32(mc));
          for_each_shape(mc, [&](size_t j) {
            download_rows(quat.data<float>() + j * 4 * tc, tc, maps.quat[m0 + j], t0);
            download_rows(log_sym.data<float>() + j * 6 * tc, tc, maps.log_sym[m0 + j], t0);
            const uint32_t* flags = flagged.data<uint32_t>() + j * tc;
            std::transform(flags, flags + tc, maps.flagged[m0 + j].begin() + t0,
                           [](uint32_t f) { return static_cast<uint8_t>(f != 0); });
          });
        }
      }
      return maps;
    });
  }

  std::vector<RegionSums> region_sums(const RegionVertices& regions,
                                      const std::vector<Eigen::MatrixXd>& example_displacements,
                                      const std::vector<Eigen::MatrixXd>& displacements) override {
    return reported("region_sums", [&] {
      require(valid_offsets(regions.offset, regions.vertex.size()),
              "region_sums: RegionVertices::offset must run from 0 to the vertex count, never decreasing");
      const Eigen::Index R = regions.regions(), P = static_cast<Eigen::Index>(example_displacements.size());
      const Eigen::Index n = !displacements.empty()           ? displacements[0].rows()
                             : !example_displacements.empty() ? example_displacements[0].rows()
                                                              : 0;
      require(same_shape(displacements, n, 3) && same_shape(example_displacements, n, 3),
              "region_sums: every displacement field must be #V x 3 with the same #V");
      std::vector<RegionSums> out(displacements.size(),
                                  RegionSums{Eigen::MatrixXd::Zero(R, P), Eigen::VectorXd::Zero(R)});
      if (displacements.empty() || R == 0) return out;
      require(all_in_range(regions.vertex, n), "region_sums: a region names a vertex out of range");

      const size_t vertex_bytes = static_cast<size_t>(n) * 3 * sizeof(float);
      const size_t sums_bytes = static_cast<size_t>(R * (P + 1)) * sizeof(float);
      const ChunkPlan plan =
          vk::plan_chunks({{regions.offset.size() * sizeof(int32_t), 0, false},
                           {regions.vertex.size() * sizeof(int32_t), 0, false},
                           {static_cast<size_t>(P) * vertex_bytes, 0, false},
                           {vertex_bytes, 0, true},
                           {sums_bytes, 0, true}},
                          static_cast<size_t>(R), displacements.size(), limits(context_.limits().max_groups_x), false);
      Buffer offset(context_, regions.offset.size() * sizeof(int32_t));
      std::copy(regions.offset.begin(), regions.offset.end(), offset.data<int32_t>());
      Buffer vertex(context_, regions.vertex.size() * sizeof(int32_t));
      std::copy(regions.vertex.begin(), regions.vertex.end(), vertex.data<int32_t>());
      Buffer E(context_, static_cast<size_t>(P) * vertex_bytes);
      for (Eigen::Index e = 0; e < P; ++e) upload_rows(example_displacements[e], 0, n, E.data<float>() + e * 3 * n);
      Buffer D(context_, plan.shapes * vertex_bytes), sums(context_, plan.shapes * sums_bytes);
      for (size_t k0 = 0; k0 < displacements.size(); k0 += plan.shapes) {
        const size_t kc = std::min(plan.shapes, displacements.size() - k0);
        for_each_shape(kc, [&](size_t j) { upload_rows(displacements[k0 + j], 0, n, D.data<float>() + j * 3 * n); });
        const SumCounts counts{u32(n), u32(R), u32(P), u32(kc)};
        sums_.dispatch({&offset, &vertex, &E, &D, &sums}, &counts, u32(R), u32(kc));
        for (size_t j = 0; j < kc; ++j) {
          const Eigen::Map<const RowMajorF> s(sums.data<float>() + j * R * (P + 1), R, P + 1);
          out[k0 + j].Btv = s.leftCols(P).cast<double>();
          out[k0 + j].vtv = s.col(P).cast<double>();
        }
      }
      return out;
    });
  }

  std::vector<Eigen::MatrixXd> blend_gradients(const MappingDecomposition& maps,
                                               const std::vector<Eigen::MatrixXd>& weights,
                                               const std::vector<Eigen::MatrixXd>& J) override {
    return reported("blend_gradients", [&] {
      const Eigen::Index P = maps.examples(), m = J.empty() ? 0 : J[0].rows();
      require(same_shape(J, m, 9), "blend_gradients: every J must be #F x 9 with the same #F");
      require(maps.log_sym.size() == maps.quat.size() && same_shape(maps.quat, m, 4) && same_shape(maps.log_sym, m, 6),
              "blend_gradients: the mappings need a #F x 4 quat and a #F x 6 log_sym per example");
      require(weights.size() == J.size() && same_shape(weights, m, P),
              "blend_gradients: one #F x P weight matrix per shape");
      std::vector<Eigen::MatrixXd> out(J.size(), Eigen::MatrixXd(m, 9));
      if (J.empty() || m == 0) return out;

      const size_t Pn = static_cast<size_t>(P);
      const ChunkPlan plan = vk::plan_chunks({{0, Pn * 4 * sizeof(float), false},
                                              {0, Pn * 6 * sizeof(float), false},
                                              {0, Pn * sizeof(float), true},
                                              {0, 9 * sizeof(float), true},
                                              {0, 9 * sizeof(float), true}},
                                             static_cast<size_t>(m), J.size(), limits(per_item_groups()), true);
      Buffer quat(context_, Pn * plan.items * 4 * sizeof(float)),
          log_sym(context_, Pn * plan.items * 6 * sizeof(float)),
          W(context_, std::max<size_t>(1, plan.shapes * plan.items * Pn) * sizeof(float)),
          Jb(context_, plan.shapes * plan.items * 9 * sizeof(float)),
          blended(context_, plan.shapes * plan.items * 9 * sizeof(float));
      for (Eigen::Index t0 = 0; t0 < m; t0 += static_cast<Eigen::Index>(plan.items)) {
        const Eigen::Index tc = std::min<Eigen::Index>(static_cast<Eigen::Index>(plan.items), m - t0);
        for (Eigen::Index e = 0; e < P; ++e) {
          upload_rows(maps.quat[e], t0, tc, quat.data<float>() + e * 4 * tc);
          upload_rows(maps.log_sym[e], t0, tc, log_sym.data<float>() + e * 6 * tc);
        }
        for (size_t k0 = 0; k0 < J.size(); k0 += plan.shapes) {
          const size_t kc = std::min(plan.shapes, J.size() - k0);
          for_each_shape(kc, [&](size_t j) {
            if (P > 0) upload_rows(weights[k0 + j], t0, tc, W.data<float>() + j * tc * P);
            upload_rows(J[k0 + j], t0, tc, Jb.data<float>() + j * 9 * tc);
          });
          const BlendCounts counts{u32(tc), u32(P), u32(kc)};
          blend_.dispatch({&quat, &log_sym, &W, &Jb, &blended}, &counts, groups(static_cast<size_t>(tc)), u32(kc));
          for_each_shape(kc, [&](size_t j) { download_rows(blended.data<float>() + j * 9 * tc, tc, out[k0 + j], t0); });
        }
      }
      return out;
    });
  }

  // Native chains where the static data and one shape fit the device (on a
  // full head by far); otherwise the composition of the single kernels,
  // which split triangles into chunks where the chains cannot.
  std::unique_ptr<TransferChain> transfer_chain(const TransferChainData& data) override {
    return reported("transfer_chain", [&]() -> std::unique_ptr<TransferChain> {
      validate(data);
      auto chain = std::make_unique<VulkanTransferChain>(runtime(), pipelines(), data);
      if (!chain->fits()) return composed_transfer_chain(*this, data);
      return chain;
    });
  }

  std::unique_ptr<RetargetChain> retarget_chain(const RetargetChainData& data) override {
    return reported("retarget_chain", [&]() -> std::unique_ptr<RetargetChain> {
      validate(data);
      auto chain = std::make_unique<VulkanRetargetChain>(runtime(), pipelines(), data);
      if (!chain->fits()) return composed_retarget_chain(*this, data);
      return chain;
    });
  }

 private:
  VulkanBackend(const VulkanOptions& options, const std::pair<std::string, std::string>& wanted)
      : context_(wanted.first, wanted.second, options.gpu_only),
        // A multiple of 16, as Buffer rounds its size up to one.
        max_buffer_bytes_((options.max_buffer_bytes > 0
                               ? std::min(options.max_buffer_bytes, context_.limits().max_buffer_bytes)
                               : context_.limits().max_buffer_bytes) /
                          16 * 16),
        gradients_(context_, spirv::deformation_gradients.words, spirv::deformation_gradients.bytes, 5,
                   sizeof(GradientCounts)),
        rhs_(context_, spirv::gradient_rhs.words, spirv::gradient_rhs.bytes, 6, sizeof(RhsCounts)),
        decompose_(context_, spirv::decompose_mappings.words, spirv::decompose_mappings.bytes, 5,
                   sizeof(DecomposeCounts)),
        sums_(context_, spirv::region_sums.words, spirv::region_sums.bytes, 5, sizeof(SumCounts)),
        blend_(context_, spirv::blend_gradients.words, spirv::blend_gradients.bytes, 5, sizeof(BlendCounts)),
        transfer_changes_(context_, spirv::transfer_changes.words, spirv::transfer_changes.bytes, 5,
                          sizeof(TransferChangeCounts)),
        retarget_changes_(context_, spirv::retarget_changes.words, spirv::retarget_changes.bytes, 12,
                          sizeof(RetargetChangeCounts)),
        vertex_weights_(context_, spirv::vertex_weights.words, spirv::vertex_weights.bytes, 4,
                        sizeof(VertexWeightCounts)),
        direct_(context_.unified_memory() && !options.force_staging) {}

  // Runs one kernel call: a DeviceError from it names the kernel and the
  // device, e.g. "blend_gradients on <device>: vkAllocateMemory failed: ...".
  template <class Body>
  auto reported(const char* kernel, Body&& body) -> decltype(body()) {
    return keysmith::reported(context_, kernel, std::forward<Body>(body));
  }

  // Items one dispatch covers when each invocation takes one item.
  size_t per_item_groups() const { return size_t{context_.limits().max_groups_x} * vk::kGroupSize; }
  vk::ChunkLimits limits(size_t max_items) const {
    return {max_buffer_bytes_, context_.limits().memory_bytes, max_items, context_.limits().max_groups_y};
  }

  // The chains' budget: every buffer of a chunk within the smaller of the
  // host-visible and the device-local memory's halves.
  ChainRuntime runtime() {
    vk::ChunkLimits chain_limits = limits(1);
    chain_limits.memory_bytes = std::min(context_.limits().memory_bytes, context_.limits().device_memory_bytes);
    return {context_, chain_limits, direct_};
  }
  ChainPipelines pipelines() const { return {transfer_changes_, retarget_changes_, vertex_weights_, rhs_}; }

  vk::Context context_;
  size_t max_buffer_bytes_;
  vk::Pipeline gradients_, rhs_, decompose_, sums_, blend_;
  vk::Pipeline transfer_changes_, retarget_changes_, vertex_weights_;
  bool direct_;
};

}  // namespace

std::unique_ptr<KernelBackend> make_vulkan_backend(const VulkanOptions& options) {
  return std::make_unique<VulkanBackend>(options);
}

bool vulkan_compiled_in() { return true; }

}  // namespace keysmith
