// The on-line adaptation experiment: fixed, adaptive, oracle and null over the same missions of
// a world that changes, and a stationary run for the false redesigns.
#include "musel/robot/experiment/adaptation.hpp"

#include <fmt/format.h>
#include <algorithm>

#include <chrono>
#include <mutex>

#include "musel/dcm/dcm_policy.hpp"
#include "musel/dcm/server.hpp"
#include "musel/dcm/session.hpp"
#include "musel/error.hpp"
#include "musel/robot/sim/evaluate.hpp"
#include "musel/robot/sim/simulator.hpp"
#include "musel/robot/testbed/testbed.hpp"
#include "util/parallel.hpp"
#include "util/timer.hpp"

namespace musel {

namespace {

// The supervisor before the change for missions before `change_at`, another from it on.
class switching_policy final : public decision_policy {
 public:
  switching_policy(const automaton& plant, const state_feedback& before,
                   const state_feedback& after, std::size_t change_at, std::string name)
      : before_(plant, before, name),
        after_(plant, after, name),
        change_at_(change_at),
        name_(std::move(name)) {}
  std::string name() const override { return name_; }
  std::optional<event_id> choose(const decision& d, std::mt19937_64& rng) override {
    return d.mission < change_at_ ? before_.choose(d, rng) : after_.choose(d, rng);
  }

