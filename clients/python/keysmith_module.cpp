// The Python module `keysmith`: the public C++ API (include/keysmith/) with
// numpy arrays in and out.
//
//   import keysmith
//   src = keysmith.load("source.glb")      # .vertices (n,3), .triangles (m,3), .names, .deltas (k,n,3)
//   tgt = keysmith.load("target.glb")      # or keysmith.Blendshapes(vertices, triangles, names, deltas)
//   res = keysmith.retarget(src, tgt, markers="m.txt", pairs="p.tsv")
//   res.save("out.glb")
//
// Arrays: a set's arrays are read-only numpy views of its own memory (no
// copy); a float64 C-contiguous (k, n, 3) deltas array given to Blendshapes
// is read in place (the set keeps a reference to it), any other is converted
// once. The GIL is released while keysmith computes; a progress callback is
// called with it held, and Ctrl-C stops a call (KeyboardInterrupt) after the
// batch in flight. Errors are the library's typed errors as Python
// exceptions (keysmith.InputError, ...), each with the command line's
// exit_code.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <mutex>
#include <optional>

#include "keysmith/keysmith.h"

namespace py = pybind11;
namespace ks = keysmith;

namespace {

// Read-only numpy view of `rows` x `cols` values at `data`, kept alive by `base`.
template <class T>
py::array view(const T* data, std::vector<py::ssize_t> shape, py::handle base) {
  py::array a(py::dtype::of<T>(), std::move(shape), {}, data, base);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

template <class Matrix>
Matrix rows_of_three(const py::array& array, const char* what) {
  using Scalar = typename Matrix::Scalar;
  const auto a = py::array_t<Scalar, py::array::c_style | py::array::forcecast>::ensure(array);
  if (!a || a.ndim() != 2 || a.shape(1) != 3) throw ks::InputError(std::string(what) + " must be an (n, 3) array");
  Matrix m(a.shape(0), 3);
  std::copy(a.data(), a.data() + a.size(), m.data());
  return m;
}

ks::Blendshapes make_blendshapes(const py::array& vertices, const py::array& triangles, std::vector<std::string> names,
                                 const py::object& deltas, const std::string& label) {
  auto V = rows_of_three<ks::Blendshapes::Vertices>(vertices, "vertices");
  auto F = rows_of_three<ks::Blendshapes::Triangles>(triangles, "triangles");
  if (deltas.is_none()) {
    if (!names.empty()) throw ks::InputError(label + ": names given without deltas");
    return ks::Blendshapes(std::move(V), std::move(F), {}, {}, label);
  }
  auto D = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(deltas);
  if (!D || D.ndim() != 3 || D.shape(0) != static_cast<py::ssize_t>(names.size()) || D.shape(1) != V.rows() ||
      D.shape(2) != 3)
    throw ks::InputError(label + ": deltas must be a (k, n, 3) array with one row per name (" +
                         std::to_string(names.size()) + " names, " + std::to_string(V.rows()) + " vertices)");
  // The set reads the array in place; its owner gives the reference back
  // under the GIL (the last copy of a set may go on a thread without it).
  auto* ref = new py::object(D);
  std::shared_ptr<const void> owner(ref, [](const void* p) {
    py::gil_scoped_acquire gil;
    delete static_cast<const py::object*>(p);
  });
  return ks::Blendshapes::borrow(std::move(V), std::move(F), std::move(names), D.data(), std::move(owner), label);
}

ks::Blendshapes as_blendshapes(const py::object& o) {
  if (py::isinstance<py::str>(o)) {
    const std::string path = o.cast<std::string>();
    py::gil_scoped_release release;
    return ks::Blendshapes::load(path);
  }
  return o.cast<ks::Blendshapes>();
}

// A Result's shapes, or as_blendshapes.
ks::Blendshapes result_shapes(const py::object& o) {
  if (py::isinstance<ks::Result>(o)) return o.cast<const ks::Result&>().shapes;
  return as_blendshapes(o);
}

// A Python progress callback and Ctrl-C, called from the library's writer
// thread: a Python exception (KeyboardInterrupt, or the callback's own) stops
// the call and is raised again when it returns.
class PythonProgress {
 public:
  explicit PythonProgress(py::object callback) : callback_(std::move(callback)) {}
  ~PythonProgress() {
    py::gil_scoped_acquire gil;
    callback_ = py::object();
    error_.reset();
  }
  void install(ks::TransferOptions& options) {
    options.progress = [this](const ks::Progress& p) {
      py::gil_scoped_acquire gil;
      try {
        if (PyErr_CheckSignals() != 0) throw py::error_already_set();
        if (!callback_.is_none()) callback_(p.done, p.total);
      } catch (py::error_already_set& e) {
        error_.emplace(std::move(e));
        throw ks::Cancelled();
      }
    };
  }
  // After the call, with the GIL held: the Python error that stopped it.
  void raise_if_stopped() {
    if (error_) {
      py::error_already_set e = std::move(*error_);
      error_.reset();
      throw e;
    }
  }

 private:
  py::object callback_;
  std::optional<py::error_already_set> error_;
};

template <class Fn>
auto run_released(PythonProgress& progress, Fn&& fn) {
  std::optional<decltype(fn())> result;
  try {
    py::gil_scoped_release release;
    result.emplace(fn());
  } catch (const ks::Cancelled&) {
    progress.raise_if_stopped();
    throw;
  }
  return std::move(*result);
}

ks::TransferOptions transfer_options(const std::string& markers, const std::string& correspondence, double keep_rest,
                                     const std::string& pairs, std::vector<std::string> only,
                                     const std::string& backend, const std::string& device, int batch, int threads) {
  ks::TransferOptions o;
  o.markers = markers;
  o.correspondence = correspondence;
  o.keep_rest = keep_rest;
  o.pairs = pairs;
  o.only = std::move(only);
  o.backend = backend;
  o.device = device;
  o.batch = batch;
  o.threads = threads;
  return o;
}

ks::RetargetOptions retarget_options(const ks::TransferOptions& base, std::vector<std::string> examples,
                                     const std::string& correction, const std::string& regions, int region_count,
                                     double soft_border, double pose_space, const std::string& mirror,
                                     const std::string& weights) {
  ks::RetargetOptions o;
  static_cast<ks::TransferOptions&>(o) = base;
  o.examples = std::move(examples);
  o.correction = correction;
  o.regions = regions;
  o.region_count = region_count;
  o.soft_border = soft_border;
  o.pose_space = pose_space;
  o.mirror = mirror;
  o.weights = weights;
  return o;
}

py::dict outcome_dict(const ks::ShapeOutcome& o) {
  py::dict d;
  d["name"] = o.name;
  d["source_name"] = o.source_name;
  d["ok"] = o.ok;
  d["error"] = o.error;
  d["training"] = o.training;
  d["mirrored_from"] = o.mirrored_from;
  d["overshoot"] = o.overshoot;
  return d;
}

const char* const kTransferDoc = R"(Plain deformation transfer of every (or `only`) source expression onto the
target's neutral. `source` and `target` are Blendshapes or file paths. The
options are `keysmith transfer`'s, with the same defaults and checks
(`keysmith transfer --help`): markers (and a correspondence cache file) for
characters of different topology, a pairs file naming which source expression
is which target shape. `progress(done, total)` is called after each batch.)";

const char* const kRetargetDoc = R"(The full method: the target's own shapes paired with source expressions are
the artist's examples, and every other source expression gets that
character's correction. The options are `keysmith retarget`'s (transfer's
and examples, correction, regions, region_count, soft_border, pose_space,
mirror, weights), with the same defaults and checks. The same as RetargetModel(source, target, ...).apply(source).)";

}  // namespace

