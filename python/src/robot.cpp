// The paper's robot application for Python (built only with musel::robot): the mission simulator
// with a supervisor in the loop (`musel simulate --json`), identification by simulation, and the
// whole experiment of `musel paper` returning the dict of `musel paper --json`.
#include <filesystem>
#include <optional>

#include "common.hpp"
#include "musel/io/identification.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/robot/report/paper.hpp"
#include "musel/robot/scenario/scenario.hpp"
#include "musel/robot/sim/evaluate.hpp"
#include "musel/robot/sim/simulator.hpp"
#include "musel/robot/stats/stats.hpp"

namespace musel::python {

void init_robot(py::module_& m) {
  m.def(
      "_simulate",
      [](const std::filesystem::path& scenario_file, automaton_ptr plant, const py::object& sup,
         std::optional<automaton_ptr> costed, std::size_t missions, std::uint64_t seed,
         const std::string& conv_name) {
        const convention conv = parse_convention(conv_name);
        std::optional<supervisor> s;
        std::string name = "G";
        if (!sup.is_none()) {
          if (py::isinstance<policy_py>(sup)) {
            s = sup.cast<const policy_py&>().f;
            name = "policy";
          } else if (py::isinstance<automaton>(sup)) {
            s = sup.cast<const automaton&>();
            name = std::get<automaton>(*s).name();
          } else {
            const auto file = sup.cast<std::filesystem::path>();
            s = read_supervisor(*plant, file);
            name = file.stem().string();
          }
        }
        nlohmann::json j;
        {
          py::gil_scoped_release nogil;
          simulator sim(read_scenario(scenario_file), *plant);
          const automaton& with_costs = costed ? **costed : *plant;
          contender c = s ? supervisor_contender(sim, with_costs, *s, name, conv)
                          : null_contender(with_costs);
          evaluation_options eo;
          eo.missions = missions;
          eo.seed = seed;
          evaluation ev = evaluate_supervisors(sim, {c}, eo);
          const run_result& r = ev.runs.front();
          j = statistics_to_json(ev.rows.front());
          j["scenario"] = scenario_file.string();
          j["seed"] = seed;
          j["convention"] = to_string(conv);
          j["unmodelled_events"] = unmodelled_to_json(sim, r);
          j["seconds"] = r.seconds;
        }
        return to_python(j);
      },
      py::arg("scenario"), py::arg("plant"), py::arg("supervisor"), py::arg("costed"),
      py::arg("missions"), py::arg("seed"), py::arg("convention"));

  m.def(
      "_identify_by_simulation",
      [](const std::filesystem::path& scenario_file, automaton_ptr plant, std::size_t missions,
         std::uint64_t seed, double theta) {
        identify_options o;
        o.theta = theta;
        py::gil_scoped_release nogil;
        simulator sim(read_scenario(scenario_file), *plant);
        identification id = identify_by_simulation(sim, missions, seed, o);
        return share(std::move(id.plant));
      },
      py::arg("scenario"), py::arg("plant"), py::arg("missions"), py::arg("seed"),
      py::arg("theta"));

  m.def(
      "_paper",
      [](const std::filesystem::path& robot_dir, const std::filesystem::path& out,
         std::uint64_t seed, const std::string& engine, std::size_t threads, bool figures,
         bool adaptation, std::optional<std::size_t> learn_missions,
         std::optional<std::size_t> stationary_missions) {
        paper_options o;
        o.robot_dir = robot_dir;
        o.out = out;
        o.seed = seed;
        o.engine = parse_paper_engine(engine);
        o.threads = threads;
        o.figures = figures;
        o.adaptation = adaptation;
        if (learn_missions) o.learning.missions = *learn_missions;
        if (stationary_missions) o.adaptation_stationary_missions = *stationary_missions;
        signal_check check;
        o.on_progress = [&](const paper_progress&) { check(); };
        nlohmann::json j;
        {
          py::gil_scoped_release nogil;
          paper_result r = run_paper(o);
          j = paper_to_json(r, out);
        }
        return to_python(j);
      },
      py::arg("robot_dir"), py::arg("out"), py::arg("seed"), py::arg("engine"), py::arg("threads"),
      py::arg("figures"), py::arg("adaptation"), py::arg("learn_missions"),
      py::arg("stationary_missions"));
}

}  // namespace musel::python