 private:
  feedback_policy before_, after_;
  std::size_t change_at_;
  std::string name_;
};

adaptation_contender contender_of(std::string key, std::string name, const run_result& r,
                                  std::size_t change_at) {
  adaptation_contender c;
  c.key = std::move(key);
  c.name = std::move(name);
  double sum = 0.0;
  for (const mission_result& m : r.missions) {
    sum += m.performance;
    c.performance.push_back(m.performance);
    c.cumulative.push_back(sum);
    const bool lost = robot_lost(m.outcome);
    c.robots_lost += lost;
    if (m.index >= change_at) {
      c.cumulative_after_change += m.performance;
      c.robots_lost_after_change += lost;
    }
  }
  return c;
}

// An in-process adaptive DCM that starts from `initial` on `costed`, run over the missions of
// `sim` through a dcm_policy; returns the run and what the DCM learned.
std::pair<run_result, adaptation_status> adaptive_run(const simulator& sim, const automaton& costed,
                                                      const state_feedback& initial,
                                                      const adaptation_options& adapt,
                                                      convention conv, std::size_t missions,
                                                      std::uint64_t seed, const std::string& name) {
  dcm_server_config c;
  c.plant = costed;
  c.initial_supervisor = supervisor(initial);
  c.supervisor_name = "S*";
  c.decide = decide_mode::uniform;
  c.conv = conv;
  c.adapt = adapt;
  dcm d(std::move(c));
  run_result r;
  {
    session_link link(d);
    dcm_policy p(link, sim.events(), name, seed);
    run_options ro;
    ro.missions = missions;
    ro.seed = seed;
    r = sim.run(p, ro);
  }  // the session's end counts the last mission
  return {std::move(r), d.adaptation()};
}

std::size_t differing_decision_states(const automaton& g, const state_feedback& a,
                                      const state_feedback& b) {
  std::size_t n = 0;
  for (state_id q = 0; q < g.num_states(); ++q) {
    bool differ = false;
    for (std::size_t t = g.offsets()[q]; t < g.offsets()[q + 1]; ++t)
      differ = differ || a.enabled[t] != b.enabled[t];
    n += differ;
  }
  return n;
}

// What both engines check and set before their missions: the change, the run's length (0:
// the change's mission + `after`), the adaptive DCM's options (synchronous, no state folder,
// no hooks) in r.adapt; returns the synthesis of S*, the oracle and the redesigns.
synthesis_options begin(adaptation_experiment_result& r,
                        const std::optional<scenario_change>& change, const std::string& source,
                        const char* what, std::size_t after,
                        const adaptation_experiment_options& o) {
  if (!change)
    throw model_error(
        fmt::format("the adaptation experiment needs {} with a change after a "
                    "mission ('change:'); {} has none",
                    what, source));
  r.change_at = change->after_mission;
  r.missions = o.missions ? o.missions : r.change_at + after;
  r.seed = o.seed;
  r.change = change->scale;
  if (r.change_at >= r.missions)
    throw model_error(
        fmt::format("the adaptation experiment runs {} missions, but the world "
                    "changes only after mission {}",
                    r.missions, r.change_at));
  if (o.identify_missions == 0)
    throw model_error("the adaptation experiment needs at least one identification mission");
  r.adapt = o.adapt;
  r.adapt.synchronous = true;
  r.adapt.state_dir.clear();
  r.adapt.log = {};
  r.adapt.before_redesign = {};
  synthesis_options so = r.adapt.synthesis;
  so.conv = o.conv;
  so.initial_policy.reset();
  so.on_iteration = {};
  return so;
}

// S* from the costs before the change, the oracle's optimum from those after, and how they
// compare under the costs after.
void synthesize_both(adaptation_experiment_result& r, const automaton& plant,
                     const synthesis_options& so, convention conv) {
  r.fixed_rule = synthesize(r.before.plant, so);
  r.oracle_rule = synthesize(r.after.plant, so);
  if (!r.fixed_rule.converged || !r.oracle_rule.converged)
    throw model_error("the adaptation experiment: a synthesis did not converge");
  r.fixed_mu_after = closed_loop_mu_initial(r.after.plant, supervisor(r.fixed_rule.policy), conv);
  r.oracle_mu_after = r.oracle_rule.mu[r.after.plant.initial()];
  r.differing_states = differing_decision_states(plant, r.fixed_rule.policy, r.oracle_rule.policy);
}

// The adaptive DCM's redesigns as swaps, the detection delay, and the stationary run's.
void collect_swaps(adaptation_experiment_result& r, const adaptation_status& adaptive,
                   const adaptation_status& stationary, const adaptation_experiment_options& o) {
  for (const redesign_record& rec : adaptive.redesigns) {
    adaptation_swap s{static_cast<std::size_t>(rec.mission), rec};
    if (!rec.ok) {
      r.failed_swaps.push_back(std::move(s));
      continue;
    }
    if (s.mission < r.change_at) ++r.redesigns_before_change;
    if (s.mission >= r.change_at && !r.detection_delay) r.detection_delay = s.mission - r.change_at;
    r.swaps.push_back(std::move(s));
  }
  r.alpha_spent = adaptive.alpha_spent;
  r.tests = adaptive.tests;
  r.stationary_missions = o.stationary_missions;
  r.stationary_seed = o.stationary_seed;
  for (const redesign_record& rec : stationary.redesigns) {
    // A redesign that no drift test asked for (all its states failed the design check) put
    // learned costs where the model's were wrong; any other one is a false redesign.
    const bool design_only = !rec.moved.empty() &&
                             std::none_of(rec.moved.begin(), rec.moved.end(),
                                          [](const moved_state& m) { return m.against_reference; });
    (design_only ? r.design_corrections : r.false_redesigns)
        .push_back(static_cast<std::size_t>(rec.mission));
  }
  r.stationary_redesigns = stationary.redesigns;
  r.stationary_alpha_spent = stationary.alpha_spent;
  r.stationary_tests = stationary.tests;
}

}  // namespace

adaptation_options robot_adaptation_defaults() {
  adaptation_options o;
  o.window = 400;
  o.drift.epsilon = 0.05;
  o.drift.delta = 0.05;
  o.drift.min_visits = 400;
  o.drift.tests_per_window = 10;
  o.theta = 0.01;
  o.sync_journal = false;
  o.synchronous = true;
  return o;
}

const adaptation_contender& adaptation_experiment_result::contender(const std::string& key) const {
  for (const auto& c : contenders)
    if (c.key == key) return c;
  throw model_error("adaptation experiment: no contender '" + key + "'");
}

adaptation_experiment_result run_adaptation_experiment(const scenario& world,
                                                       const automaton& plant,
                                                       const adaptation_experiment_options& o) {
  const auto t0 = std::chrono::steady_clock::now();
  adaptation_experiment_result r;
  const synthesis_options so = begin(
      r, world.change, world.source.empty() ? world.name : world.source, "a scenario", 2400, o);
  const adaptation_options& adapt = r.adapt;

  std::mutex progress_mutex;
  auto progress = [&](const std::string& stage) {
    if (!o.on_progress) return;
    std::lock_guard lock(progress_mutex);
    o.on_progress(stage_progress{stage, 0, 0});
  };

  scenario before_world = world;
  before_world.change.reset();
  const simulator drift(world, plant);
  const simulator stationary(before_world, plant);
  const simulator after_world(changed(world), plant);

  progress(fmt::format("adaptation: identification before and after the change ({} missions each)",
                       o.identify_missions));
  detail::run_parallel({[&] {
                          r.before = identify_by_simulation(stationary, o.identify_missions,
                                                            o.identify_seed, o.identify);
                        },
                        [&] {
                          r.after = identify_by_simulation(after_world, o.identify_missions,
                                                           o.oracle_identify_seed, o.identify);
                        }},
                       o.threads);
  synthesize_both(r, plant, so, o.conv);

  run_options ro;
  ro.missions = r.missions;
  ro.seed = o.seed;
  run_result fixed_run, oracle_run, null_run, adaptive_missions, stationary_missions;
  adaptation_status adaptive_status, stationary_status;
  progress(fmt::format(
      "adaptation: fixed, adaptive, oracle and null over {} missions{}", r.missions,
      o.stationary_missions ? fmt::format("; stationary run of {} missions", o.stationary_missions)
                            : std::string()));
  std::vector<std::function<void()>> tasks = {
      [&] {
        std::tie(adaptive_missions, adaptive_status) =
            adaptive_run(drift, r.before.plant, r.fixed_rule.policy, adapt, o.conv, r.missions,
                         o.seed, "adaptive");
      },
      [&] {
        feedback_policy p(plant, r.fixed_rule.policy, "fixed");
        fixed_run = drift.run(p, ro);
      },
      [&] {
        switching_policy p(plant, r.fixed_rule.policy, r.oracle_rule.policy, r.change_at, "oracle");
        oracle_run = drift.run(p, ro);
        uniform_policy null("null");
        null_run = drift.run(null, ro);
      }};
  if (o.stationary_missions > 0)
    tasks.push_back([&] {
      std::tie(stationary_missions, stationary_status) =
          adaptive_run(stationary, r.before.plant, r.fixed_rule.policy, adapt, o.conv,
                       o.stationary_missions, o.stationary_seed, "adaptive (stationary)");
    });
  detail::run_parallel(std::move(tasks), o.threads);

  r.contenders.push_back(contender_of("fixed", "fixed S*", fixed_run, r.change_at));
  r.contenders.push_back(contender_of("adaptive", "adaptive DCM", adaptive_missions, r.change_at));
  r.contenders.push_back(contender_of("oracle", "oracle", oracle_run, r.change_at));
  r.contenders.push_back(contender_of("null", "G (open plant)", null_run, r.change_at));

  collect_swaps(r, adaptive_status, stationary_status, o);
  r.seconds = detail::seconds_since(t0);
  return r;
}

std::string adaptation_csv(const adaptation_experiment_result& r) {
  std::string out = "mission";
  for (const auto& c : r.contenders) out += "," + c.key;
  out += '\n';
  for (std::size_t i = 0; i < r.missions; ++i) {
    out += fmt::format("{}", i + 1);
    for (const auto& c : r.contenders)
      out += i < c.cumulative.size() ? fmt::format(",{}", c.cumulative[i]) : std::string(",");
    out += '\n';
  }
  return out;
}

}  // namespace musel

