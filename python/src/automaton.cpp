// musel.Automaton and the file formats: building an automaton from arrays in one call, numpy
// views of its CSR arrays, reading and writing every model format, costs CSV and policy JSON.
#include <fmt/format.h>

#include <cstddef>
#include <cstring>
#include <filesystem>
#include <optional>

#include "common.hpp"
#include "musel/automaton/event_table.hpp"
#include "musel/compose/reachability.hpp"
#include "musel/io/dot.hpp"
#include "musel/io/gen.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/measure/measure.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel::python {

namespace {

using u32_array = py::array_t<std::uint32_t, py::array::c_style>;
using f64_array = py::array_t<double, py::array::c_style>;
using bool_array = py::array_t<bool, py::array::c_style>;

// The automaton of arrays that musel/__init__.py has already checked for dtype, shape and
// range: one call, one loop, without the GIL.
automaton_ptr build(std::string name, std::optional<std::vector<std::string>> state_names,
                    std::size_t states, const std::vector<std::string>& event_names,
                    const bool_array& controllable, const bool_array& alphabet,
                    const u32_array& source, const u32_array& event, const u32_array& target,
                    const std::optional<f64_array>& costs, const f64_array& chi,
                    const std::optional<bool_array>& marked, std::int64_t initial) {
  auto table = std::make_shared<event_table>();
  for (std::size_t e = 0; e < event_names.size(); ++e) {
    table->add(event_names[e], controllable.at(e));
    if (table->size() != e + 1)
      throw model_error(fmt::format("event '{}' is listed twice", event_names[e]));
  }
  const std::size_t m = source.size();
  const std::uint32_t* src = source.data();
  const std::uint32_t* ev = event.data();
  const std::uint32_t* tgt = target.data();
  const double* cost = costs ? costs->data() : nullptr;
  const double* x = chi.data();
  const bool* mark = marked ? marked->data() : nullptr;
  const bool* in_alphabet = alphabet.data();
  py::gil_scoped_release nogil;
  automaton_builder b(table, std::move(name));
  b.reserve(states, m);
  for (std::size_t s = 0; s < states; ++s)
    b.add_state(state_names ? std::move((*state_names)[s]) : std::string{}, x[s]);
  if (mark)
    for (std::size_t s = 0; s < states; ++s) b.set_marked(static_cast<state_id>(s), mark[s]);
  for (std::size_t e = 0; e < event_names.size(); ++e)
    if (in_alphabet[e]) b.add_to_alphabet(static_cast<event_id>(e));
  for (std::size_t k = 0; k < m; ++k)
    b.add_transition(src[k], ev[k], tgt[k],
                     cost ? std::optional<double>(cost[k]) : std::optional<double>());
  if (initial >= 0) b.set_initial(static_cast<state_id>(initial));
  automaton g = std::move(b).build();
  if (cost) validate_costs(g);
  return share(std::move(g));
}

// Names of a model's states and events for numpy ("<U" strings).
py::array names_array(const std::vector<std::string>& names) {
  return py::module_::import("numpy").attr("array")(py::cast(names), "U");
}

// The transitions as an (m, 3) array [source, event, target] in CSR order.
py::array_t<std::uint32_t> transition_triples(const automaton& g) {
  std::vector<std::uint32_t> out(3 * g.num_transitions());
  {
    py::gil_scoped_release nogil;
    const auto offsets = g.offsets();
    const auto t = g.transitions();
    for (std::size_t s = 0; s < g.num_states(); ++s)
      for (std::uint64_t k = offsets[s]; k < offsets[s + 1]; ++k) {
        out[3 * k] = static_cast<std::uint32_t>(s);
        out[3 * k + 1] = t[k].event;
        out[3 * k + 2] = t[k].target;
      }
  }
  const std::size_t m = g.num_transitions();
  py::array_t<std::uint32_t> a = adopt(std::move(out));
  return a.reshape({static_cast<py::ssize_t>(m), py::ssize_t{3}});
}

state_id state_arg(const automaton& g, const py::object& s) {
  if (py::isinstance<py::str>(s)) {
    const std::string name = s.cast<std::string>();
    auto found = g.find_state(name);
    if (!found)
      throw model_error(fmt::format("no state '{}' in '{}'{}", name, g.name(),
                                    did_you_mean(name, g.state_names())));
    return *found;
  }
  const auto i = s.cast<std::int64_t>();
  if (i < 0 || static_cast<std::size_t>(i) >= g.num_states())
    throw model_error(fmt::format("state {} out of range ({} states)", i, g.num_states()));
  return static_cast<state_id>(i);
}

event_id event_arg(const automaton& g, const py::object& e) {
  if (py::isinstance<py::str>(e)) {
    const std::string name = e.cast<std::string>();
    auto found = g.events().find(name);
    if (!found)
      throw model_error(
          fmt::format("unknown event '{}'{}", name, did_you_mean(name, g.events().names())));
    return *found;
  }
  const auto i = e.cast<std::int64_t>();
  if (i < 0 || static_cast<std::size_t>(i) >= g.events().size())
    throw model_error(fmt::format("event {} out of range ({} events)", i, g.events().size()));
  return static_cast<event_id>(i);
}

automaton_ptr read_plant(const std::filesystem::path& file,
                         const std::optional<std::filesystem::path>& costs) {
  py::gil_scoped_release nogil;
  automaton plant = build_plant(read_model(file));
  if (costs) apply_costs(plant, read_costs_csv(*costs));
  if (plant.has_costs()) {
    try {
      validate_costs(plant);
    } catch (const model_error& e) {
      throw model_error(fmt::format("{}: {}", (costs ? *costs : file).string(), e.what()));
    }
  }
  return share(std::move(plant));
}

}  // namespace

