// Compute pipelines of the Vulkan backend. Each owns one descriptor set that is
// rewritten before every dispatch; that is safe because dispatch() waits for
// the device before returning, so the set is never in use when it changes.
#include "compute/vulkan/compute_pipeline.h"

#include <stdexcept>
#include <string>

#include "compute/device_error.h"

namespace keysmith::vk {

Pipeline::Pipeline(Context& context, const uint32_t* words, size_t bytes, uint32_t bindings, uint32_t push_bytes)
    : context_(context), bindings_(bindings), push_bytes_(push_bytes) {
  const VkDevice device = context_.device();
  // More bindings than the device allows would make the layout invalid
  // usage (undefined behaviour), not an error the driver reports.
  if (bindings > context_.limits().max_storage_buffers)
    throw DeviceError("Vulkan: " + context_.device_name() + " allows " +
                      std::to_string(context_.limits().max_storage_buffers) +
                      " storage buffers per shader; a kernel needs " + std::to_string(bindings));
  try {
    VkShaderModuleCreateInfo module{};
    module.sType = VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO;
    module.codeSize = bytes;
    module.pCode = words;
    check(vkCreateShaderModule(device, &module, nullptr, &module_), "vkCreateShaderModule");

    std::vector<VkDescriptorSetLayoutBinding> slots(bindings);
    for (uint32_t b = 0; b < bindings; ++b) {
      slots[b].binding = b;
      slots[b].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
      slots[b].descriptorCount = 1;
      slots[b].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
    }
    VkDescriptorSetLayoutCreateInfo set_layout{};
    set_layout.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO;
    set_layout.bindingCount = bindings;
    set_layout.pBindings = slots.data();
    check(vkCreateDescriptorSetLayout(device, &set_layout, nullptr, &set_layout_), "vkCreateDescriptorSetLayout");

    VkPushConstantRange push{};
    push.stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
    push.size = push_bytes;
    VkPipelineLayoutCreateInfo layout{};
    layout.sType = VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO;
    layout.setLayoutCount = 1;
    layout.pSetLayouts = &set_layout_;
    layout.pushConstantRangeCount = 1;
    layout.pPushConstantRanges = &push;
    check(vkCreatePipelineLayout(device, &layout, nullptr, &layout_), "vkCreatePipelineLayout");

    const VkSpecializationMapEntry group_entry{0, 0, sizeof(uint32_t)};
    VkSpecializationInfo specialization{};
    specialization.mapEntryCount = 1;
    specialization.pMapEntries = &group_entry;
    specialization.dataSize = sizeof(kGroupSize);
    specialization.pData = &kGroupSize;
    VkComputePipelineCreateInfo pipeline{};
    pipeline.sType = VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO;
    pipeline.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    pipeline.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    pipeline.stage.module = module_;
    pipeline.stage.pName = "main";
    pipeline.stage.pSpecializationInfo = &specialization;
    pipeline.layout = layout_;
    check(vkCreateComputePipelines(device, VK_NULL_HANDLE, 1, &pipeline, nullptr, &pipeline_),
          "vkCreateComputePipelines");

    const VkDescriptorPoolSize size{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, bindings};
    VkDescriptorPoolCreateInfo pool{};
    pool.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO;
    pool.maxSets = 1;
    pool.poolSizeCount = 1;
    pool.pPoolSizes = &size;
    check(vkCreateDescriptorPool(device, &pool, nullptr, &pool_), "vkCreateDescriptorPool");
    VkDescriptorSetAllocateInfo alloc{};
    alloc.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO;
    alloc.descriptorPool = pool_;
    alloc.descriptorSetCount = 1;
    alloc.pSetLayouts = &set_layout_;
    check(vkAllocateDescriptorSets(device, &alloc, &set_), "vkAllocateDescriptorSets");
  } catch (...) {
    release();
    throw;
  }
}

Pipeline::~Pipeline() { release(); }

void Pipeline::release() {
  const VkDevice device = context_.device();
  if (pool_ != VK_NULL_HANDLE) vkDestroyDescriptorPool(device, pool_, nullptr);
  if (pipeline_ != VK_NULL_HANDLE) vkDestroyPipeline(device, pipeline_, nullptr);
  if (layout_ != VK_NULL_HANDLE) vkDestroyPipelineLayout(device, layout_, nullptr);
  if (set_layout_ != VK_NULL_HANDLE) vkDestroyDescriptorSetLayout(device, set_layout_, nullptr);
  if (module_ != VK_NULL_HANDLE) vkDestroyShaderModule(device, module_, nullptr);
  pool_ = VK_NULL_HANDLE;
  pipeline_ = VK_NULL_HANDLE;
  layout_ = VK_NULL_HANDLE;
  set_layout_ = VK_NULL_HANDLE;
  module_ = VK_NULL_HANDLE;
}

namespace {

void write_set(VkDevice device, VkDescriptorSet set, const std::vector<const Buffer*>& buffers) {
  const auto count = static_cast<uint32_t>(buffers.size());
  std::vector<VkDescriptorBufferInfo> infos(count);
  std::vector<VkWriteDescriptorSet> writes(count);
  for (uint32_t b = 0; b < count; ++b) {
    infos[b] = {buffers[b]->handle(), 0, VK_WHOLE_SIZE};
    writes[b].sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
    writes[b].dstSet = set;
    writes[b].dstBinding = b;
    writes[b].descriptorCount = 1;
    writes[b].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    writes[b].pBufferInfo = &infos[b];
  }
  vkUpdateDescriptorSets(device, count, writes.data(), 0, nullptr);
}

}  // namespace

void Pipeline::dispatch(const std::vector<const Buffer*>& buffers, const void* push, uint32_t groups_x,
                        uint32_t groups_y) {
  if (buffers.size() != bindings_) throw std::logic_error("Pipeline::dispatch: wrong number of buffers");
  if (groups_x == 0 || groups_y == 0) return;
  write_set(context_.device(), set_, buffers);
  context_.submit_and_wait([&](VkCommandBuffer cb) {
    record(cb, set_, push, groups_x, groups_y);
    // Host writes before the submit are visible to the shader by the submit
    // itself; the shader's writes need this barrier to reach the host.
    host_read_barrier(cb);
  });
}

void Pipeline::record(VkCommandBuffer cb, VkDescriptorSet set, const void* push, uint32_t groups_x,
                      uint32_t groups_y) const {
  if (groups_x == 0 || groups_y == 0) return;
  vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_);
  vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, layout_, 0, 1, &set, 0, nullptr);
  vkCmdPushConstants(cb, layout_, VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes_, push);
  vkCmdDispatch(cb, groups_x, groups_y, 1);
}

