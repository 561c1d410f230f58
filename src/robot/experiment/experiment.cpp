// The experiment pipeline: costs, supcon, synthesis, contenders, evaluation; once, for every
// engine and front-end.
#include "musel/robot/experiment/experiment.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "musel/compose/reachability.hpp"
#include "musel/error.hpp"
#include "musel/measure/measure.hpp"
#include "util/parallel.hpp"
#include "util/timer.hpp"

namespace musel {

namespace {

std::pair<std::size_t, std::size_t> accessible_size(const automaton& g) {
  const auto flags = accessible_states(g);
  std::size_t states = 0, transitions = 0;
  for (state_id s = 0; s < g.num_states(); ++s)
    if (flags[s]) {
      ++states;
      transitions += g.out(s).size();
    }
  return {states, transitions};
}

}  // namespace

std::pair<std::size_t, std::size_t> contender_size(const automaton& costed_plant,
                                                   const std::optional<supervisor>& s,
                                                   convention c) {
  if (!s) return accessible_size(costed_plant);
  if (const automaton* a = std::get_if<automaton>(&*s))
    return {a->num_states(), a->num_transitions()};
  return accessible_size(apply(costed_plant, std::get<state_feedback>(*s), c).loop);
}

namespace {

// A stage starting, named for engines other than the simulator ("enki identification: ...").
void report_stage(const mission_engine& engine, const experiment_options& o,
                  const std::string& stage) {
  if (!o.on_progress) return;
  const std::string prefix = engine.name() == "simulator" ? "" : engine.name() + " ";
  o.on_progress(experiment_progress{prefix + stage, 0, 0});
}

}  // namespace

experiment_plan plan_experiment(mission_engine& engine, const experiment_options& o) {
  auto progress = [&](const std::string& stage) { report_stage(engine, o, stage); };
  if (!o.costed_plant && o.identify_missions == 0)
    throw model_error("the identification needs at least one mission");
  const automaton& plant = engine.plant();
  experiment_plan p;
  p.supcon.resize(o.specs.size());

  // The identification and the supcon supervisors are independent.
  detail::run_parallel(
      {[&] {
         if (o.costed_plant) {
           p.costed = *o.costed_plant;
           return;
         }
         progress(fmt::format("identification: {} open-plant missions", o.identify_missions));
         const auto t = detail::clock_type::now();
         p.id = engine.identify(o.identify_missions, o.identify_seed, o.identify);
         p.costed = p.id->plant;
         p.identify_seconds = detail::seconds_since(t);
       },
       [&] {
         if (o.specs.empty()) return;
         progress("supcon: the supervisors of the specifications");
         const auto t = detail::clock_type::now();
         for (std::size_t i = 0; i < o.specs.size(); ++i)
           p.supcon[i] = supcon(plant, o.specs[i].second);
         p.supcon_seconds = detail::seconds_since(t);
       }},
      o.threads);
  for (std::size_t i = 0; i < o.specs.size(); ++i)
    if (p.supcon[i].supervisor.num_states() == 0)
      throw model_error(
          fmt::format("{}: the supremal controllable sublanguage of the specification is empty (no "
                      "supervisor meets it)",
                      o.specs[i].first));
  validate_costs(p.costed);

  if (o.paper_name || o.optimal_name) {
    progress("synthesis: the paper's rule and the exact optimum");
    const auto t = detail::clock_type::now();
    synthesis_options so;
    so.conv = o.conv;
    if (o.paper_name) {
      so.rule = synthesis_rule::paper;
      p.paper_rule = synthesize(p.costed, so);
    }
    if (o.optimal_name) {
      so.rule = synthesis_rule::optimal;
      p.optimal_rule = synthesize(p.costed, so);
    }
    p.synthesis_seconds = detail::seconds_since(t);
  }

  auto add = [&](std::string key, std::string name, std::optional<supervisor> s) {
    experiment_contender c;
    c.key = std::move(key);
    std::tie(c.states, c.transitions) = contender_size(p.costed, s, o.conv);
    c.contender = engine_contender{std::move(name), std::move(s), o.conv};
    p.contenders.push_back(std::move(c));
  };
  if (o.null_name) add("null", *o.null_name, std::nullopt);
  for (std::size_t i = 0; i < o.specs.size(); ++i)
    add(o.specs[i].first, o.specs[i].first, supervisor{p.supcon[i].supervisor});
  for (const auto& [name, s] : o.supervisors) add(name, name, s);
  if (o.paper_name) add(*o.paper_name, *o.paper_name, supervisor{p.paper_rule->policy});
  if (o.optimal_name) add(*o.optimal_name, *o.optimal_name, supervisor{p.optimal_rule->policy});
  return p;
}

evaluation evaluate_plan(mission_engine& engine, const experiment_plan& p,
                         const experiment_options& o) {
  if (p.contenders.empty()) throw model_error("nothing to evaluate: every contender was left out");
  std::vector<engine_contender> cs;
  std::string names;
  for (const auto& c : p.contenders) {
    cs.push_back(c.contender);
    names += (names.empty() ? "" : ", ") + c.contender.name;
  }
  report_stage(engine, o,
               fmt::format("evaluation: {} over {} missions", names, o.evaluate_missions));
  evaluation_options eo;
  eo.missions = o.evaluate_missions;
  eo.seed = o.seed;
  return engine.evaluate(cs, p.costed, eo);
}

experiment_result run_experiment(mission_engine& engine, const experiment_options& o) {
  experiment_result r;
  r.plan = plan_experiment(engine, o);
  r.ev = evaluate_plan(engine, r.plan, o);
  return r;
}

testbed_result run_testbed(const arena_scenario& world, const automaton& plant, const automaton& s1,
                           const automaton& s2, const testbed_options& o) {
  const auto t_all = detail::clock_type::now();
  if (o.identify_missions == 0 || o.evaluate_missions == 0)
    throw model_error("test bed: the identification and the evaluation need at least one mission");
  if (o.snapshot_mission && *o.snapshot_mission >= o.evaluate_missions)
    throw model_error(
        fmt::format("test bed: snapshot mission {} is not among the {} evaluation missions",
                    *o.snapshot_mission, o.evaluate_missions));
  fleet_engine_options fo;
  fo.robots = o.robots;
  fo.supervisor_dir = o.supervisor_dir;
  fo.snapshot_mission = o.snapshot_mission;
  fo.on_progress = o.on_progress;
  fo.live = o.live;
  fleet_engine engine(world, plant, fo);

  experiment_options eo;
  eo.identify_missions = o.identify_missions;
  eo.identify_seed = o.seed + 1;
  eo.identify.theta = o.theta;
  eo.supervisors = {{"S1", supervisor{s1}}, {"S2", supervisor{s2}}};
  eo.evaluate_missions = o.evaluate_missions;
  eo.seed = o.seed;
  eo.threads = 1;
  eo.on_progress = o.on_progress;
  experiment_result x = run_experiment(engine, eo);

  testbed_result r;
  r.seed = o.seed;
  r.identify_seed = eo.identify_seed;
  r.id = std::move(*x.plan.id);
  r.identify_traces = engine.identify_traces();
  r.paper_rule = std::move(*x.plan.paper_rule);
  r.optimal_rule = std::move(*x.plan.optimal_rule);
  r.ev = std::move(x.ev);
  r.stages = engine.stages();
  r.snapshot = engine.snapshot();
  r.supervisor_files = engine.supervisor_files();
  r.contenders = std::move(x.plan.contenders);
  r.seconds = detail::seconds_since(t_all);
  return r;
}

}  // namespace musel
