// musel._core: the extension module. Exceptions of the library become the Python exceptions of
// musel/_errors.py: model_error -> musel.ModelError (a ValueError), parse_error ->
// musel.ParseError (a ValueError with file, line, column and every diagnostic), dcm_unavailable ->
// musel.dcm.DCMUnavailable (a ConnectionError), journal_error -> OSError.
#include <Python.h>

#include "common.hpp"
#include "musel/dcm/link.hpp"
#include "musel/error.hpp"

namespace musel::python {

py::array_t<bool> bools(const std::vector<bool>& v) {
  py::array_t<bool> a(v.size());
  bool* out = a.mutable_data();
  for (std::size_t i = 0; i < v.size(); ++i) out[i] = v[i];
  return a;
}

py::object to_python(const nlohmann::json& j) {
  static py::handle loads = py::object(py::module_::import("json").attr("loads")).release();
  return loads(j.dump());
}

py::object to_python(const nlohmann::ordered_json& j) {
  static py::handle loads = py::object(py::module_::import("json").attr("loads")).release();
  return loads(j.dump());
}

signal_check::signal_check() : caller_(std::this_thread::get_id()) {}

void signal_check::operator()() const {
  if (std::this_thread::get_id() != caller_) return;
  py::gil_scoped_acquire gil;
  if (PyErr_CheckSignals() != 0) throw py::error_already_set();
}

namespace {

// The exception classes of musel/_errors.py, looked up once (the module lives as long as the
// interpreter, so they are never released).
PyObject* error_class(const char* name) {
  py::object errors = py::module_::import("musel._errors");
  return py::object(errors.attr(name)).release().ptr();
}

void raise_parse_error(const parse_error& e) {
  static PyObject* cls = error_class("ParseError");
  py::list diagnostics;
  for (const diagnostic& d : e.diagnostics())
    diagnostics.append(py::make_tuple(d.file, d.line, d.column, d.message));
  const diagnostic first = e.diagnostics().empty() ? diagnostic{} : e.diagnostics().front();
  py::object error = py::reinterpret_borrow<py::object>(cls)(
      e.what(), py::arg("file") = first.file, py::arg("line") = first.line,
      py::arg("column") = first.column, py::arg("diagnostics") = diagnostics);
  PyErr_SetObject(cls, error.ptr());
}

}  // namespace

}  // namespace musel::python

PYBIND11_MODULE(_core, m) {
  using namespace musel::python;
  m.doc() =
      "musel's C++ library: automata, composition, supcon, the language measure, synthesis, "
      "identification, file formats and the DCM client (docs/python.md). Import musel, not this.";
  py::register_exception_translator([](std::exception_ptr p) {
    static PyObject* model = error_class("ModelError");
    static PyObject* unavailable = error_class("DCMUnavailable");
    try {
      if (p) std::rethrow_exception(p);
    } catch (const musel::parse_error& e) {
      raise_parse_error(e);
    } catch (const musel::model_error& e) {
      PyErr_SetString(model, e.what());
    } catch (const musel::dcm_unavailable& e) {
      PyErr_SetString(unavailable, e.what());
    } catch (const musel::journal_error& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    }
  });
  init_automaton(m);
  init_algorithms(m);
  init_dcm(m);
#ifdef MUSEL_WITH_ROBOT
  init_robot(m);
  m.attr("has_robot") = true;
#else
  m.attr("has_robot") = false;
#endif
}
