// Writes an OBJ folder (Neutral.obj and one <name>.obj per shape, the layout
// read_obj_folder reads) while its shapes are still being made: for capture
// sequences of thousands of frames, which are more use to a pipeline as files
// than as one GLB. The files go to a staging folder, and finish() renames it
// to the destination, so the folder appears complete or not at all.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "host/core/mesh.h"

namespace keysmith {

// The file every OBJ folder keysmith writes holds: the mark that lets a
// later run replace it (obj_folder_replaceable).
inline constexpr const char* kObjFolderMark = ".keysmith-output";

// Whether an OBJ-folder output may go to `folder`: it does not exist, or is
// an empty folder, or is an earlier keysmith OBJ folder output (it holds
// kObjFolderMark and nothing but .obj files besides). Anything else would
// be destroyed by the replacement; `why` then says what is in the way.
bool obj_folder_replaceable(const std::string& folder, std::string& why);

class ObjFolderWriter {
 public:
  // Starts `folder` with `neutral`. `staging`: where the files wait (kept
  // when the writer does not finish, for a later one to resume()); empty: a
  // temporary folder beside `folder`, removed if the writer does not finish.
  // Throws InputError "<folder>: cannot write: <reason>".
  ObjFolderWriter(const std::string& folder, const Mesh& neutral, const std::string& staging = "");
  ~ObjFolderWriter();
  ObjFolderWriter(const ObjFolderWriter&) = delete;
  ObjFolderWriter& operator=(const ObjFolderWriter&) = delete;

  // What add() wrote: the shape's name and its file's hash.
  struct Record {
    std::string name;
    std::uint64_t hash = 0;
  };
  // Writes `<name>.obj`: `positions` (#V x 3) with the neutral's faces.
  // Throws InputError naming the folder and the shape when the name cannot be
  // a file name, was used already or the vertex count differs.
  Record add(const std::string& name, const Eigen::MatrixXd& positions);

  // Continues an earlier writer's staging folder: takes the records whose
  // files are there with their hashes, in order, up to the first that is not;
  // removes every other shape file. Returns how many it took.
  size_t resume(const std::vector<Record>& done);

  // Marks the staging folder (kObjFolderMark) and renames it to the
  // destination; an existing folder there is replaced only when
  // obj_folder_replaceable allows it. Throws InputError "<folder>: cannot
  // write: <reason>".
  void finish();

 private:
  std::string folder_, staging_;
  Eigen::MatrixXi F_;
  Eigen::Index vertex_count_ = 0;
  bool persistent_ = false, finished_ = false;
  std::vector<std::string> names_;
};

}  // namespace keysmith
