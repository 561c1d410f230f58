// Shared by the binding files of musel._core: how automata, arrays and JSON cross into Python.
// The bindings only convert and forward; every computation is a library call.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel::python {

namespace py = pybind11;

/// Automata are held by shared_ptr: numpy views of their arrays keep the Python object (and so
/// the automaton) alive, and results that live inside a larger C++ result (an identification's
/// plant) are aliasing pointers into it.
using automaton_ptr = std::shared_ptr<automaton>;

inline automaton_ptr share(automaton&& g) {
  return std::make_shared<automaton>(std::move(g));
}

/// musel.Policy: state feedback on a plant, with the plant it belongs to.
struct policy_py {
  automaton_ptr plant;
  state_feedback f;
};

/// A copy of `g` with these costs (parallel to its transitions), checked by validate_costs.
automaton_ptr with_cost_vector(const automaton& g,
                               const py::array_t<double, py::array::c_style>& costs);

/// A read-only numpy view of `size` values at `data` with byte stride `stride`, kept alive by
/// `owner` (the array's base).
template <class T>
py::array_t<T> view(const T* data, std::size_t size, py::handle owner,
                    std::size_t stride = sizeof(T)) {
  if (size == 0) return py::array_t<T>(0);
  py::array_t<T> a({size}, {stride}, data, owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

/// A numpy array that takes over `v`'s buffer (no copy): the vector moves into a capsule, the
/// array's base, freed with the array.
template <class T>
py::array_t<T> adopt(std::vector<T>&& v) {
  auto* owned = new std::vector<T>(std::move(v));
  py::capsule base(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  if (owned->empty()) return py::array_t<T>(0);
  return py::array_t<T>({owned->size()}, {sizeof(T)}, owned->data(), base);
}

/// A bool numpy array from std::vector<bool> (which has no buffer to share).
py::array_t<bool> bools(const std::vector<bool>& v);

/// JSON values as Python objects (dict, list, str, int, float, bool, None).
py::object to_python(const nlohmann::json& j);
py::object to_python(const nlohmann::ordered_json& j);

/// Installs a signal check into long library calls that have a callback: the callback takes the
/// GIL, runs PyErr_CheckSignals and, when a handler raised (Ctrl-C: KeyboardInterrupt), throws
/// py::error_already_set through the library, which the binding re-raises in Python. Only on
/// the thread that made the call (Python handles signals there alone).
class signal_check {
 public:
  signal_check();
  /// Throws py::error_already_set when a signal handler raised. Call without the GIL.
  void operator()() const;

 private:
  std::thread::id caller_;
};

void init_automaton(py::module_& m);
void init_policy(py::module_& m);
void init_algorithms(py::module_& m);
void init_dcm(py::module_& m);
void init_robot(py::module_& m);

}  // namespace musel::python