DescriptorSets::DescriptorSets(Context& context, uint32_t sets, uint32_t buffers) : device_(context.device()) {
  const VkDescriptorPoolSize size{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, buffers};
  VkDescriptorPoolCreateInfo pool{};
  pool.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO;
  pool.maxSets = sets;
  pool.poolSizeCount = 1;
  pool.pPoolSizes = &size;
  check(vkCreateDescriptorPool(device_, &pool, nullptr, &pool_), "vkCreateDescriptorPool");
}

DescriptorSets::~DescriptorSets() { vkDestroyDescriptorPool(device_, pool_, nullptr); }

VkDescriptorSet DescriptorSets::bind(const Pipeline& pipeline, const std::vector<const Buffer*>& buffers) {
  VkDescriptorSetAllocateInfo alloc{};
  alloc.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO;
  alloc.descriptorPool = pool_;
  alloc.descriptorSetCount = 1;
  const VkDescriptorSetLayout layout = pipeline.set_layout();
  alloc.pSetLayouts = &layout;
  VkDescriptorSet set = VK_NULL_HANDLE;
  check(vkAllocateDescriptorSets(device_, &alloc, &set), "vkAllocateDescriptorSets");
  rebind(pipeline, set, buffers);
  return set;
}

void DescriptorSets::rebind(const Pipeline& pipeline, VkDescriptorSet set, const std::vector<const Buffer*>& buffers) {
  if (buffers.size() != pipeline.bindings()) throw std::logic_error("DescriptorSets::bind: wrong number of buffers");
  write_set(device_, set, buffers);
}

}  // namespace keysmith::vk