namespace musel {

namespace {

// Missions of `world` against a DCM built from `d`, served on loopback TCP.
fleet_run fleet_against(std::shared_ptr<dcm> d, const arena_scenario& world, std::size_t first,
                        std::size_t missions, std::uint64_t seed, std::size_t robots) {
  dcm_server server(std::move(d));
  server.start();
  fleet_options fo;
  fo.port = server.port();
  fo.missions = missions;
  fo.first_mission = first;
  fo.seed = seed;
  fo.robots = robots;
  fleet_run r = run_fleet(world, fo);
  server.stop();
  return r;
}

std::shared_ptr<dcm> make_dcm(const automaton& plant, const std::optional<state_feedback>& s,
                              convention conv, const std::optional<adaptation_options>& adapt) {
  dcm_server_config c;
  c.plant = plant;
  if (s) c.initial_supervisor = supervisor(*s);
  c.supervisor_name = s ? "S*" : "";
  c.decide = decide_mode::uniform;
  c.conv = conv;
  c.adapt = adapt;
  return std::make_shared<dcm>(std::move(c));
}

// A run's missions as the simulator's contenders: performance per mission (Σ χ over the
// states entered, replayed through the plant from its initial state), robots lost.
adaptation_contender contender_of_fleet(std::string key, std::string name, const automaton& plant,
                                        const arena_scenario& world,
                                        const std::vector<arena_mission>& missions,
                                        std::size_t change_at) {
  fleet_run r;
  r.missions = missions;
  const mission_statistics st =
      summarize_missions(plant, world.events, fleet_named_missions(r), name);
  adaptation_contender c;
  c.key = std::move(key);
  c.name = std::move(name);
  c.performance = st.performance;
  c.cumulative = st.cumulative;
  for (std::size_t i = 0; i < missions.size(); ++i) {
    const bool lost = robot_lost(missions[i].outcome);
    c.robots_lost += lost;
    if (missions[i].index >= change_at) {
      c.cumulative_after_change += c.performance[i];
      c.robots_lost_after_change += lost;
    }
  }
  return c;
}

identification identify_on_arena(const arena_scenario& world, const automaton& plant,
                                 std::size_t missions, std::uint64_t seed,
                                 const identify_options& options, std::size_t robots) {
  const fleet_run run = fleet_against(make_dcm(plant, std::nullopt, convention::redistribute, {}),
                                      world, 0, missions, seed, robots);
  identify_options io = options;
  return identify(plant, fleet_traces(run), io);
}

}  // namespace

adaptation_experiment_result run_adaptation_testbed(const arena_scenario& world,
                                                    const automaton& plant,
                                                    const adaptation_experiment_options& o,
                                                    const std::optional<identification>& before,
                                                    std::size_t robots) {
  const auto t0 = std::chrono::steady_clock::now();
  adaptation_experiment_result r;
  const synthesis_options so =
      begin(r, world.change, world.source.empty() ? world.name : world.source, "an arena", 900, o);
  const adaptation_options& adapt = r.adapt;
  robots = std::max<std::size_t>(1, robots);
  auto progress = [&](const std::string& stage) {
    if (o.on_progress) o.on_progress(stage_progress{stage, 0, 0});
  };

  arena_scenario before_world = world;
  before_world.change.reset();
  const arena_scenario after_world = changed(world);

  progress(fmt::format("enki adaptation: identification ({} missions{})", o.identify_missions,
                       before ? " after the change" : " before and after the change"));
  r.before = before ? *before
                    : identify_on_arena(before_world, plant, o.identify_missions, o.identify_seed,
                                        o.identify, robots);
  r.after = identify_on_arena(after_world, plant, o.identify_missions, o.oracle_identify_seed,
                              o.identify, robots);
  synthesize_both(r, plant, so, o.conv);

  progress(fmt::format(
      "enki adaptation: fixed, adaptive, oracle and null over {} missions; stationary run of {}",
      r.missions, o.stationary_missions));
  const automaton& costed = r.before.plant;
  std::vector<arena_mission> fixed_m, oracle_m, null_m, adaptive_m;
  adaptation_status adaptive_status, stationary_status;
  std::vector<std::function<void()>> tasks = {
      [&] {
        auto d = make_dcm(costed, r.fixed_rule.policy, o.conv, adapt);
        adaptive_m = fleet_against(d, world, 0, r.missions, o.seed, 1).missions;
        adaptive_status = d->adaptation();
        if (o.stationary_missions > 0) {
          auto s = make_dcm(costed, r.fixed_rule.policy, o.conv, adapt);
          fleet_against(s, before_world, 0, o.stationary_missions, o.stationary_seed, 1);
          stationary_status = s->adaptation();
        }
      },
      [&] {
        fixed_m = fleet_against(make_dcm(costed, r.fixed_rule.policy, o.conv, {}), world, 0,
                                r.missions, o.seed, robots)
                      .missions;
        // The oracle: S* until the change, then the optimum of the changed arena, loaded into
        // the running DCM between the two batches.
        auto d = make_dcm(costed, r.fixed_rule.policy, o.conv, {});
        oracle_m = fleet_against(d, world, 0, r.change_at, o.seed, robots).missions;
        d->set_supervisor(supervisor(r.oracle_rule.policy), "oracle");
        std::vector<arena_mission> later =
            fleet_against(d, world, r.change_at, r.missions - r.change_at, o.seed, robots).missions;
        oracle_m.insert(oracle_m.end(), std::make_move_iterator(later.begin()),
                        std::make_move_iterator(later.end()));
        null_m = fleet_against(make_dcm(plant, std::nullopt, o.conv, {}), world, 0, r.missions,
                               o.seed, robots)
                     .missions;
      }};
  detail::run_parallel(std::move(tasks), o.threads);

  r.contenders.push_back(
      contender_of_fleet("fixed", "fixed S*", plant, world, fixed_m, r.change_at));
  r.contenders.push_back(
      contender_of_fleet("adaptive", "adaptive DCM", plant, world, adaptive_m, r.change_at));
  r.contenders.push_back(
      contender_of_fleet("oracle", "oracle", plant, world, oracle_m, r.change_at));
  r.contenders.push_back(
      contender_of_fleet("null", "G (open plant)", plant, world, null_m, r.change_at));
  collect_swaps(r, adaptive_status, stationary_status, o);
  r.seconds = detail::seconds_since(t0);
  return r;
}

}  // namespace musel
