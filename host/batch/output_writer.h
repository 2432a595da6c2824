// Where a job's shapes go, behind one interface for the job's sink and its
// resumable state: a GLB (--out ending in .glb, GlbWriter) or an OBJ folder
// (any other --out, ObjFolderWriter), chosen by the path. Each added shape
// gives a record (JSON text) for the job's journal, and resume() takes such
// records back after a crash, as far as the data on disk confirm them.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/glb_writer.h"

namespace keysmith {

class OutputWriter {
 public:
  virtual ~OutputWriter() = default;
  // The part of writing a shape that needs nothing else (a GLB's float32
  // delta): safe from several threads at once; may return null.
  virtual std::shared_ptr<void> prepare(const std::string& name, const Eigen::MatrixXd& positions, int index) const = 0;
  // Appends the shape (from `prepared` when given); returns its record.
  virtual std::string add(const std::string& name, const Eigen::MatrixXd& positions,
                          std::shared_ptr<void> prepared) = 0;
  // Takes an interrupted writer's records, in order; returns how many.
  virtual size_t resume(const std::vector<std::string>& records) = 0;
  virtual void finish() = 0;
};

// True for an output path that names a GLB (ends in .glb).
bool is_glb_output(const std::string& out);

// The writer for `out`: a GLB with `storage`, or an OBJ folder staged at
// storage.data_path (GLB-only settings, the JSON reservation and asset
// extras, do not apply to it).
std::unique_ptr<OutputWriter> open_output(const std::string& out, const Mesh& neutral,
                                          const GlbWriter::Storage& storage);

}  // namespace keysmith