PYBIND11_MODULE(keysmith, m) {
  m.doc() =
      "keysmith: a target character's facial blendshapes from a source's, in that character's style.\n\n"
      "  src = keysmith.load('source.glb'); tgt = keysmith.load('target.glb')\n"
      "  res = keysmith.retarget(src, tgt, markers='m.txt', pairs='p.tsv'); res.save('out.glb')\n\n"
      "Errors raise keysmith.InputError (a bad input file: the message names the file and the cause),\n"
      "UsageError (an option out of range), NumericalError, DeviceError, all keysmith.Error, each with\n"
      "the command line's exit_code.";
  m.attr("__version__") = ks::version();

  // Exceptions: keysmith.Error (RuntimeError) and one subclass per kind.
  static py::exception<ks::Error> error(m, "Error", PyExc_RuntimeError);
  static py::exception<ks::UsageError> usage_error(m, "UsageError", error.ptr());
  static py::exception<ks::InputError> input_error(m, "InputError", error.ptr());
  static py::exception<ks::NumericalError> numerical_error(m, "NumericalError", error.ptr());
  static py::exception<ks::DeviceError> device_error(m, "DeviceError", error.ptr());
  static py::exception<ks::Cancelled> cancelled(m, "Cancelled", error.ptr());
  py::register_exception_translator([](std::exception_ptr p) {
    if (!p) return;
    // The instance carries the command line's exit code for its kind.
    auto raise = [](PyObject* type, const ks::Error& e) {
      py::object instance = py::reinterpret_borrow<py::object>(type)(e.what());
      instance.attr("exit_code") = e.exit_code();
      PyErr_SetObject(type, instance.ptr());
    };
    try {
      std::rethrow_exception(p);
    } catch (const ks::UsageError& e) {
      raise(usage_error.ptr(), e);
    } catch (const ks::InputError& e) {
      raise(input_error.ptr(), e);
    } catch (const ks::NumericalError& e) {
      raise(numerical_error.ptr(), e);
    } catch (const ks::DeviceError& e) {
      raise(device_error.ptr(), e);
    } catch (const ks::Cancelled& e) {
      raise(cancelled.ptr(), e);
    } catch (const ks::Error& e) {
      raise(error.ptr(), e);
    }
  });

  py::class_<ks::Blendshapes>(m, "Blendshapes",
                              "A neutral mesh and named expressions: vertices (n, 3), triangles (m, 3),\n"
                              "names (k), deltas (k, n, 3), each a read-only view of the set's memory.")
      .def(py::init(&make_blendshapes), py::arg("vertices"), py::arg("triangles"),
           py::arg("names") = std::vector<std::string>{}, py::arg("deltas") = py::none(), py::arg("label") = "<memory>",
           "Checked as a file's contents are (InputError naming `label` otherwise). A float64 C-contiguous\n"
           "`deltas` is read in place, not copied.")
      .def_property_readonly(
          "vertices",
          [](py::object self) {
            const auto& b = self.cast<const ks::Blendshapes&>();
            return view(b.vertices().data(), {b.vertex_count(), 3}, self);
          },
          "(n, 3) float64 neutral positions")
      .def_property_readonly(
          "triangles",
          [](py::object self) {
            const auto& b = self.cast<const ks::Blendshapes&>();
            return view(b.triangles().data(), {b.triangle_count(), 3}, self);
          },
          "(m, 3) int32 vertex indices")
      .def_property_readonly("names", &ks::Blendshapes::names, "one name per expression")
      .def_property_readonly(
          "deltas",
          [](py::object self) {
            const auto& b = self.cast<const ks::Blendshapes&>();
            return view(b.deltas().data(), {b.shape_count(), b.vertex_count(), 3}, self);
          },
          "(k, n, 3) float64 displacement of each expression from the neutral")
      .def_property_readonly("label", &ks::Blendshapes::label, "the file it was loaded from, or the label given")
      .def(
          "shape", [](const ks::Blendshapes& b, int k) { return b.shape(k); }, py::arg("k"),
          "absolute positions (n, 3) of expression k")
      .def("find", &ks::Blendshapes::find, py::arg("name"), "index of the expression called `name`, or -1")
      .def("__len__", &ks::Blendshapes::shape_count)
      .def(
          "save",
          [](const ks::Blendshapes& b, const std::string& path, bool normals) {
            py::gil_scoped_release release;
            b.save(path, normals);
          },
          py::arg("path"), py::arg("normals") = true,
          "Writes a .glb (smooth normals and morph normals, in place where it came from a glTF file),\n"
          "or an OBJ folder for a path without an extension; atomically.")
      .def("__repr__", [](const ks::Blendshapes& b) {
        return "<keysmith.Blendshapes '" + b.label() + "': " + std::to_string(b.vertex_count()) + " vertices, " +
               std::to_string(b.triangle_count()) + " triangles, " + std::to_string(b.shape_count()) + " shapes>";
      });

  m.def(
      "load",
      [](const std::string& path, const std::string& mesh) {
        py::gil_scoped_release release;
        return ks::Blendshapes::load(path, mesh);
      },
      py::arg("path"), py::arg("mesh") = "",
      "Reads a .glb / .gltf file (its mesh `mesh` when it has several) or an OBJ folder, as the command line\n"
      "does. InputError naming the file and the cause when it cannot.");

  py::class_<ks::Result>(m, "Result", "What transfer, retarget and RetargetModel.apply return.")
      .def_readonly("shapes", &ks::Result::shapes, "Blendshapes: the target neutral and one shape per success")
      .def_property_readonly("names", [](const ks::Result& r) { return r.shapes.names(); })
      .def_property_readonly("deltas", [](py::object self) { return py::object(self.attr("shapes").attr("deltas")); })
      .def_property_readonly("vertices",
                             [](py::object self) { return py::object(self.attr("shapes").attr("vertices")); })
      .def_property_readonly("triangles",
                             [](py::object self) { return py::object(self.attr("shapes").attr("triangles")); })
      .def_property_readonly(
          "outcomes",
          [](const ks::Result& r) {
            py::list l;
            for (const ks::ShapeOutcome& o : r.outcomes) l.append(outcome_dict(o));
            return l;
          },
          "one dict per selected source expression: name, source_name, ok, error, training, mirrored_from, "
          "overshoot")
      .def_property_readonly(
          "failed",
          [](const ks::Result& r) {
            py::dict d;
            for (const ks::ShapeOutcome& o : r.outcomes)
              if (!o.ok) d[py::str(o.source_name)] = o.error;
            return d;
          },
          "{source name: why} for each shape that failed")
      .def_readonly("notes", &ks::Result::notes)
      .def_readonly("warnings", &ks::Result::warnings)
      .def_readonly("backend", &ks::Result::backend)
      .def_property_readonly(
          "report", [](const ks::Result& r) { return py::module_::import("json").attr("loads")(r.report_json); },
          "the job report as `--report` writes it (a dict with format_version)")
      .def(
          "save",
          [](const ks::Result& r, const std::string& path, bool normals) {
            py::gil_scoped_release release;
            r.shapes.save(path, normals);
          },
          py::arg("path"), py::arg("normals") = true, "Blendshapes.save of the result's shapes");

  py::class_<ks::CorrespondenceModel>(m, "Correspondence",
                                      "Where each target triangle's source triangles lie, for characters of "
                                      "different topology (docs/correspondence.md).")
      .def_static(
          "solve",
          [](const py::object& source, const py::object& target, const std::string& markers, double keep_rest,
             const std::string& cache) {
            const ks::Blendshapes s = as_blendshapes(source), t = as_blendshapes(target);
            py::gil_scoped_release release;
            return ks::CorrespondenceModel::solve(s, t, markers, keep_rest, cache);
          },
          py::arg("source"), py::arg("target"), py::arg("markers"), py::arg("keep_rest") = 0.01, py::arg("cache") = "",
          "Solves from marker pairs, or loads `cache` when it was made for this pair, markers and settings\n"
          "(and saves it there otherwise).")
      .def_property_readonly("notes", &ks::CorrespondenceModel::notes)
      .def_property_readonly("loaded", &ks::CorrespondenceModel::loaded)
      .def("save", &ks::CorrespondenceModel::save, py::arg("path"));

  const ks::RetargetOptions d;  // the documented defaults
#define KEYSMITH_TRANSFER_ARGS                                                                             \
  py::kw_only(), py::arg("markers") = d.markers, py::arg("correspondence") = d.correspondence,             \
                 py::arg("keep_rest") = d.keep_rest, py::arg("pairs") = d.pairs, py::arg("only") = d.only, \
                 py::arg("backend") = d.backend, py::arg("device") = d.device, py::arg("batch") = d.batch, \
                 py::arg("threads") = d.threads, py::arg("progress") = py::none()
#define KEYSMITH_RETARGET_ARGS                                                                            \
  py::arg("examples") = d.examples, py::arg("correction") = d.correction, py::arg("regions") = d.regions, \
  py::arg("region_count") = d.region_count, py::arg("soft_border") = d.soft_border,                       \
  py::arg("pose_space") = d.pose_space, py::arg("mirror") = d.mirror, py::arg("weights") = d.weights

  m.def(
      "transfer",
      [](const py::object& source, const py::object& target, const std::string& markers,
         const std::string& correspondence, double keep_rest, const std::string& pairs, std::vector<std::string> only,
         const std::string& backend, const std::string& device, int batch, int threads, py::object progress) {
        const ks::Blendshapes s = as_blendshapes(source), t = as_blendshapes(target);
        ks::TransferOptions o = transfer_options(markers, correspondence, keep_rest, pairs, std::move(only), backend,
                                                 device, batch, threads);
        PythonProgress p(std::move(progress));
        p.install(o);
        return run_released(p, [&] { return ks::transfer(s, t, o); });
      },
      py::arg("source"), py::arg("target"), KEYSMITH_TRANSFER_ARGS, kTransferDoc);

  m.def(
      "retarget",
      [](const py::object& source, const py::object& target, const std::string& markers,
         const std::string& correspondence, double keep_rest, const std::string& pairs, std::vector<std::string> only,
         const std::string& backend, const std::string& device, int batch, int threads, py::object progress,
         std::vector<std::string> examples, const std::string& correction, const std::string& regions, int region_count,
         double soft_border, double pose_space, const std::string& mirror, const std::string& weights) {
        const ks::Blendshapes s = as_blendshapes(source), t = as_blendshapes(target);
        ks::RetargetOptions o = retarget_options(transfer_options(markers, correspondence, keep_rest, pairs,
                                                                  std::move(only), backend, device, batch, threads),
                                                 std::move(examples), correction, regions, region_count, soft_border,
                                                 pose_space, mirror, weights);
        PythonProgress p(std::move(progress));
        p.install(o);
        return run_released(p, [&] { return ks::retarget(s, t, o); });
      },
      py::arg("source"), py::arg("target"), KEYSMITH_TRANSFER_ARGS, KEYSMITH_RETARGET_ARGS, kRetargetDoc);

  py::class_<ks::RetargetModel>(m, "RetargetModel",
                                "What a retarget learns from the target's examples, built once and applied to any\n"
                                "number of batches of source expressions on the same source neutral.")
      .def(py::init([](const py::object& source, const py::object& target, const std::string& markers,
                       const std::string& correspondence, double keep_rest, const std::string& pairs,
                       std::vector<std::string> only, const std::string& backend, const std::string& device, int batch,
                       int threads, py::object progress, std::vector<std::string> examples,
                       const std::string& correction, const std::string& regions, int region_count, double soft_border,
                       double pose_space, const std::string& mirror, const std::string& weights) {
             (void)progress;
             const ks::Blendshapes s = as_blendshapes(source), t = as_blendshapes(target);
             const ks::RetargetOptions o = retarget_options(
                 transfer_options(markers, correspondence, keep_rest, pairs, std::move(only), backend, device, batch,
                                  threads),
                 std::move(examples), correction, regions, region_count, soft_border, pose_space, mirror, weights);
             py::gil_scoped_release release;
             return std::make_unique<ks::RetargetModel>(s, t, o);
           }),
           py::arg("source"), py::arg("target"), KEYSMITH_TRANSFER_ARGS, KEYSMITH_RETARGET_ARGS,
           "Learns from `target`'s examples and `source`'s expressions of the same names; the options are\n"
           "retarget's.")
      .def(
          "apply",
          [](const ks::RetargetModel& model, const py::object& shapes, std::vector<std::string> only, int batch,
             int threads, py::object progress) {
            const ks::Blendshapes s = as_blendshapes(shapes);
            ks::TransferOptions o;
            o.only = std::move(only);
            o.batch = batch;
            o.threads = threads;
            PythonProgress p(std::move(progress));
            p.install(o);
            return run_released(p, [&] { return model.apply(s, o); });
          },
          py::arg("shapes"), py::kw_only(), py::arg("only") = d.only, py::arg("batch") = d.batch,
          py::arg("threads") = d.threads, py::arg("progress") = py::none(),
          "Retargets `shapes` (expressions on the source's neutral). A shape named as an example's source\n"
          "expression comes back as the artist's example.")
      .def_property_readonly("example_names", &ks::RetargetModel::example_names)
      .def_property_readonly("notes", &ks::RetargetModel::notes);
#undef KEYSMITH_TRANSFER_ARGS
#undef KEYSMITH_RETARGET_ARGS

  m.def(
      "evaluate",
      [](const py::object& result, const py::object& reference, const std::string& pairs,
         std::vector<std::string> exclude, const py::object& training, const py::object& baseline) {
        const ks::Blendshapes r = result_shapes(result);
        const ks::Blendshapes ref = as_blendshapes(reference);
        std::optional<ks::Blendshapes> t, b;
        if (!training.is_none()) t = as_blendshapes(training);
        if (!baseline.is_none()) b = result_shapes(baseline);
        ks::EvaluationOptions o;
        o.pairs = pairs;
        o.exclude = std::move(exclude);
        o.training = t ? &*t : nullptr;
        o.baseline = b ? &*b : nullptr;
        std::string json;
        {
          py::gil_scoped_release release;
          json = ks::evaluate(r, ref, o);
        }
        return py::module_::import("json").attr("loads")(json);
      },
      py::arg("result"), py::arg("reference"), py::kw_only(), py::arg("pairs") = "",
      py::arg("exclude") = std::vector<std::string>{}, py::arg("training") = py::none(),
      py::arg("baseline") = py::none(),
      "The error of `result`'s shapes against the artist's `reference` shapes (docs/evaluate.md), as the\n"
      "dict `keysmith evaluate --report` writes; `training`'s shapes are left out of the score.");
}
