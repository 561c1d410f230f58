// The toolkit's computations for Python: policies, composition, reachability, supcon, the
// measure, synthesis, comparison, identification and the seeded generators. Each binding converts
// its arguments, releases the GIL, makes one library call and converts the result.
#include <fmt/format.h>

#include <filesystem>
#include <optional>
#include <variant>

#include "common.hpp"
#include "musel/compose/compose.hpp"
#include "musel/compose/reachability.hpp"
#include "musel/generate/generate.hpp"
#include "musel/identify/identify.hpp"
#include "musel/identify/traces.hpp"
#include "musel/io/identification.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/results_json.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/io/traces.hpp"
#include "musel/measure/measure.hpp"
#include "musel/supcon/supcon.hpp"
#include "musel/synth/supervisor.hpp"
#include "musel/synth/synthesize.hpp"

namespace musel::python {

namespace {

// ---- results ---------------------------------------------------------------------------------

struct measure_py {
  py::array_t<double> mu;
  solve_report report;
};

struct synthesis_py {
  automaton_ptr plant;
  synthesis_result r;
  automaton_ptr loop;  // the closed loop of r.policy under r.conv
};

struct identification_py {
  std::shared_ptr<identification> id;
};

struct restriction_py {
  automaton_ptr result;
  py::array_t<state_id> origin;
};

std::vector<std::string> as_names(const automaton& g, const std::vector<event_id>& ids) {
  std::vector<std::string> out;
  for (event_id e : ids) out.push_back(g.events().name(e));
  return out;
}

// ---- arguments -------------------------------------------------------------------------------

solver_method solver_arg(const std::string& name) {
  return name == "auto" ? solver_method::automatic : parse_solver_method(name);
}

// A supervisor argument: a Policy, an Automaton (run beside the plant), or a file.
supervisor supervisor_arg(const automaton& plant, const py::handle& s) {
  if (py::isinstance<policy_py>(s)) {
    const auto& p = s.cast<const policy_py&>();
    if (p.f.enabled.size() != plant.num_transitions())
      throw model_error("the policy is for another plant (" + std::to_string(p.f.enabled.size()) +
                        " transitions, this plant has " + std::to_string(plant.num_transitions()) +
                        ")");
    return p.f;
  }
  if (py::isinstance<automaton>(s)) return s.cast<const automaton&>();
  return read_supervisor(plant, s.cast<std::filesystem::path>());
}

std::vector<mission_trace> traces_arg(const py::handle& traces) {
  if (py::isinstance<py::str>(traces) ||
      py::isinstance(traces, py::module_::import("os").attr("PathLike")))
    return read_traces(traces.cast<std::filesystem::path>());
  std::vector<mission_trace> out;
  int line = 0;
  for (const py::handle& mission : traces) {
    ++line;
    mission_trace t;
    t.line = line;
    if (py::isinstance<py::str>(mission)) {
      // One line of a trace file: event names separated by blanks.
      auto parsed = parse_traces(mission.cast<std::string>(), "<traces>");
      for (auto& p : parsed)
        for (auto& e : p.events) t.events.push_back(std::move(e));
    } else {
      for (const py::handle& e : mission) {
        if (!py::isinstance<py::str>(e))
          throw py::type_error(
              fmt::format("traces: mission {} holds a {}, not an event name", line,
                          py::str(e.get_type().attr("__name__")).cast<std::string>()));
        t.events.push_back(e.cast<std::string>());
      }
    }
    out.push_back(std::move(t));
  }
  return out;
}

// A numpy view of a vector inside a result that `owner` (its Python object) keeps alive.
template <class T>
py::array_t<T> member_view(const std::vector<T>& v, py::handle owner) {
  return view(v.data(), v.size(), owner);
}

}  // namespace

void init_policy(py::module_& m) {
  py::class_<policy_py>(m, "Policy", R"doc(
State feedback on a plant: for every plant transition whether the supervisor enables it
(uncontrollable transitions always are). The policy JSON of `musel synthesize --json` is
``to_dict()``/``write()``; ``Policy(plant, {"state": ["event", ...]})`` builds one from names.
)doc")
      .def(py::init([](automaton_ptr plant, const py::object& enabled) {
             if (py::isinstance<py::dict>(enabled)) {
               std::vector<std::pair<std::string, std::vector<std::string>>> named;
               for (auto [k, v] : enabled.cast<py::dict>())
                 named.emplace_back(k.cast<std::string>(), v.cast<std::vector<std::string>>());
               state_feedback f = state_feedback_from_names(*plant, named);
               return policy_py{plant, std::move(f)};
             }
             auto flags = enabled.cast<py::array_t<bool, py::array::c_style>>();
             state_feedback f;
             f.enabled.assign(flags.data(), flags.data() + flags.size());
             validate(*plant, f);
             return policy_py{plant, std::move(f)};
           }),
           py::arg("plant"), py::arg("enabled"),
           "From {state name: [enabled controllable events]} (states not listed keep every event), "
           "or from a bool array parallel to plant.transitions.")
      .def_readonly("plant", &policy_py::plant)
      .def_property_readonly(
          "enabled", [](const policy_py& p) { return bools(p.f.enabled); },
          "Per plant transition (CSR order): enabled (a copy).")
      .def(
          "to_dict",
          [](const policy_py& p) { return to_python(state_feedback_to_json(*p.plant, p.f)); },
          "The policy JSON as a dict: {'enabled': {state: [events]}}.")
      .def(
          "to_json", [](const policy_py& p) { return state_feedback_json(*p.plant, p.f); },
          "The policy JSON text that musel.read_supervisor (and the CLI) read back.")
      .def(
          "write",
          [](const policy_py& p, const std::filesystem::path& file) {
            write_file_atomically(file, state_feedback_json(*p.plant, p.f));
          },
          "Writes the policy JSON atomically.")
      .def(
          "enabled_at",
          [](const policy_py& p, const py::object& s) {
            state_id q = 0;
            if (py::isinstance<py::str>(s)) {
              auto found = p.plant->find_state(s.cast<std::string>());
              if (!found) throw model_error("no state '" + s.cast<std::string>() + "'");
              q = *found;
            } else {
              const auto i = s.cast<std::int64_t>();
              if (i < 0 || static_cast<std::size_t>(i) >= p.plant->num_states())
                throw model_error(
                    fmt::format("state {} out of range ({} states)", i, p.plant->num_states()));
              q = static_cast<state_id>(i);
            }
            return as_names(*p.plant, enabled_controllable(*p.plant, p.f, q));
          },
          "The controllable events enabled at a state (by name or index).")
      .def(
          "closed_loop",
          [](const policy_py& p, const std::string& conv) {
            py::gil_scoped_release nogil;
            return share(apply(*p.plant, p.f, parse_convention(conv)).loop);
          },
          py::arg("convention") = "redistribute",
          "The closed loop S/G under the convention (the plant must have valid costs).")
      .def("__eq__",
           [](const policy_py& a, const policy_py& b) {
             return a.plant->num_transitions() == b.plant->num_transitions() && a.f == b.f;
           })
      .def("__repr__", [](const policy_py& p) {
        std::size_t disabled = 0;
        for (bool e : p.f.enabled) disabled += !e;
        return fmt::format("<Policy on '{}': {} controlled states, {} transitions disabled>",
                           p.plant->name(), controlled_states(*p.plant, p.f).size(), disabled);
      });

  m.def(
      "permissive",
      [](automaton_ptr g) {
        return policy_py{g, permissive(*g)};
      },
      py::arg("plant"), "The null supervisor: every transition enabled.");
  m.def(
      "read_supervisor",
      [](automaton_ptr plant, const std::filesystem::path& file) -> py::object {
        supervisor s;
        {
          py::gil_scoped_release nogil;
          s = read_supervisor(*plant, file);
        }
        if (auto* f = std::get_if<state_feedback>(&s)) return py::cast(policy_py{plant, *f});
        return py::cast(share(std::move(std::get<automaton>(s))));
      },
      py::arg("plant"), py::arg("path"),
      "A supervisor file: a policy JSON as a Policy, otherwise a model file's plant as an "
      "Automaton (run beside the plant).");
}

void init_algorithms(py::module_& m) {
  // ---- composition and reachability ----------------------------------------------------------
  py::class_<restriction_py>(m, "Restriction",
                             "A sub-automaton and, for each of its states, the original state.")
      .def_readonly("automaton", &restriction_py::result)
      .def_readonly("origin", &restriction_py::origin);

  m.def(
      "_compose",
      [](const std::vector<automaton_ptr>& parts, bool name_states, std::string separator,
         std::size_t max_states, bool with_origin) -> py::object {
        std::vector<const automaton*> ptrs;
        for (const auto& p : parts) ptrs.push_back(p.get());
        compose_options o;
        o.name_states = name_states;
        o.separator = std::move(separator);
        o.max_states = max_states;
        signal_check check;
        o.on_progress = [&](std::size_t, std::size_t) { check(); };
        composition c;
        {
          py::gil_scoped_release nogil;
          c = compose(ptrs, o);
        }
        automaton_ptr g = share(std::move(c.plant));
        if (!with_origin) return py::cast(g);
        const std::size_t n = g->num_states(), k = c.arity;
        py::array_t<state_id> origin = adopt(std::move(c.origin));
        return py::make_tuple(
            g, origin.reshape({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(k)}));
      },
      py::arg("parts"), py::arg("name_states") = true, py::arg("separator") = "|",
      py::arg("max_states") = 0, py::arg("with_origin") = false);

  auto restrict_fn = [](restriction (*fn)(const automaton&)) {
    return [fn](const automaton& g) {
      restriction r;
      {
        py::gil_scoped_release nogil;
        r = fn(g);
      }
      return restriction_py{share(std::move(r.result)), adopt(std::move(r.origin))};
    };
  };
  m.def("_accessible", restrict_fn(&accessible), py::arg("g"));
  m.def("_coaccessible", restrict_fn(&coaccessible), py::arg("g"));
  m.def("_trim", restrict_fn(&trim), py::arg("g"));

  m.def(
      "_supcon",
      [](const automaton& plant, const automaton& spec) {
        supcon_result r;
        {
          py::gil_scoped_release nogil;
          r = supcon(plant, spec);
        }
        return py::make_tuple(share(std::move(r.supervisor)), adopt(std::move(r.plant_state)),
                              adopt(std::move(r.spec_state)));
      },
      py::arg("plant"), py::arg("spec"));

  // ---- the measure -----------------------------------------------------------------------------
  py::class_<measure_py>(m, "MeasureResult", "μ of every state and what the solve did.")
      .def_readonly("mu", &measure_py::mu,
                    "μ per state (float64; the library's own buffer, no copy).")
      .def_property_readonly(
          "error_bound", [](const measure_py& r) { return r.report.error_bound; },
          "Certified bound on ‖μ − μ̂‖∞.")
      .def_property_readonly("iterations", [](const measure_py& r) { return r.report.iterations; })
      .def_property_readonly(
          "solver", [](const measure_py& r) { return to_string(r.report.method); },
          "The method that produced μ: direct, gauss-seidel or bicgstab.")
      .def_property_readonly("status",
                             [](const measure_py& r) { return to_string(r.report.status); })
      .def_property_readonly(
          "converged",
          [](const measure_py& r) { return r.report.status == solve_status::converged; })
      .def_property_readonly("residual", [](const measure_py& r) { return r.report.residual; })
      .def_property_readonly("max_row_sum",
                             [](const measure_py& r) { return r.report.max_row_sum; })
      .def_property_readonly("ill_conditioned",
                             [](const measure_py& r) { return r.report.ill_conditioned; })
      .def_property_readonly(
          "seconds", [](const measure_py& r) { return r.report.seconds; },
          "Wall time of the library call.")
      .def_property_readonly("setup_seconds",
                             [](const measure_py& r) { return r.report.setup_seconds; })
      .def("report", [](const measure_py& r) { return to_python(solve_report_json(r.report)); })
      .def("__repr__", [](const measure_py& r) {
        return fmt::format("<MeasureResult {} states, {} ({}), {} iterations, error <= {:.3g}>",
                           r.mu.size(), to_string(r.report.method), to_string(r.report.status),
                           r.report.iterations, r.report.error_bound);
      });

  m.def(
      "_measure",
      [](const automaton& g, const std::string& solver, double tol, std::size_t max_iterations) {
        measure_options o;
        o.method = solver_arg(solver);
        o.tolerance = tol;
        o.max_iterations = max_iterations;
        // Ctrl-C between the iterative solvers' iterations (every 16th: taking the GIL costs).
        const signal_check check;
        o.on_iteration = [&check](std::size_t it, double) {
          if (it % 16 == 0) check();
        };
        measure_result r;
        {
          py::gil_scoped_release nogil;
          r = measure(g, o);
        }
        return measure_py{adopt(std::move(r.mu)), r.report};
      },
      py::arg("plant"), py::arg("solver") = "auto", py::arg("tol") = 1e-10,
      py::arg("max_iterations") = 100000);

  m.def(
      "total_costs", [](const automaton& g) { return adopt(total_costs(g)); }, py::arg("plant"),
      "T(q) for every state: the sum of its event costs.");
  m.def(
      "validate_costs", [](const automaton& g) { validate_costs(g); }, py::arg("plant"),
      "Raises ModelError unless every cost is in [0, 1) and every state's total T(q) < 1.");
  m.def(
      "monte_carlo",
      [](const automaton& g, state_id start, std::size_t runs, std::uint64_t seed) {
        monte_carlo_result r;
        {
          py::gil_scoped_release nogil;
          r = monte_carlo_measure(g, start, runs, seed);
        }
        return py::make_tuple(r.mean, r.standard_error);
      },
      py::arg("plant"), py::arg("start"), py::arg("runs"), py::arg("seed"),
      "Monte Carlo estimate (mean, standard error) of μ(start) from walks of the chain.");

  // ---- synthesis -------------------------------------------------------------------------------
  py::class_<synthesis_py>(m, "Synthesis", "A synthesised supervisor: policy, closed loop, μ.")
      .def_property_readonly("policy",
                             [](const synthesis_py& s) {
                               return policy_py{s.plant, s.r.policy};
                             })
      .def_readonly("closed_loop", &synthesis_py::loop,
                    "The closed loop S/G (an Automaton on the plant's states).")
      .def_property_readonly(
          "mu",
          [](py::object self) { return member_view(self.cast<const synthesis_py&>().r.mu, self); },
          "μ of the final policy for every plant state (a view, no copy).")
      .def_property_readonly("mu_initial",
                             [](const synthesis_py& s) { return s.r.mu.at(s.plant->initial()); })
      .def_property_readonly(
          "certificate", [](const synthesis_py& s) { return s.r.certificate; },
          "The largest one-step improvement left: optimal when <= tolerance.")
      .def_property_readonly("certificate_state",
                             [](const synthesis_py& s) -> py::object {
                               if (s.r.certificate_state == no_state) return py::none();
                               return py::int_(s.r.certificate_state);
                             })
      .def_property_readonly("converged", [](const synthesis_py& s) { return s.r.converged; })
      .def_property_readonly("rule", [](const synthesis_py& s) { return to_string(s.r.rule); })
      .def_property_readonly("convention",
                             [](const synthesis_py& s) { return to_string(s.r.conv); })
      .def_property_readonly("single", [](const synthesis_py& s) { return s.r.single; })
      .def_property_readonly("warnings", [](const synthesis_py& s) { return s.r.warnings; })
      .def_property_readonly("iterations",
                             [](const synthesis_py& s) {
                               py::list out;
                               for (const auto& it : s.r.iterations)
                                 out.append(to_python(synthesis_iteration_json(it)));
                               return out;
                             })
      .def(
          "to_dict",
          [](const synthesis_py& s) { return to_python(synthesis_to_json(*s.plant, s.r)); },
          "The JSON of `musel synthesize --json` (without the CLI's file keys).")
      .def("__repr__", [](const synthesis_py& s) {
        return fmt::format(
            "<Synthesis {} ({}): mu(initial) {:.12g}, {} evaluations, certificate "
            "{:.3g}>",
            to_string(s.r.rule), to_string(s.r.conv),
            s.r.mu.empty() ? 0.0 : s.r.mu.at(s.plant->initial()), s.r.iterations.size(),
            s.r.certificate);
      });

  m.def(
      "_synthesize",
      [](automaton_ptr plant, const std::string& rule, const std::string& conv, bool single,
         bool allow_deadlock, double tolerance, std::size_t max_iterations,
         const std::string& solver) {
        synthesis_options o;
        o.rule = parse_synthesis_rule(rule);
        o.conv = parse_convention(conv);
        o.single = single;
        o.allow_deadlock = allow_deadlock;
        o.tolerance = tolerance;
        o.max_iterations = max_iterations;
        o.measure.method = solver_arg(solver);
        if (plant->initial() == no_state) throw model_error("the plant has no initial state");
        signal_check check;
        o.on_iteration = [&](const synthesis_iteration&, std::span<const double>) { check(); };
        synthesis_py s;
        s.plant = plant;
        {
          py::gil_scoped_release nogil;
          s.r = synthesize(*plant, o);
          s.loop = share(apply(*plant, s.r.policy, s.r.conv).loop);
        }
        return s;
      },
      py::arg("plant"), py::arg("rule") = "optimal", py::arg("convention") = "redistribute",
      py::arg("single") = false, py::arg("allow_deadlock") = false, py::arg("tolerance") = 1e-9,
      py::arg("max_iterations") = 1000, py::arg("solver") = "auto");

  m.def(
      "evaluate",
      [](automaton_ptr plant, const policy_py& p, const std::string& conv) {
        measure_result r;
        {
          py::gil_scoped_release nogil;
          r = evaluate(*plant, p.f, parse_convention(conv));
        }
        return measure_py{adopt(std::move(r.mu)), r.report};
      },
      py::arg("plant"), py::arg("policy"), py::arg("convention") = "redistribute",
      "μ of the closed loop of a policy, for every plant state.");

  m.def(
      "closed_loop",
      [](automaton_ptr plant, const py::object& s, const std::string& conv) {
        supervisor sup = supervisor_arg(*plant, s);
        py::gil_scoped_release nogil;
        return share(apply(*plant, sup, parse_convention(conv)).loop);
      },
      py::arg("plant"), py::arg("supervisor"), py::arg("convention") = "redistribute",
      "The closed loop S/G of a Policy, a supervisor Automaton or a supervisor file.");

  m.def("_compare", [](automaton_ptr plant, const py::list& supervisors,
                       const std::vector<std::string>& names, const std::string& conv_name,
                       bool open_loop, bool optimal, bool paper, double tolerance) {
    const convention conv = parse_convention(conv_name);
    if (plant->initial() == no_state) throw model_error("the plant has no initial state");
    std::vector<compared_loop> loops;
    auto add = [&](std::string name, std::string kind, std::string file, closed_loop cl) {
      loops.push_back({std::move(name), std::move(kind), std::move(file), std::move(cl), {}});
    };
    if (open_loop) add("plant", "plant", "", apply(*plant, permissive(*plant), conv));
    for (std::size_t i = 0; i < supervisors.size(); ++i) {
      const py::handle s = supervisors[i];
      const bool is_file = !py::isinstance<policy_py>(s) && !py::isinstance<automaton>(s);
      supervisor sup = supervisor_arg(*plant, s);
      const bool feedback = std::holds_alternative<state_feedback>(sup);
      std::string file = is_file ? s.cast<std::filesystem::path>().string() : "";
      std::string name = names.at(i);
      if (name.empty()) {  // as `musel compare` names a file
        name = std::filesystem::path(file).stem().string();
        if (!feedback && !std::get<automaton>(sup).name().empty())
          name = std::get<automaton>(sup).name();
      }
      add(name, feedback ? "state feedback" : "automaton", file, apply(*plant, sup, conv));
    }
    for (auto [flag, rule] :
         {std::pair{optimal, synthesis_rule::optimal}, std::pair{paper, synthesis_rule::paper}}) {
      if (!flag) continue;
      synthesis_options o;
      o.rule = rule;
      o.conv = conv;
      py::gil_scoped_release nogil;
      synthesis_result r = synthesize(*plant, o);
      add(to_string(rule), "synthesized", "", apply(*plant, r.policy, conv));
    }
    if (loops.empty())
      throw model_error("nothing to compare: give supervisors, open_loop, optimal or paper");
    loop_comparison c;
    {
      py::gil_scoped_release nogil;
      c = compare_loops(std::move(loops), tolerance);
    }
    return to_python(comparison_to_json(c));
  });

  // ---- identification -------------------------------------------------------------------------
  py::class_<identification_py>(m, "Identification",
                                "Event costs estimated from traces, with visits and accuracy.")
      .def_property_readonly(
          "plant", [](const identification_py& i) { return automaton_ptr(i.id, &i.id->plant); },
          "The plant with the identified costs (the fallback where unvisited).")
      .def_property_readonly(
          "costs",
          [](py::object self) {
            const auto& i = self.cast<const identification_py&>();
            return view(i.id->plant.costs().data(), i.id->plant.num_transitions(), self);
          },
          "The identified cost of every transition (CSR order; a view).")
      .def_property_readonly(
          "visits",
          [](py::object self) {
            return member_view(self.cast<const identification_py&>().id->visits, self);
          },
          "N(q): visits of every state (a view).")
      .def_property_readonly(
          "counts",
          [](py::object self) {
            return member_view(self.cast<const identification_py&>().id->counts, self);
          },
          "N(q, σ): occurrences of every transition (a view).")
      .def_property_readonly(
          "others",
          [](py::object self) {
            return member_view(self.cast<const identification_py&>().id->others, self);
          },
          "Unmodelled events and exits counted at every state (a view).")
      .def_property_readonly(
          "epsilon",
          [](py::object self) {
            return member_view(self.cast<const identification_py&>().id->epsilon, self);
          },
          "Hoeffding accuracy reached at every state (inf where unvisited; a view).")
      .def_property_readonly("unvisited",
                             [](py::object self) {
                               return member_view(
                                   self.cast<const identification_py&>().id->unvisited, self);
                             })
      .def_property_readonly(
          "unmodelled",
          [](const identification_py& i) {
            py::list out;
            for (const auto& u : i.id->unmodelled)
              out.append(py::dict(py::arg("state") = i.id->plant.state_name(u.state),
                                  py::arg("event") = u.event, py::arg("count") = u.count,
                                  py::arg("in_alphabet") = u.in_alphabet,
                                  py::arg("first_line") = u.first_line));
            return out;
          },
          "Events the model does not allow where they happened, largest "
          "count first.")
      .def_property_readonly("missions", [](const identification_py& i) { return i.id->missions; })
      .def_property_readonly("events", [](const identification_py& i) { return i.id->events; })
      .def_property_readonly("resyncs", [](const identification_py& i) { return i.id->resyncs; })
      .def_property_readonly("theta", [](const identification_py& i) { return i.id->theta; })
      .def_property_readonly("alpha", [](const identification_py& i) { return i.id->alpha; })
      .def_property_readonly("unobserved",
                             [](const identification_py& i) { return i.id->unobserved; })
      .def_property_readonly("min_visits",
                             [](const identification_py& i) { return i.id->min_visits(); })
      .def_property_readonly("worst_epsilon",
                             [](const identification_py& i) { return i.id->worst_epsilon(); })
      .def(
          "accuracy", [](const identification_py& i) { return accuracy_phrase(*i.id); },
          "The accuracy at the fewest visits, for people.")
      .def(
          "to_dict",
          [](const identification_py& i, bool per_state) {
            return to_python(identification_to_json(*i.id, per_state));
          },
          py::arg("per_state") = true, "The JSON of `musel identify --json`.")
      .def("history_csv", [](const identification_py& i) { return history_csv(*i.id); })
      .def("__repr__", [](const identification_py& i) {
        return fmt::format("<Identification {} missions, {} events, {} of {} states visited>",
                           i.id->missions, i.id->events,
                           i.id->plant.num_states() - i.id->unvisited.size(),
                           i.id->plant.num_states());
      });

  m.def(
      "_identify",
      [](const automaton& plant, const py::object& traces, double theta, double alpha,
         bool restart_each_line, const std::string& fallback,
         const std::vector<std::pair<std::string, std::string>>& track) {
        std::vector<mission_trace> t = traces_arg(traces);
        identify_options o;
        o.theta = theta;
        o.alpha = alpha;
        o.restart_each_line = restart_each_line;
        o.fallback = parse_unvisited_fallback(fallback);
        o.track = track;
        py::gil_scoped_release nogil;
        return identification_py{std::make_shared<identification>(identify(plant, t, o))};
      },
      py::arg("plant"), py::arg("traces"), py::arg("theta") = 0.01, py::arg("alpha") = 0.05,
      py::arg("restart_each_line") = false, py::arg("fallback") = "uniform",
      py::arg("track") = std::vector<std::pair<std::string, std::string>>{});

  m.def("hoeffding_epsilon", &hoeffding_epsilon, py::arg("n"), py::arg("alpha"),
        "ε = sqrt(ln(2/α) / (2n)): the accuracy after n samples at confidence 1 − α.");
  m.def("hoeffding_visits", &hoeffding_visits, py::arg("epsilon"), py::arg("alpha"),
        "The samples that give accuracy ε at confidence 1 − α.");

  m.def(
      "sample_walks",
      [](const automaton& g, std::size_t walks, std::uint64_t seed, std::size_t max_length) {
        std::vector<mission_trace> t;
        {
          py::gil_scoped_release nogil;
          t = sample_walks(g, walks, seed, max_length);
        }
        std::vector<std::vector<std::string>> out;
        for (auto& w : t) out.push_back(std::move(w.events));
        return out;
      },
      py::arg("plant"), py::arg("walks"), py::arg("seed"), py::arg("max_length") = 100000,
      "Walks of the chain the costs define (each a list of event names), for identify(..., "
      "restart_each_line=True, theta=0).");
  m.def(
      "read_traces",
      [](const std::filesystem::path& file) {
        std::vector<std::vector<std::string>> out;
        for (auto& w : read_traces(file)) out.push_back(std::move(w.events));
        return out;
      },
      py::arg("path"), "The missions of a trace file, each a list of event names.");
  m.def(
      "write_traces",
      [](const std::filesystem::path& file, const py::object& traces) {
        write_file_atomically(file, to_trace_text(traces_arg(traces)));
      },
      py::arg("path"), py::arg("traces"),
      "Writes missions (lists of event names) as a trace file.");

  // ---- generators -----------------------------------------------------------------------------
  m.def(
      "random_plant",
      [](std::size_t states, std::size_t events, std::size_t controllable, double density,
         std::uint64_t seed) {
        py::gil_scoped_release nogil;
        return share(random_plant(states, events, controllable, density, seed));
      },
      py::arg("states"), py::arg("events"), py::arg("controllable"), py::arg("density"),
      py::arg("seed"),
      "A seeded random plant with costs: states q0.., events c0.. (controllable) then u0...");
  m.def(
      "random_chain",
      [](std::size_t n, std::size_t successors, double lo, double hi, double controllable,
         std::uint64_t seed) {
        py::gil_scoped_release nogil;
        return share(random_chain(n, successors, lo, hi, controllable, seed));
      },
      py::arg("n"), py::arg("successors") = 10, py::arg("total_cost_lo") = 0.90,
      py::arg("total_cost_hi") = 0.99, py::arg("controllable_fraction") = 0.0, py::arg("seed") = 1,
      "A large seeded random chain (the measure benchmark's family).");
}

}  // namespace musel::python
