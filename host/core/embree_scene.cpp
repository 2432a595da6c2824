#include "host/core/embree_scene.h"

#include <utility>

#include "host/core/errors.h"

namespace keysmith {

EmbreeScene::EmbreeScene(std::string what, const char* config) : what_(std::move(what)) {
  device_.reset(rtcNewDevice(config));
  if (!device_)
    throw NumericalError(what_ + " (Embree): no device: error " +
                         std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))));
  rtcSetDeviceErrorFunction(device_.get(), record, this);
  scene_.reset(rtcNewScene(device_.get()));
  check("creating the scene");
}

void EmbreeScene::record(void* user, RTCError code, const char* message) {
  auto* self = static_cast<EmbreeScene*>(user);
  const std::lock_guard<std::mutex> lock(self->mutex_);
  if (self->error_.empty())
    self->error_ = "error " + std::to_string(static_cast<int>(code)) + ": " + (message ? message : "");
}

void EmbreeScene::check(const char* step) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  if (!error_.empty()) throw NumericalError(what_ + " (Embree), " + step + ": " + error_);
}

void EmbreeScene::add_triangles(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const std::vector<int>& triangles) {
  const size_t count = triangles.empty() ? static_cast<size_t>(F.rows()) : triangles.size();
  const std::unique_ptr<RTCGeometryTy, decltype(&rtcReleaseGeometry)> geometry(
      rtcNewGeometry(device(), RTC_GEOMETRY_TYPE_TRIANGLE), rtcReleaseGeometry);
  check("creating the geometry");
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
      geometry.get(), RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), static_cast<size_t>(V.rows())));
  auto* indices = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(geometry.get(), RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), count));
  check("allocating buffers");
  for (Eigen::Index v = 0; v < V.rows(); ++v)
    for (int k = 0; k < 3; ++k) vertices[3 * v + k] = static_cast<float>(V(v, k));
  for (size_t p = 0; p < count; ++p) {
    const Eigen::Index t = triangles.empty() ? static_cast<Eigen::Index>(p) : triangles[p];
    for (int k = 0; k < 3; ++k) indices[3 * p + static_cast<size_t>(k)] = static_cast<unsigned>(F(t, k));
  }
  rtcCommitGeometry(geometry.get());
  rtcAttachGeometry(scene(), geometry.get());  // the scene holds its own reference
  check("attaching the geometry");
}

void EmbreeScene::commit() {
  rtcCommitScene(scene());
  check("building the BVH");
}

}  // namespace keysmith