automaton_ptr with_cost_vector(const automaton& g, const f64_array& costs) {
  if (static_cast<std::size_t>(costs.size()) != g.num_transitions())
    throw model_error(
        fmt::format("{} costs given for {} transitions", costs.size(), g.num_transitions()));
  std::vector<double> c(costs.data(), costs.data() + costs.size());
  py::gil_scoped_release nogil;
  automaton out = g;
  out.set_costs(std::move(c));
  validate_costs(out);
  return share(std::move(out));
}

void init_automaton(py::module_& m) {
  py::class_<automaton, automaton_ptr> a(m, "Automaton", R"doc(
A deterministic automaton G = (Q, Σ, δ, q0, Qm) with χ ∈ [−1, 1] per state and, optionally, an
event cost π̃ per transition. Transitions are stored in CSR order (by source state, then event
id); ``transitions``, ``costs``, ``targets`` and ``transition_events`` are parallel arrays in
that order. An Automaton is immutable: ``with_costs``/``with_chi`` return new ones, and the
numpy arrays it hands out are read-only views that keep it alive.

    Automaton(states, events, transitions, *, chi=None, costs=None, marked=None,
              initial=0, controllable=None, name="")
)doc");
  a.def(py::init([](automaton_ptr g) { return g; }), py::arg("automaton"))
      .def_static("_build", &build)
      .def_property(
          "name", [](const automaton& g) { return g.name(); },
          [](automaton& g, std::string n) { g.set_name(std::move(n)); }, "The automaton's name.")
      .def_property_readonly("num_states", &automaton::num_states)
      .def_property_readonly("num_transitions", &automaton::num_transitions)
      .def_property_readonly("num_events", [](const automaton& g) { return g.events().size(); })
      .def_property_readonly(
          "initial",
          [](const automaton& g) -> py::object {
            if (g.initial() == no_state) return py::none();
            return py::int_(g.initial());
          },
          "The initial state's index, or None for an automaton without one (an empty one).")
      .def_property_readonly("has_costs", &automaton::has_costs,
                             "True when every transition carries an event cost.")
      .def_property_readonly("has_state_names", &automaton::has_state_names)
      .def_property_readonly(
          "states", [](const automaton& g) { return names_array(g.state_names()); },
          "State names by index (the index as text for unnamed states), a numpy str array.")
      .def_property_readonly(
          "events", [](const automaton& g) { return names_array(g.events().names()); },
          "Event names by id, a numpy str array (the whole event table).")
      .def_property_readonly(
          "controllable",
          [](const automaton& g) {
            py::array_t<bool> out(g.events().size());
            for (event_id e = 0; e < g.events().size(); ++e)
              out.mutable_data()[e] = g.events().controllable(e);
            return out;
          },
          "Controllable flag of every event, by id.")
      .def_property_readonly(
          "alphabet",
          [](const automaton& g) {
            py::array_t<bool> out(g.events().size());
            for (event_id e = 0; e < g.events().size(); ++e)
              out.mutable_data()[e] = g.in_alphabet(e);
            return out;
          },
          "Flag of every event of the table: whether the automaton synchronises on it.")
      .def_property_readonly("transitions", &transition_triples,
                             "(m, 3) uint32 array [source, event, target] in CSR order (a copy: "
                             "the source is implicit in the CSR storage).")
      .def_property_readonly(
          "offsets",
          [](py::object self) {
            const auto& g = self.cast<const automaton&>();
            return view(g.offsets().data(), g.offsets().size(), self);
          },
          "CSR offsets (uint64, num_states + 1): state s's transitions are "
          "[offsets[s], offsets[s+1]). A view, no copy.")
      .def_property_readonly(
          "targets",
          [](py::object self) {
            const auto& g = self.cast<const automaton&>();
            const transition* t = g.transitions().data();
            return view(&t->target, g.num_transitions(), self, sizeof(transition));
          },
          "Target state of every transition (uint32, CSR order). A strided view, no copy.")
      .def_property_readonly(
          "transition_events",
          [](py::object self) {
            const auto& g = self.cast<const automaton&>();
            const transition* t = g.transitions().data();
            return view(&t->event, g.num_transitions(), self, sizeof(transition));
          },
          "Event id of every transition (uint32, CSR order). A strided view, no copy.")
      .def_property_readonly(
          "chi",
          [](py::object self) {
            const auto& g = self.cast<const automaton&>();
            return view(g.chi().data(), g.num_states(), self);
          },
          "χ of every state (float64). A view, no copy.")
      .def_property_readonly(
          "costs",
          [](py::object self) -> py::object {
            const auto& g = self.cast<const automaton&>();
            if (!g.has_costs()) return py::none();
            return view(g.costs().data(), g.num_transitions(), self);
          },
          "Event cost π̃ of every transition (float64, CSR order), or None. A view, no copy.")
      .def_property_readonly(
          "marked",
          [](const automaton& g) {
            py::array_t<bool> out(g.num_states());
            for (state_id s = 0; s < g.num_states(); ++s) out.mutable_data()[s] = g.marked(s);
            return out;
          },
          "Marked flag of every state (a copy).")
      .def("state_name",
           [](const automaton& g, state_id s) {
             if (s >= g.num_states())
               throw model_error(
                   fmt::format("state {} out of range ({} states)", s, g.num_states()));
             return g.state_name(s);
           })
      .def(
          "state_index", [](const automaton& g, const py::object& s) { return state_arg(g, s); },
          "The index of a state given by name (or index); ModelError when there is none.")
      .def(
          "event_index", [](const automaton& g, const py::object& e) { return event_arg(g, e); },
          "The id of an event given by name (or id); ModelError when there is none.")
      .def(
          "next",
          [](const automaton& g, const py::object& s, const py::object& e) -> py::object {
            const state_id t = g.next(state_arg(g, s), event_arg(g, e));
            if (t == no_state) return py::none();
            return py::int_(t);
          },
          "δ(s, e): the target state's index, or None when undefined.")
      .def(
          "with_costs",
          [](const automaton& g, const f64_array& costs) { return with_cost_vector(g, costs); },
          "A copy with these costs (parallel to transitions, CSR order), checked like measure's.")
      .def(
          "with_costs_csv",
          [](const automaton& g, const std::filesystem::path& file) {
            py::gil_scoped_release nogil;
            automaton out = g;
            apply_costs(out, read_costs_csv(file));
            validate_costs(out);
            return share(std::move(out));
          },
          "A copy with the costs of a `state,event,cost` CSV file (every other transition 0).")
      .def(
          "with_chi",
          [](const automaton& g, const f64_array& chi) {
            if (static_cast<std::size_t>(chi.size()) != g.num_states())
              throw model_error(
                  fmt::format("{} chi values given for {} states", chi.size(), g.num_states()));
            automaton out = g;
            for (state_id s = 0; s < g.num_states(); ++s) out.set_chi(s, chi.data()[s]);
            return share(std::move(out));
          },
          "A copy with these χ (each in [−1, 1]; the marking is unchanged).")
      .def(
          "copy", [](const automaton& g) { return share(automaton(g)); }, "A deep copy.")
      .def(
          "write",
          [](const automaton& g, const std::filesystem::path& file) {
            py::gil_scoped_release nogil;
            write_automaton(g, file);
          },
          "Writes the automaton atomically, format by extension: .yaml/.yml, .json, .gen, "
          ".dot.")
      .def(
          "write_costs",
          [](const automaton& g, const std::filesystem::path& file) {
            write_file_atomically(file, to_costs_csv(g));
          },
          "Writes the costs as `state,event,cost` CSV (ModelError without costs).")
      .def("to_yaml", &to_yaml, "A one-component musel model as YAML text.")
      .def("to_json", &to_json_model, "A one-component musel model as JSON text.")
      .def("to_gen", &to_gen, "libFAUDES .gen text (no χ, no costs: that format has none).")
      .def(
          "to_dot", [](const automaton& g) { return to_dot(g); }, "Graphviz DOT text.")
      .def("costs_csv", &to_costs_csv, "The costs as `state,event,cost` CSV text.")
      .def("__len__", &automaton::num_states)
      .def("__repr__", [](const automaton& g) {
        return fmt::format("<Automaton '{}' {} states, {} transitions, {} events>", g.name(),
                           g.num_states(), g.num_transitions(), g.events().size());
      });

  m.def("read", &read_plant, py::arg("path"), py::arg("costs") = py::none(),
        R"doc(The plant of a model file, format by extension (.yaml/.yml/.json, .gen): the single
component or the composition of all, with χ overrides and the model's costs applied, then the
costs of the CSV file `costs` on top. Raises ParseError (located) or ModelError.)doc");
  m.def(
      "read_components",
      [](const std::filesystem::path& file) {
        model md;
        {
          py::gil_scoped_release nogil;
          md = read_model(file);
        }
        std::vector<automaton_ptr> out;
        for (auto& c : md.components) out.push_back(share(std::move(c)));
        return out;
      },
      py::arg("path"), "The components of a model file, uncomposed (sharing one event table).");
  m.def(
      "parse",
      [](const std::string& text, const std::string& source) {
        py::gil_scoped_release nogil;
        return share(build_plant(parse_model_yaml(text, source)));
      },
      py::arg("text"), py::arg("source") = "<string>",
      "The plant of musel YAML/JSON model text; `source` names it in diagnostics.");
  m.def(
      "parse_gen",
      [](const std::string& text, const std::string& source) {
        return share(parse_gen(text, source));
      },
      py::arg("text"), py::arg("source") = "<string>", "An automaton from libFAUDES .gen text.");

  init_policy(m);
}

}  // namespace musel::python
