#include "host/batch/output_writer.h"

#include <filesystem>
#include <nlohmann/json.hpp>

#include "host/io/obj_folder_writer.h"

namespace keysmith {
namespace {

using json = nlohmann::json;

json form_json(const GlbWriter::Form& form) {
  return json{{"dense", form.dense}, {"listed", form.listed}, {"accessor", form.accessor}};
}

GlbWriter::Form form_of(const json& j) {
  return GlbWriter::Form{j.at("dense").get<bool>(), j.at("listed").get<std::uint32_t>(),
                         j.at("accessor").get<std::string>()};
}

class GlbOutput final : public OutputWriter {
 public:
  GlbOutput(const std::string& out, const Mesh& neutral, const GlbWriter::Storage& storage)
      : glb_(out, neutral, storage) {}

  std::shared_ptr<void> prepare(const std::string& name, const Eigen::MatrixXd& positions, int index) const override {
    return std::make_shared<GlbWriter::Prepared>(glb_.prepare(name, positions, index));
  }

  std::string add(const std::string& name, const Eigen::MatrixXd& positions, std::shared_ptr<void> prepared) override {
    const GlbWriter::Record r = prepared ? glb_.add(std::move(*std::static_pointer_cast<GlbWriter::Prepared>(prepared)))
                                         : glb_.add(name, positions);
    json record{{"name", r.name}, {"position", form_json(r.position)}, {"bytes", r.bytes}, {"hash", r.hash}};
    if (r.has_normal) record["normal"] = form_json(r.normal);
    return record.dump();
  }

  size_t resume(const std::vector<std::string>& records) override {
    std::vector<GlbWriter::Record> done;
    for (const std::string& text : records) {
      try {
        const json j = json::parse(text);
        GlbWriter::Record r;
        r.name = j.at("name").get<std::string>();
        r.position = form_of(j.at("position"));
        r.has_normal = j.contains("normal");
        if (r.has_normal) r.normal = form_of(j.at("normal"));
        r.bytes = j.at("bytes").get<std::uint64_t>();
        r.hash = j.at("hash").get<std::uint64_t>();
        done.push_back(std::move(r));
      } catch (const std::exception&) {
        break;
      }
    }
    return glb_.resume(done);
  }

  void finish() override { glb_.finish(); }

 private:
  GlbWriter glb_;
};

class ObjFolderOutput final : public OutputWriter {
 public:
  ObjFolderOutput(const std::string& out, const Mesh& neutral, const std::string& staging)
      : objs_(out, neutral, staging) {}

  std::shared_ptr<void> prepare(const std::string&, const Eigen::MatrixXd&, int) const override { return nullptr; }

  std::string add(const std::string& name, const Eigen::MatrixXd& positions, std::shared_ptr<void>) override {
    const ObjFolderWriter::Record r = objs_.add(name, positions);
    return json{{"name", r.name}, {"hash", r.hash}}.dump();
  }

  size_t resume(const std::vector<std::string>& records) override {
    std::vector<ObjFolderWriter::Record> done;
    for (const std::string& text : records) {
      try {
        const json j = json::parse(text);
        done.push_back({j.at("name").get<std::string>(), j.at("hash").get<std::uint64_t>()});
      } catch (const std::exception&) {
        break;
      }
    }
    return objs_.resume(done);
  }

  void finish() override { objs_.finish(); }

 private:
  ObjFolderWriter objs_;
};

}  // namespace

bool is_glb_output(const std::string& out) { return std::filesystem::path(out).extension() == ".glb"; }

std::unique_ptr<OutputWriter> open_output(const std::string& out, const Mesh& neutral,
                                          const GlbWriter::Storage& storage) {
  if (is_glb_output(out)) return std::make_unique<GlbOutput>(out, neutral, storage);
  return std::make_unique<ObjFolderOutput>(out, neutral, storage.data_path);
}

}  // namespace keysmith
