// An Embree 3 device and one scene of triangles, released in the right order,
// with the first error Embree reported. Embree's error callback only records
// (it may run on any thread); check() throws afterwards (a typed error,
// host/core/errors.h), so no exception ever crosses Embree's C frames.
#pragma once

#include <embree3/rtcore.h>

#include <Eigen/Core>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace keysmith {

class EmbreeScene {
 public:
  // `what` names the user in messages ("closest-point index"); `config` is
  // rtcNewDevice's configuration string ("threads=1"). Throws NumericalError
  // when Embree cannot create the device or the scene.
  EmbreeScene(std::string what, const char* config);
  EmbreeScene(const EmbreeScene&) = delete;
  EmbreeScene& operator=(const EmbreeScene&) = delete;

  RTCDevice device() const { return device_.get(); }
  RTCScene scene() const { return scene_.get(); }

  // Adds one triangle geometry over all of `V` (#V x 3, as float) holding rows
  // `triangles` of `F` (#F x 3), or every row when `triangles` is empty:
  // Embree's primitive p is triangle triangles[p] (or p). Throws NumericalError
  // when Embree fails.
  void add_triangles(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const std::vector<int>& triangles = {});

  // Builds the BVH; throws NumericalError when Embree fails.
  void commit();

  // Throws NumericalError "<what> (Embree), <step>: error <code>: <message>"
  // when Embree has reported an error since the scene was made.
  void check(const char* step) const;

 private:
  static void record(void* user, RTCError code, const char* message);

  // Declared in this order so that the scene goes before the device and the
  // device before the error log its callback writes to, also when the
  // constructor throws half-way.
  std::string what_;
  mutable std::mutex mutex_;
  std::string error_;
  std::unique_ptr<RTCDeviceTy, decltype(&rtcReleaseDevice)> device_{nullptr, rtcReleaseDevice};
  std::unique_ptr<RTCSceneTy, decltype(&rtcReleaseScene)> scene_{nullptr, rtcReleaseScene};
};

}  // namespace keysmith
