// `musel paper`: the paper's experiment end to end, with a Markdown report, CSVs and figures.
#include "musel/robot/report/paper.hpp"

#include <fmt/format.h>
#include <fstream>
#include <set>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <thread>
#include <tuple>

#include "musel/compose/reachability.hpp"
#include "musel/error.hpp"
#include "musel/identify/traces.hpp"
#include "musel/io/identification.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/traces.hpp"
#include "musel/measure/measure.hpp"
#include "musel/robot/enki/runner.hpp"
#include "musel/robot/report/snapshot.hpp"
#include "musel/supcon/supcon.hpp"
#include "robot/report/gnuplot.hpp"
#include "util/parallel.hpp"
#include "util/text.hpp"
#include "util/timer.hpp"

namespace musel {

std::string to_string(paper_engine e) {
  return e == paper_engine::enki ? "enki" : "simulator";
}

paper_engine parse_paper_engine(const std::string& name) {
  if (name == "simulator") return paper_engine::simulator;
  if (name == "enki") return paper_engine::enki;
  throw model_error(fmt::format("unknown engine '{}'{} (simulator or enki)", name,
                                did_you_mean(name, {"simulator", "enki"})));
}

qlearning_options paper_learning_defaults() {
  qlearning_options o;
  o.missions = 20000;
  o.checkpoint_every = 100;
  return o;
}

namespace {

using detail::clock_type;
using detail::csv_field;
using detail::md_table;
using detail::run_parallel;
using detail::seconds_since;
using detail::text_table;

std::string f4(double v) {
  return fmt::format("{:.4f}", v);
}

std::string f2(double v) {
  return fmt::format("{:.2f}", v);
}

std::string percent(double v) {
  return fmt::format("{:.2f}%", 100.0 * v);
}

// The published Table II.
const std::vector<double> published_table2 = {0.5466, 0.8635, 0.8657, 0.8662, 0.8662};

std::vector<std::string> table3_header(const evaluation& ev,
                                       const std::vector<paper_supervisor>& sups) {
  std::vector<std::string> h = {fmt::format("{} missions, seed {}", ev.missions, ev.seed)};
  for (const auto& s : sups) h.push_back(s.name);
  return h;
}

std::vector<mission_statistics> statistics_of(const std::vector<paper_supervisor>& sups) {
  std::vector<mission_statistics> out;
  for (const auto& s : sups) out.push_back(s.stats);
  return out;
}

// Table III for people: the supervisors' sizes, then the statistics' lines.
std::vector<std::vector<std::string>> table3_rows(const std::vector<paper_supervisor>& sups) {
  std::vector<std::string> states = {"supervisor states"};
  for (const auto& s : sups) states.push_back(fmt::format("{}", s.states));
  std::vector<std::vector<std::string>> rows = {states};
  for (auto& r : musel::table3_rows(statistics_of(sups))) rows.push_back(std::move(r));
  return rows;
}

std::vector<std::string> table2_header() {
  return {"k", "paper's rule (S*)", "exact optimum", "published (paper)"};
}

std::vector<std::vector<std::string>> table2_rows(const paper_result& r) {
  const auto& a = r.paper_rule.iterations;
  const auto& b = r.optimal_rule.iterations;
  const std::size_t n = std::max({a.size(), b.size(), published_table2.size()});
  std::vector<std::vector<std::string>> rows;
  for (std::size_t k = 0; k < n; ++k)
    rows.push_back({fmt::format("μ^{}", k), k < a.size() ? f4(a[k].mu_initial) : "",
                    k < b.size() ? f4(b[k].mu_initial) : "",
                    k < published_table2.size() ? f4(published_table2[k]) : ""});
  return rows;
}

const paper_supervisor& find_supervisor(const paper_result& r, const std::string& key) {
  for (const auto& s : r.supervisors)
    if (s.key == key) return s;
  throw model_error("paper: no supervisor '" + key + "'");
}

std::string missions_text(const std::optional<std::size_t>& m) {
  return m ? fmt::format("{}", *m) : std::string("not reached");
}

// The events learnt by the checkpoint at `missions`.
std::optional<std::size_t> events_at(const qlearning_result& q, std::optional<std::size_t> m) {
  if (!m) return std::nullopt;
  for (const auto& c : q.curve)
    if (c.missions == *m) return c.events;
  return std::nullopt;
}

std::size_t decision_states(const automaton& g) {
  std::size_t n = 0;
  for (state_id s = 0; s < g.num_states(); ++s)
    for (const auto& t : g.out(s))
      if (g.events().controllable(t.event)) {
        ++n;
        break;
      }
  return n;
}

std::vector<paper_table4_row> build_table4(const paper_result& r, double identify_seconds,
                                           double synth_seconds) {
  const qlearning_result& q = r.learning;
  const qlearning_options& o = r.learning_options;
  const paper_supervisor& ql = find_supervisor(r, "Q-learning");
  const paper_supervisor& opt = find_supervisor(r, "optimal");
  const paper_supervisor& star = find_supervisor(r, "S*");
  const auto to_events = events_at(q, q.missions_to_target);
  std::vector<paper_table4_row> t;
  t.push_back({"model",
               fmt::format("Q(s, a): {} entries over {} decision states ({} updated)", q.table_size,
                           decision_states(r.id.plant), q.visited_entries),
               fmt::format("G: {} states, {} transitions, {} events; Π̃: {} costs", r.plant_states,
                           r.plant_transitions, r.plant_events, r.plant_transitions)});
  t.push_back({"control policy", "greedy argmax_a Q(s, a), as state feedback",
               fmt::format("state feedback maximising μ (policy iteration, {} evaluations)",
                           r.optimal_rule.iterations.size())});
  t.push_back({"transition probability", "not modelled (sampled from the missions)",
               "π̃(q, σ), identified from the open plant"});
  t.push_back({"reward", "χ(q′) on entering q′ (on the transition)", "χ(q) on the state"});
  t.push_back({"discount", "T(q) per event (the identified total cost)",
               fmt::format("none: θ(q) = 1 − T(q) is the residue (θ = {})", r.id.theta)});
  t.push_back({"learning rate",
               fmt::format("α = ({}/({} + n − 1))^{} for the n-th update of an entry",
                           o.learning_rate_scale, o.learning_rate_scale, o.learning_rate_exponent),
               "none"});
  t.push_back({"exploration",
               fmt::format("ε = {}·{}/({} + n − 1) at the n-th decision at a state",
                           o.epsilon_start, o.epsilon_half_life, o.epsilon_half_life),
               "none (the identification runs the open plant)"});
  const auto stay_events = events_at(q, q.missions_to_stay);
  auto count = [](const std::optional<std::size_t>& v) {
    return v ? fmt::format("{}", *v) : std::string("not reached");
  };
  t.push_back({"samples: missions",
               fmt::format("{} to come within {}% of μ*, {} to stay within ({} learnt)",
                           count(q.missions_to_target), 100.0 * o.target, count(q.missions_to_stay),
                           q.missions),
               fmt::format("{} (identification)", r.id.missions)});
  t.push_back({"samples: events",
               fmt::format("{} to come within, {} to stay within ({} learnt)", count(to_events),
                           count(stay_events), q.events),
               fmt::format("{}", r.id.events)});
  t.push_back({"updates / solves", fmt::format("{} Q updates", q.updates),
               fmt::format("{} linear solves of {} unknowns (both rules)",
                           r.paper_rule.iterations.size() + r.optimal_rule.iterations.size(),
                           r.plant_states)});
  t.push_back({"wall time (s)", fmt::format("{:.3f} (learning)", q.seconds),
               fmt::format("{:.3f} (identification {:.3f} + synthesis {:.3f})",
                           identify_seconds + synth_seconds, identify_seconds, synth_seconds),
               true});
  t.push_back({"μ(initial) of the result",
               fmt::format("{} (gap {:.2f}% to μ*)", f4(ql.mu_initial), 100.0 * q.curve.back().gap),
               fmt::format("{} (optimum; S* {})", f4(opt.mu_initial), f4(star.mu_initial))});
  t.push_back({fmt::format("cumulative performance, {} missions", r.ev.missions),
               f2(ql.stats.cumulative_performance()),
               fmt::format("{} (optimum; S* {})", f2(opt.stats.cumulative_performance()),
                           f2(star.stats.cumulative_performance()))});
  return t;
}

const paper_supervisor& find_key(const std::vector<paper_supervisor>& sups,
                                 const std::string& key) {
  for (const auto& s : sups)
    if (s.key == key) return s;
  throw model_error("paper: no supervisor '" + key + "'");
}

// Conclusions 1-3, on the simulator's run or the test bed's: the optimum's μ against
// everyone's, the paper's rule against the optimum, and the rankings by μ and by cumulative
// performance.
std::vector<std::string> measure_conclusions(const std::vector<paper_supervisor>& sups,
                                             const synthesis_result& paper_rule,
                                             const synthesis_result& optimal_rule,
                                             const identification& id, std::size_t missions,
                                             bool& optimum_is_best) {
  std::vector<std::string> c;
  const paper_supervisor& opt = find_key(sups, "optimal");
  const paper_supervisor& star = find_key(sups, "S*");
  // 1. The optimum's μ against everyone's.
  optimum_is_best = true;
  std::string others;
  for (const auto& s : sups) {
    if (s.key == "optimal") continue;
    if (s.mu_initial > opt.mu_initial + 1e-9) optimum_is_best = false;
    others += fmt::format("{}{} {}", others.empty() ? "" : ", ", s.name, f4(s.mu_initial));
  }
  c.push_back(fmt::format("The exact optimum has the largest μ(initial): {} ({} against {}).",
                          optimum_is_best ? "yes" : "NO", f4(opt.mu_initial), others));
  // 2. The paper's rule.
  std::size_t differ = 0;
  const automaton& g = id.plant;
  for (state_id s = 0; s < g.num_states(); ++s)
    for (auto t = g.offsets()[s]; t < g.offsets()[s + 1]; ++t)
      if (paper_rule.policy.enabled[t] != optimal_rule.policy.enabled[t]) {
        ++differ;
        break;
      }
  const double rule_gap = opt.mu_initial - star.mu_initial;
  c.push_back(
      fmt::format("The paper's rule (S*) {} the optimum at the initial state (μ {} against {}, "
                  "certificate {:.3g}); the two policies differ at {} state{}.",
                  std::abs(rule_gap) <= 1e-9 ? "reaches" : "falls short of", f4(star.mu_initial),
                  f4(opt.mu_initial), paper_rule.certificate, differ, differ == 1 ? "" : "s"));
  // 3. Rankings by μ and by cumulative performance.
  std::vector<const paper_supervisor*> by_mu, by_cum;
  for (const auto& s : sups) {
    by_mu.push_back(&s);
    by_cum.push_back(&s);
  }
  std::stable_sort(by_mu.begin(), by_mu.end(),
                   [](auto* a, auto* b) { return a->mu_initial > b->mu_initial; });
  std::stable_sort(by_cum.begin(), by_cum.end(), [](auto* a, auto* b) {
    return a->stats.cumulative_performance() > b->stats.cumulative_performance();
  });
  // Values equal at the printed precision are joined by "=".
  auto ranking = [](const std::vector<const paper_supervisor*>& v, bool mu) {
    std::string out, last;
    for (auto* s : v) {
      const std::string value = mu ? f4(s->mu_initial) : f2(s->stats.cumulative_performance());
      out += fmt::format("{}{} {}",
                         out.empty()     ? ""
                         : value == last ? " = "
                                         : " > ",
                         s->name, value);
      last = value;
    }
    return out;
  };
  c.push_back("Ranking by μ(initial): " + ranking(by_mu, true) + ".");
  c.push_back(fmt::format("Ranking by cumulative performance over {} missions: {}.", missions,
                          ranking(by_cum, false)));
  std::vector<std::string> swapped;
  for (std::size_t i = 0; i < sups.size(); ++i)
    for (std::size_t j = i + 1; j < sups.size(); ++j) {
      const auto& a = sups[i];
      const auto& b = sups[j];
      const double dm = a.mu_initial - b.mu_initial;
      const double dc = a.stats.cumulative_performance() - b.stats.cumulative_performance();
      if (std::abs(dm) > 1e-9 && std::abs(dc) > 1e-9 && (dm > 0) != (dc > 0))
        swapped.push_back(a.name + "/" + b.name);
    }
  if (swapped.empty()) {
    c.push_back("μ and the cumulative performance rank every pair of supervisors alike.");
  } else {
    std::string list;
    for (const auto& s : swapped) list += (list.empty() ? "" : ", ") + s;
    c.push_back(fmt::format(
        "μ and the cumulative performance disagree on {}: μ discounts per event (θ = {}, a "
        "horizon of about {:.0f} events), the cumulative performance sums per mission, so a "
        "supervisor that ends missions early loses little μ but forgoes rewards within them "
        "(docs/paper.md).",
        list, id.theta, 1.0 / id.theta));
  }
  return c;
}

std::vector<std::string> build_conclusions(paper_result& r) {
  std::vector<std::string> c = measure_conclusions(r.supervisors, r.paper_rule, r.optimal_rule,
                                                   r.id, r.ev.missions, r.optimum_is_best);
  const paper_supervisor& opt = find_supervisor(r, "optimal");
  const paper_supervisor& ql = find_supervisor(r, "Q-learning");
  // 4. Q-learning.
  const qlearning_result& q = r.learning;
  const bool same_space =
      std::abs(r.mu_star_single - r.mu_star) <= 1e-9 * std::max(1.0, std::abs(r.mu_star));
  c.push_back(fmt::format(
      "Q-learning chooses one controllable event per decision; the best such policy has μ {} "
      "against μ* {}{}.",
      f4(r.mu_star_single), f4(r.mu_star),
      same_space ? " (the same optimum: the comparison is on equal terms)"
                 : " (a smaller action space: Q-learning's gaps are measured against μ*, which "
                   "it cannot reach)"));
  if (q.missions_to_target) {
    c.push_back(fmt::format(
        "Q-learning's greedy policy came within {}% of μ* after {} missions ({} events), against "
        "{} identification missions ({} events) for μ-selection{}.",
        100.0 * r.learning_options.target, *q.missions_to_target,
        events_at(q, q.missions_to_target).value_or(0), r.id.missions, r.id.events,
        q.missions_to_stay
            ? fmt::format("; it stays within from {} missions on", *q.missions_to_stay)
            : std::string("; it does not stay within to the end")));
  } else {
    c.push_back(
        fmt::format("Q-learning's greedy policy did not come within {}% of μ* in {} "
                    "missions.",
                    100.0 * r.learning_options.target, q.missions));
  }
  c.push_back(
      fmt::format("After {} missions its greedy policy has μ(initial) {} ({:.2f}% below μ*) and a "
                  "cumulative performance of {} over the {} evaluation missions (the optimum: {}).",
                  q.missions, f4(ql.mu_initial), 100.0 * q.curve.back().gap,
                  f2(ql.stats.cumulative_performance()), r.ev.missions,
                  f2(opt.stats.cumulative_performance())));
  return c;
}

// ---- figures -----------------------------------------------------------------------------

std::string identification_gp(const paper_result& r) {
  std::string s =
      "# Figure 4 of the paper from identification.csv (musel paper): convergence of chosen\n"
      "# event costs. Run in this folder: gnuplot identification.gp\n"
      "if (!exists(\"outfile\")) outfile = \"identification.png\"\n"
      "set terminal pngcairo size 1000,700 font \"Sans,11\"\n"
      "set output outfile\n"
      "set datafile separator \",\"\n"
      "set termoption noenhanced\n"
      "set key below maxcols 2\n"
      "set logscale x\n"
      "set grid\n"
      "set xlabel \"visits of the state, N(q)\"\n"
      "set ylabel \"estimated event cost\"\n";
  s += fmt::format(
      "set title \"Figure 4: convergence of identified event costs\\n({} open-plant "
      "missions, seed {}, theta {})\"\n",
      r.id.missions, r.identify_seed, r.id.theta);
  std::string plot;
  for (const entry_history& h : r.id.history) {
    const std::string state = r.id.plant.state_name(h.state);
    const std::string event = r.id.plant.events().name(h.event);
    plot += fmt::format(
        "{}\"identification.csv\" using 3:((strcol(1) eq {} && strcol(2) eq {}) ? $5 : NaN) "
        "with lines lw 2 title {}",
        plot.empty() ? "plot " : ", \\\n     ", detail::gnuplot_double_quoted(state),
        detail::gnuplot_double_quoted(event),
        detail::gnuplot_double_quoted(fmt::format("{} : {}", state, event)));
  }
  if (plot.empty()) plot = "plot NaN title \"no tracked entries\"";
  return s + plot + "\n";
}

// The terminal and axes of a figure of cumulative performance over missions.
std::string cumulative_axes_gp() {
  return "set terminal pngcairo size 1000,600 font \"Sans,11\"\n"
         "set output outfile\n"
         "set datafile separator \",\"\n"
         "set termoption noenhanced\n"
         "set key left top\n"
         "set grid\n"
         "set xlabel \"mission\"\n"
         "set ylabel \"cumulative performance (sum of chi over the states entered)\"\n";
}

std::string cumulative_gp(const evaluation& ev, const std::vector<paper_supervisor>& sups,
                          const std::string& stem, const std::string& engine) {
  std::string s = fmt::format(
      "# Figure 5 of the paper from {0}.csv (musel paper): cumulative performance of\n"
      "# every supervisor over the same missions{1}. Run in this folder: gnuplot {0}.gp\n"
      "if (!exists(\"outfile\")) outfile = \"{0}.png\"\n",
      stem, engine.empty() ? "" : " (" + engine + ")");
  s += cumulative_axes_gp();
  s += fmt::format(
      "set title \"Figure 5{}: cumulative performance over {} missions (seed {}, common random "
      "numbers)\"\n",
      engine.empty() ? "" : ", " + engine, ev.missions, ev.seed);
  const std::vector<std::string> colours = {"#9400d3", "#009e73", "#56b4e9",
                                            "#e69f00", "#000000", "#d55e00"};
  std::string plot;
  for (std::size_t i = 0; i < sups.size(); ++i) {
    const auto& sup = sups[i];
    std::string title = sup.name;
    if (sup.key == "null") title += " (null supervisor)";
    if (sup.key == "S*") title += " (paper's rule)";
    if (sup.key == "optimal") title += " (exact optimum, dashed)";
    if (sup.key == "Q-learning") title += " (greedy policy after learning)";
    const std::string style = sup.key == "optimal" ? "lw 2 dt 2"
                              : sup.key == "S*"    ? "lw 4"
                                                   : "lw 2";
    plot += fmt::format("{}\"{}.csv\" using 1:{} with lines {} lc rgb \"{}\" title {}",
                        plot.empty() ? "plot " : ", \\\n     ", stem, i + 2, style,
                        colours[i % colours.size()], detail::gnuplot_double_quoted(title));
  }
  return s + plot + "\n";
}

std::string qlearning_gp(const paper_result& r) {
  const paper_supervisor& opt = find_supervisor(r, "optimal");
  const paper_supervisor& null = find_supervisor(r, "null");
  const double n = static_cast<double>(std::max<std::size_t>(r.ev.missions, 1));
  std::string s =
      "# The Q-learning learning curve from qlearning.csv (musel paper). Run in this folder:\n"
      "# gnuplot qlearning.gp\n"
      "if (!exists(\"outfile\")) outfile = \"qlearning.png\"\n"
      "set terminal pngcairo size 1000,800 font \"Sans,11\"\n"
      "set output outfile\n"
      "set datafile separator \",\"\n"
      "set termoption noenhanced\n"
      "set grid\n";
  s += fmt::format("mu_star = {}\nmu_null = {}\nperf_opt = {}\nperf_null = {}\ntarget = {}\n",
                   r.mu_star, null.mu_initial, opt.stats.cumulative_performance() / n,
                   null.stats.cumulative_performance() / n, r.learning_options.target);
  s += fmt::format(
      "set multiplot layout 2,1 title \"Q-learning on the simulated missions (seed {}): greedy "
      "policy against mu-selection\"\n",
      r.learning_seed);
  s += fmt::format("set xrange [{}:{}]\n", r.learning_options.checkpoint_every,
                   std::max(r.learning_options.missions, r.learning_options.checkpoint_every + 1));
  s += "set key right bottom\n"
       "set logscale x\n"
       "set xlabel \"missions learnt (log scale)\"\n"
       "set ylabel \"mu(initial) of the greedy policy\"\n"
       "set yrange [*:mu_star + 0.1 * abs(mu_star)]\n"
       "plot \"qlearning.csv\" using 1:($1 > 0 ? $4 : NaN) with linespoints lw 2 pt 7 ps 0.5 lc "
       "rgb \"#d55e00\" "
       "title \"Q-learning: greedy policy (exact mu, identified costs)\", \\\n"
       "     mu_star with lines lw 2 dt 2 lc rgb \"#000000\" title \"mu* (exact optimum)\", \\\n"
       "     (1 - target) * mu_star with lines lw 1 dt 3 lc rgb \"#000000\" "
       "title sprintf(\"within %g%% of mu*\", 100 * target), \\\n"
       "     mu_null with lines lw 2 lc rgb \"#9400d3\" title \"null supervisor G\"\n"
       "set yrange [*:*]\n"
       "set key left top\n"
       "set ylabel \"mean performance per mission\"\n";
  s += fmt::format(
      "plot \"qlearning.csv\" using 1:($1 > 0 ? $5 : NaN) with lines lw 2 lc rgb \"#d55e00\" "
      "title \"Q-learning while learning (blocks of {} missions, exploring)\", \\\n"
      "     perf_opt with lines lw 2 dt 2 lc rgb \"#000000\" title \"optimum, {} evaluation "
      "missions\", \\\n"
      "     perf_null with lines lw 2 lc rgb \"#9400d3\" title \"null supervisor G, {} evaluation "
      "missions\"\n",
      r.learning_options.checkpoint_every, r.ev.missions, r.ev.missions);
  s += "unset multiplot\n";
  return s;
}

// ---- the report ---------------------------------------------------------------------------

std::string identification_summary(const identification& id, std::uint64_t seed) {
  const std::size_t need = hoeffding_visits(0.02, id.alpha);
  std::size_t below = 0;
  for (state_id q = 0; q < id.plant.num_states(); ++q)
    below += id.visits[q] > 0 && id.visits[q] < need;
  std::string s = fmt::format(
      "{} open-plant missions (seed {}), {} events replayed; {} of {} states visited; fewest "
      "visits {}",
      id.missions, seed, id.events, id.plant.num_states() - id.unvisited.size(),
      id.plant.num_states(), id.min_visits());
  if (id.min_visits()) s += " (" + accuracy_phrase(id) + ")";
  s += fmt::format(
      "; {} visited states below the {} visits that give accuracy 0.02; {} "
      "unmodelled events; {} transitions of visited states never observed",
      below, need, id.unmodelled.size(), id.unobserved);
  if (!id.unvisited.empty()) {
    std::string names;
    for (state_id q : id.unvisited) names += (names.empty() ? "" : ", ") + id.plant.state_name(q);
    s += fmt::format("; unvisited (uniform fallback): {}", names);
  }
  return s + ".";
}

std::string learning_rows_text(const paper_result& r, bool markdown) {
  // A few checkpoints of the curve: roughly 0, 2.5 %, 5 %, 10 %, 25 %, 50 %, 100 %.
  const auto& curve = r.learning.curve;
  std::vector<std::size_t> pick;
  for (double f : {0.0, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0}) {
    const auto k = static_cast<std::size_t>(std::round(f * static_cast<double>(curve.size() - 1)));
    if (pick.empty() || pick.back() != k) pick.push_back(k);
  }
  const std::vector<std::string> header = {"missions",          "events",    "explored",
                                           "μ(initial) greedy", "gap to μ*", "mean performance"};
  std::vector<std::vector<std::string>> rows;
  for (std::size_t k : pick) {
    const auto& c = curve[k];
    rows.push_back({fmt::format("{}", c.missions), fmt::format("{}", c.events),
                    c.missions ? percent(c.exploration) : "-", f4(c.mu_greedy), percent(c.gap),
                    c.missions ? f4(c.mean_performance) : "-"});
  }
  return markdown ? md_table(header, rows) : text_table(header, rows);
}

// Table III's contenders of the report: the pipeline's, with their evaluation rows.
std::vector<paper_supervisor> paper_supervisors(const std::vector<experiment_contender>& cs,
                                                const std::vector<mission_statistics>& rows) {
  std::vector<paper_supervisor> out;
  for (std::size_t i = 0; i < cs.size(); ++i) {
    paper_supervisor s;
    s.key = cs[i].key;
    s.name = rows[i].name;
    s.stats = rows[i];
    s.mu_initial = rows[i].mu_initial.value_or(0.0);
    s.states = cs[i].states;
    s.transitions = cs[i].transitions;
    out.push_back(std::move(s));
  }
  return out;
}

// μ(initial) and cumulative performance of the contenders both engines ran.
std::vector<std::vector<std::string>> engine_comparison_rows(const paper_result& r) {
  std::vector<std::vector<std::string>> rows;
  for (const auto& e : r.enki->supervisors) {
    const paper_supervisor& m = find_supervisor(r, e.key);
    rows.push_back({e.name, f4(m.mu_initial), f4(e.mu_initial),
                    f2(m.stats.cumulative_performance()), f2(e.stats.cumulative_performance()),
                    fmt::format("{}/{}", m.stats.robots_lost, e.stats.robots_lost)});
  }
  return rows;
}

const std::vector<std::string> engine_comparison_header = {
    "supervisor",       "μ(initial), simulator",      "μ(initial), Enki", "cumulative, simulator",
    "cumulative, Enki", "robots lost, simulator/Enki"};

std::string enki_timing_text(const paper_enki_result& e) {
  std::string out;
  for (const testbed_stage& st : e.bed.stages) {
    const fleet_run& f = st.run;
    const std::size_t n = st.stage == "identification" ? e.bed.id.missions : e.bed.ev.missions;
    out += fmt::format(
        "- wall time of the Enki {}{}: {:.2f} s for {} missions ({:.1f} ms each), {} control "
        "steps, {:.0f} s of mission time ({:.0f}× real time), {} round trips with the DCM\n",
        st.stage == "identification" ? "" : "evaluation of ", st.stage, f.seconds, n,
        n ? 1e3 * f.seconds / static_cast<double>(n) : 0.0, f.control_steps, f.simulated_seconds,
        f.seconds > 0 ? f.simulated_seconds / f.seconds : 0.0, f.requests);
  }
  out += fmt::format("- wall time of the test bed in all: {:.2f} s\n", e.bed.seconds);
  return out;
}

std::string enki_report_section(const paper_result& r, bool figures_drawn) {
  const paper_enki_result& e = *r.enki;
  const testbed_result& b = e.bed;
  std::string md = "## On physics: the Enki test bed\n\n";
  md += fmt::format(
      "The experiment again, with the abstract mission simulator replaced by robots in the "
      "Enki 2D physics simulator (arena `{}`; docs/testbed.md in the musel sources): the "
      "continuous control module turns sensor readings into the events of Table I and runs "
      "the behaviour of every decision; the DES control module (`musel serve`'s library, on "
      "loopback TCP) holds the supervisor and decides, every event and decision crossing the "
      "wire as a JSON line. No event probability appears anywhere in the world: Π̃ is "
      "identified from what the robots did. {} robots at once, one TCP session each.\n\n",
      e.arena.generic_string(), e.robots);
  md += "**Identification.** " + identification_summary(b.id, b.identify_seed) +
        " The DCM drew the open plant's decisions uniformly.\n\n";
  md += fmt::format(
      "**Synthesis.** The paper's rule: μ(initial) {} after {} evaluations; the exact optimum: "
      "{} after {} (certificate {:.3g}).\n\n",
      f4(b.paper_rule.mu[b.id.plant.initial()]), b.paper_rule.iterations.size(), f4(e.mu_star),
      b.optimal_rule.iterations.size(), b.optimal_rule.certificate);
  md += fmt::format("**Table III on physics**: {} Enki missions under each supervisor\n\n",
                    b.ev.missions);
  md += md_table(table3_header(b.ev, e.supervisors), table3_rows(e.supervisors)) + "\n";
  md +=
      "Each supervisor was plugged into the running DCM with a `load` request (files in "
      "enki-supervisors/), taken by the robots at their next mission; decisions were drawn by "
      "the closed loop's identified costs (`--decide sample`). All contenders ran the same "
      "missions (common random numbers: mission i's world comes from the seed and i). Data: "
      "[enki-table3.csv](enki-table3.csv).\n\n";
  md += figures_drawn ? "![Figure 5 on physics](enki-cumulative.png)\n\n" : "";
  md += "Data: [enki-cumulative.csv](enki-cumulative.csv).\n\n";
  md += fmt::format(
      "{}The arena and evaluation mission {} under the optimum ({}, {:.0f} s, {} events): the "
      "robot's path in black, the enemy's in red, where events happened as markers.\n\n",
      figures_drawn ? "![The arena](enki-arena.png)\n\n" : "", b.snapshot.index,
      to_string(b.snapshot.outcome), b.snapshot.duration, b.snapshot.events.size());
  md += "**The two engines side by side** (μ from each engine's own identified costs):\n\n";
  md += md_table(engine_comparison_header, engine_comparison_rows(r)) + "\n";
  md += "**Conclusions on physics**\n\n";
  for (const auto& c : e.conclusions) md += fmt::format("- {}\n", c);
  md += "\n**How long it takes** (wall time, not reproducible)\n\n";
  md += enki_timing_text(e) + "\n";
  return md;
}

// The adaptation experiment (docs/adaptation.md, "The experiment").
std::string change_text(const adaptation_experiment_result& a) {
  std::string out;
  for (const auto& [field, factor] : a.change)
    out += fmt::format("{}{} ×{}", out.empty() ? "" : ", ", field, factor);
  return out;
}

std::string swaps_text(const adaptation_experiment_result& a) {
  if (a.swaps.empty()) return "none";
  std::string out;
  for (const adaptation_swap& s : a.swaps)
    out += fmt::format("{}{}", out.empty() ? "" : ", ", s.mission);
  return out;
}

std::string missions_list(const std::vector<std::size_t>& v) {
  if (v.empty()) return "none";
  std::string out;
  for (std::size_t m : v) out += fmt::format("{}{}", out.empty() ? "" : ", ", m);
  return out;
}

std::vector<std::string> adaptation_header(const adaptation_experiment_result& a) {
  return {"contender",
          fmt::format("cumulative after the change ({} missions)", a.missions - a.change_at),
          "per mission", "robots lost after the change",
          fmt::format("cumulative, all {} missions", a.missions)};
}

std::vector<std::vector<std::string>> adaptation_rows(const adaptation_experiment_result& a) {
  std::vector<std::vector<std::string>> rows;
  const double n = static_cast<double>(a.missions - a.change_at);
  for (const adaptation_contender& c : a.contenders)
    rows.push_back({c.name, f2(c.cumulative_after_change), f4(c.cumulative_after_change / n),
                    fmt::format("{}", c.robots_lost_after_change),
                    f2(c.cumulative.empty() ? 0.0 : c.cumulative.back())});
  return rows;
}

std::string delay_text(const adaptation_experiment_result& a) {
  return a.detection_delay ? fmt::format("{} missions", *a.detection_delay)
                           : std::string("none (no redesign after the change)");
}

std::string adaptation_gp(const adaptation_experiment_result& a, const std::string& stem,
                          const std::string& engine) {
  std::string s = fmt::format(
      "# The adaptation experiment from {0}.csv (musel paper): cumulative performance of the\n"
      "# fixed S*, the adaptive DCM, the oracle and the open plant over the same missions; the\n"
      "# change and each swap of the adaptive DCM's supervisor marked. Run in this folder: "
      "gnuplot {0}.gp\n"
      "if (!exists(\"outfile\")) outfile = \"{0}.png\"\n",
      stem);
  s += cumulative_axes_gp();
  s += fmt::format(
      "set title \"Adaptation{}: the world changes after mission {} (seed {}, common random "
      "numbers)\\n{}\"\n",
      engine.empty() ? "" : ", " + engine, a.change_at, a.seed, change_text(a));
  s += fmt::format(
      "set arrow from {0}, graph 0 to {0}, graph 1 nohead lw 2 lc rgb \"#cc0000\"\n"
      "set label \"change\" at {0}, graph 0.5 right offset -0.5,0 textcolor rgb \"#cc0000\"\n",
      a.change_at);
  for (std::size_t i = 0; i < a.swaps.size(); ++i)
    s += fmt::format(
        "set arrow from {0}, graph 0 to {0}, graph 1 nohead lw 1 dt 2 lc rgb \"#009e73\"\n"
        "set label \"swap\" at {0}, graph {1} left offset 0.5,0 textcolor rgb \"#009e73\"\n",
        a.swaps[i].mission, 0.04 + 0.04 * static_cast<double>(i % 4));
  const std::vector<std::string> colours = {"#e69f00", "#009e73", "#000000", "#9400d3"};
  std::string plot;
  for (std::size_t i = 0; i < a.contenders.size(); ++i) {
    const auto& c = a.contenders[i];
    const std::string style = c.key == "oracle"     ? "lw 2 dt 2"
                              : c.key == "adaptive" ? "lw 3"
                                                    : "lw 2";
    plot += fmt::format("{}\"{}.csv\" using 1:{} with lines {} lc rgb \"{}\" title {}",
                        plot.empty() ? "plot " : ", \\\n     ", stem, i + 2, style,
                        colours[i % colours.size()], detail::gnuplot_double_quoted(c.name));
  }
  return s + plot + "\n";
}

// The adaptation experiment's options in the paper's run: the seeds of paper_options (the
// identification before the change seed + 1, after it seed + 3, the stationary run seed + 4).
adaptation_experiment_options adaptation_options_for(const paper_options& o,
                                                     std::size_t identify_missions,
                                                     std::size_t missions, std::size_t stationary) {
  adaptation_experiment_options ao;
  ao.identify_missions = identify_missions;
  ao.identify_seed = o.seed + 1;
  ao.oracle_identify_seed = o.seed + 3;
  ao.missions = missions;
  ao.seed = o.seed;
  ao.identify.theta = o.theta;
  ao.stationary_missions = stationary;
  ao.stationary_seed = o.seed + 4;
  ao.threads = o.threads;
  return ao;
}

// "mission 7" or "missions 7, 9".
std::string missions_phrase(const std::vector<std::size_t>& v) {
  return (v.size() == 1 ? "mission " : "missions ") + missions_list(v);
}

// Which of the learner's two tests moved a state.
const char* test_name(const moved_state& m) {
  return m.against_reference ? "drift test" : "design check";
}

// The adaptation section of one engine: `a` on `world` (a file), its data as stem.csv/.png.
std::string adaptation_report_section(const paper_result& r, const adaptation_experiment_result& a,
                                      const std::filesystem::path& world, const std::string& stem,
                                      bool enki, bool figures_drawn) {
  const adaptation_options& ad = a.adapt;
  const std::size_t after = a.missions - a.change_at;
  std::string md = enki ? "## Adaptation on physics: an arena that changes\n\n"
                        : "## Adaptation: a world that changes\n\n";
  md += fmt::format(
      "On-line adaptation (docs/adaptation.md in the musel sources) on `{}`: {} for missions 0–{}, "
      "then {} from mission {} on. {} missions from seed {}, "
      "every contender over the same ones (common random numbers). **Fixed S\\*** is the "
      "optimum of the costs identified from {} open-plant missions before the change (seed {}), "
      "kept throughout; the **adaptive DCM** starts from it, counts every mission it serves "
      "({}, `decide uniform`, synchronous redesigns) and redesigns when a state fails its "
      "test: the design check (the recent estimate against the costs in force) while the "
      "state's costs are the model's, the drift test (against the first window of visits the "
      "supervisor in force showed) once they are learned (window {} visits, ε = {}, δ = {}, "
      "tested from {} visits, {} tests per window, θ = {}); the **oracle** switches at the change "
      "to the optimum of costs "
      "identified from {} open-plant missions of the changed world (seed {}); G is the open "
      "plant. Under the costs after the change, μ(initial) is {} for fixed S\\* and {} for the "
      "oracle's optimum; the two differ at {} states.\n\n",
      world.generic_string(), enki ? "the arena as written" : "the world of scenario.yaml",
      a.change_at - 1, change_text(a), a.change_at, a.missions, a.seed, a.before.missions,
      r.identify_seed,
      enki ? "Enki robots against DCM servers on loopback TCP, the adaptive DCM's missions one "
             "robot's, in order"
           : "in process",
      ad.window, ad.drift.epsilon, ad.drift.delta, ad.drift.min_visits, ad.drift.tests_per_window,
      ad.theta, a.after.missions, r.identify_seed + 2, f4(a.fixed_mu_after), f4(a.oracle_mu_after),
      a.differing_states);
  md += md_table(adaptation_header(a), adaptation_rows(a)) + "\n";
  md += fmt::format(
      "- **Detection delay**: {} from the change to the first swap (the first mission run "
      "under the redesigned supervisor; the redesign is made when the mission before it ends, "
      "before its reset is answered).\n",
      delay_text(a));
  md += fmt::format("- **Redesigns** (the missions that began under a new supervisor): {}{}.\n",
                    swaps_text(a),
                    a.redesigns_before_change
                        ? fmt::format(" ({} of them before the change)", a.redesigns_before_change)
                        : std::string());
  for (const adaptation_swap& s : a.swaps) {
    std::string moved;
    for (const moved_state& m : s.record.moved)
      moved += fmt::format("{}`{}` ({}: {:.3f} > {:.3f}, {} visits)", moved.empty() ? "" : ", ",
                           a.before.plant.state_name(m.state), test_name(m), m.statistic,
                           m.threshold, m.visits);
    md += fmt::format(
        "  - mission {}: {} moved; μ(initial) under the learned costs {} → {} ({} "
        "evaluations)\n",
        s.mission, moved, f4(s.record.mu_initial_before), f4(s.record.mu_initial_after),
        s.record.evaluations);
  }
  if (!a.failed_swaps.empty())
    md += fmt::format("- Failed redesigns: {} (the supervisor in force stayed).\n",
                      a.failed_swaps.size());
  if (a.stationary_missions > 0)
    md += fmt::format(
        "- **Stationary run** (the scenario without its change, {} missions, seed {}, the "
        "same adaptive DCM): **{} false redesign{}** (by the drift test{}), against a budget of "
        "{:.3f} (Σ α over its {} tests: the bound on the expected number of false redesigns); "
        "and {} correction{} of the model by the design check{} (its costs at a state found "
        "wrong under the supervisor in force; at most once per state, whose costs are learned "
        "then).\n",
        a.stationary_missions, a.stationary_seed, a.false_redesigns.size(),
        a.false_redesigns.size() == 1 ? "" : "s",
        a.false_redesigns.empty() ? "" : ": " + missions_phrase(a.false_redesigns),
        a.stationary_alpha_spent, a.stationary_tests, a.design_corrections.size(),
        a.design_corrections.size() == 1 ? "" : "s",
        a.design_corrections.empty() ? "" : ": " + missions_phrase(a.design_corrections));
  for (const redesign_record& rec : a.stationary_redesigns) {
    std::string moved;
    for (const moved_state& m : rec.moved)
      moved +=
          fmt::format("{}`{}` ({}: {:.3f} > {:.3f}, {} visits; {} in the identification)",
                      moved.empty() ? "" : ", ", a.before.plant.state_name(m.state), test_name(m),
                      m.statistic, m.threshold, m.visits, a.before.visits[m.state]);
    md += fmt::format("  - mission {}: {} moved; μ(initial) under the learned costs {} → {}\n",
                      rec.mission, moved, f4(rec.mu_initial_before), f4(rec.mu_initial_after));
  }
  md += fmt::format(
      "- Over the {} missions after the change the adaptive DCM earned {} against {} for "
      "fixed S\\* and {} for the oracle.\n\n",
      after, f2(a.contender("adaptive").cumulative_after_change),
      f2(a.contender("fixed").cumulative_after_change),
      f2(a.contender("oracle").cumulative_after_change));
  md += figures_drawn ? fmt::format("![Adaptation{}]({}.png)\n\n", enki ? " on physics" : "", stem)
                      : "";
  md += fmt::format(
      "Data: [{0}.csv]({0}.csv) (`mission,fixed,adaptive,oracle,null`: the cumulative "
      "performance after each mission).\n\n",
      stem);
  return md;
}

// Why the published column of Table II is on another scale (the same words in both outputs).
std::string published_scale_note(const paper_result& r) {
  const auto& mu = r.optimal_rule.iterations;
  const double ratio = mu.empty() ? 0.0 : mu.back().mu_initial / published_table2.back();
  return fmt::format(
      "The published column is the paper's, for its own model: its plant, χ and costs were in "
      "its lost figures. This run's μ is about {:.1f} times the published one because the "
      "model differs, not the method: the plant of {} states written in plant.yaml with its χ, "
      "and costs identified from the simulator with θ = {}. μ(q) is the expected sum of χ over "
      "the states a mission visits before it ends (with chance θ at each event), so with θ = "
      "{} it adds up about {:.0f} events' worth of χ: its scale belongs to the model. What "
      "carries over is the shape: the large first step, convergence within a few evaluations, "
      "and the optimum's μ above every other supervisor's.",
      ratio, r.plant_states, r.id.theta, r.id.theta, 1.0 / r.id.theta);
}

std::string build_report(const paper_result& r, const paper_options& o, bool figures_drawn,
                         const std::vector<std::string>& figure_notes) {
  std::string md;
  md += "# μ-selection against Q-learning: the robot of Section V\n\n";
  md += fmt::format(
      "Made by `musel paper --seed {}` from `{}` (plant.yaml, scenario.yaml, spec-s1.yaml, "
      "spec-s2.yaml). Seeds: evaluation {}, identification {}, Q-learning {}. Cost convention: "
      "redistribute (docs/theory.md §3). Everything below except the lines that mention the wall "
      "time is a function of the inputs and the seed. What each part is: docs/paper.md in the "
      "musel sources.\n\n",
      r.seed, r.robot_dir.generic_string(), r.seed, r.identify_seed, r.learning_seed);

  md += "## The plant\n\n";
  md += fmt::format(
      "G = G1 ‖ G2 ‖ G3: **{} states**, {} transitions, {} events ({} controllable); the paper "
      "reports 139 states and 21 events (examples/robot/README.md explains the difference).\n\n",
      r.plant_states, r.plant_transitions, r.plant_events, r.controllable_events);

  md += "## Identification (the paper's Section III and Figure 4)\n\n";
  md += identification_summary(r.id, r.identify_seed) + "\n\n";
  if (!r.id.history.empty()) {
    std::vector<std::vector<std::string>> rows;
    for (const entry_history& h : r.id.history)
      rows.push_back({r.id.plant.state_name(h.state), r.id.plant.events().name(h.event),
                      fmt::format("{}", h.visits.empty() ? 0 : h.visits.back()),
                      h.estimate.empty() ? "-" : f4(h.estimate.back())});
    md += md_table({"state", "event", "visits", "final estimate"}, rows, false) + "\n";
  }
  md += figures_drawn ? "![Figure 4](identification.png)\n\n" : "";
  md +=
      "Data: [identification.csv](identification.csv) (`state,event,visits,step,estimate`); "
      "the identified costs: [costs.csv](costs.csv).\n\n";

  md += "## Table II: μᵏ at the initial state, by iteration\n\n";
  md += md_table(table2_header(), table2_rows(r)) + "\n";
  md += fmt::format(
      "The paper's rule converged: {} ({} evaluations); the exact optimum (policy iteration): "
      "{} ({} evaluations, certificate {:.3g}). Data: [table2.csv](table2.csv).\n\n{}\n\n",
      r.paper_rule.converged ? "yes" : "no", r.paper_rule.iterations.size(),
      r.optimal_rule.converged ? "yes" : "no", r.optimal_rule.iterations.size(),
      r.optimal_rule.certificate, published_scale_note(r));

  md += fmt::format("## Table III: {} missions under each supervisor\n\n", r.ev.missions);
  md += md_table(table3_header(r.ev, r.supervisors), table3_rows(r.supervisors)) + "\n";
  md +=
      "G is the null supervisor (the open plant), S1 and S2 the supcon supervisors of the "
      "paper's written specifications, S* the paper's rule, *optimal* the exact optimum and "
      "*Q-learning* the greedy policy Q-learning ended with. All run the same missions "
      "(common random numbers). Data: [table3.csv](table3.csv).\n\n";
  md += figures_drawn ? "![Figure 5](cumulative.png)\n\n" : "";
  md += "Data: [cumulative.csv](cumulative.csv) (cumulative performance after each mission).\n\n";

  if (r.enki) md += enki_report_section(r, figures_drawn);
  if (r.adaptation)
    md += adaptation_report_section(r, *r.adaptation, r.drift_scenario, "adaptation", false,
                                    figures_drawn);
  if (r.enki && r.enki->adaptation)
    md += adaptation_report_section(r, *r.enki->adaptation, r.enki->arena_drift, "enki-adaptation",
                                    true, figures_drawn);

  const qlearning_options& lo = r.learning_options;
  md += "## Q-learning\n\n";
  md += fmt::format(
      "Tabular Q-learning over (plant state, controllable event) in the same simulator "
      "(docs/learning.md in the musel sources): reward χ(q′) on entering q′, the "
      "continuation discounted by the identified T(q) at every event, one update per decision "
      "(the discounted χ collected since the previous decision plus the discounted best Q "
      "here). {} missions (seed {}); ε = {}·{}/({} + n − 1) at the n-th decision at a state; "
      "α = ({}/({} + n − 1))^{} at the n-th update of an entry; Q starts at {}. Every {} "
      "missions the greedy policy is turned into state feedback and its μ computed exactly "
      "with the identified costs.\n\n",
      lo.missions, r.learning_seed, lo.epsilon_start, lo.epsilon_half_life, lo.epsilon_half_life,
      lo.learning_rate_scale, lo.learning_rate_scale, lo.learning_rate_exponent, lo.initial_q,
      lo.checkpoint_every);
  md += learning_rows_text(r, true) + "\n";
  md += fmt::format(
      "Within {}% of μ* = {}: first after **{}** missions; for good from {} missions on.\n\n",
      100.0 * lo.target, f4(r.mu_star), missions_text(r.learning.missions_to_target),
      missions_text(r.learning.missions_to_stay));
  md += figures_drawn ? "![Q-learning learning curve](qlearning.png)\n\n" : "";
  md +=
      "Data: [qlearning.csv](qlearning.csv) "
      "(`missions,events,exploration,mu_greedy,mean_performance,gap`).\n\n";

  md += "## Table IV, measured: Q-learning beside μ-selection\n\n";
  {
    std::vector<std::vector<std::string>> rows;
    for (const auto& t : r.table4) rows.push_back({t.item, t.q_learning, t.mu_selection});
    md += md_table({"item", "Q-learning", "μ-selection"}, rows, false) + "\n";
  }
  md += "Data: [table4.csv](table4.csv).\n\n";

  md += "## Conclusions on this run\n\n";
  for (const auto& c : r.conclusions) md += fmt::format("- {}\n", c);
  md += "\n";

  if (!figures_drawn) {
    md += "## Figures\n\n";
    for (const auto& n : figure_notes) md += fmt::format("- {}\n", n);
    md += "\n";
  }

  md += "## Files\n\n";
  md += "| file | what it holds |\n| --- | --- |\n";
  const std::vector<std::pair<std::string, std::string>> files = {
      {"report.md", "this report"},
      {"table2.csv", "Table II: `k,paper,optimal`"},
      {"table3.csv", "Table III: `item,<supervisor>...`"},
      {"table4.csv", "Table IV: `item,q_learning,mu_selection`"},
      {"cumulative.csv", "Figure 5: `mission,<supervisor>...`"},
      {"qlearning.csv", "the learning curve"},
      {"identification.csv", "Figure 4: convergence of tracked costs"},
      {"costs.csv", "the identified event costs, `state,event,cost`"},
      {"*.gp", "the gnuplot scripts of the figures (`gnuplot cumulative.gp` redraws one)"},
      {"*.png", "the figures, each beside its CSV"}};
  for (const auto& [f, what] : files) md += fmt::format("| {} | {} |\n", f, what);
  if (r.adaptation)
    md += "| adaptation.csv | the adaptation experiment: `mission,fixed,adaptive,oracle,null` |\n";
  if (r.enki) {
    const std::vector<std::pair<std::string, std::string>> enki_files = {
        {"enki-table3.csv", "Table III on physics"},
        {"enki-cumulative.csv", "Figure 5 on physics"},
        {"enki-costs.csv", "the event costs identified from the Enki missions"},
        {"enki-identification.csv", "convergence of tracked costs on physics"},
        {"enki-traces.txt", "the identification missions' events, one mission per line"},
        {"enki-arena.png", "the arena with a mission's trajectory"},
        {"enki-supervisors/", "S1, S2, S* and the optimum as loaded into the DCM"}};
    if (r.enki->adaptation)
      md += "| enki-adaptation.csv | the adaptation experiment on physics |\n";
    for (const auto& [f, what] : enki_files) md += fmt::format("| {} | {} |\n", f, what);
  }
  md += "\n";

  md += "## Wall time (not reproducible)\n\n";
  for (const auto& t : r.times)
    md += fmt::format("- wall time of {}: {:.3f} s\n", t.stage, t.seconds);
  md += fmt::format("- wall time in all: {:.3f} s on {} thread{}\n", r.seconds, o.threads,
                    o.threads == 1 ? "" : "s");
  return md;
}

}  // namespace

std::string table2_csv(const paper_result& r) {
  std::string out = "k,paper,optimal\n";
  const auto& a = r.paper_rule.iterations;
  const auto& b = r.optimal_rule.iterations;
  for (std::size_t k = 0; k < std::max(a.size(), b.size()); ++k)
    out += fmt::format("{},{},{}\n", k, k < a.size() ? fmt::format("{}", a[k].mu_initial) : "",
                       k < b.size() ? fmt::format("{}", b[k].mu_initial) : "");
  return out;
}

std::string table3_csv(const paper_result& r) {
  return table3_csv(r.supervisors);
}

std::string table3_csv(const std::vector<paper_supervisor>& supervisors) {
  std::vector<std::string> states = {"states"}, transitions = {"transitions"};
  for (const auto& s : supervisors) {
    states.push_back(fmt::format("{}", s.states));
    transitions.push_back(fmt::format("{}", s.transitions));
  }
  return statistics_csv(statistics_of(supervisors), {states, transitions});
}

std::string table4_csv(const paper_result& r) {
  std::string out = "item,q_learning,mu_selection\n";
  for (const auto& t : r.table4)
    out += fmt::format("{},{},{}\n", csv_field(t.item), csv_field(t.q_learning),
                       csv_field(t.mu_selection));
  return out;
}

std::string paper_tables_text(const paper_result& r) {
  std::string s;
  s += fmt::format("plant: {} states, {} transitions, {} events ({} controllable)\n",
                   r.plant_states, r.plant_transitions, r.plant_events, r.controllable_events);
  s += "identification: " + identification_summary(r.id, r.identify_seed) + "\n\n";
  s += "Table II: μ^k at the initial state by iteration\n";
  s += text_table(table2_header(), table2_rows(r));
  s += published_scale_note(r) + "\n\n";
  s +=
      fmt::format("Table III: {} missions per supervisor (common random numbers)\n", r.ev.missions);
  s += text_table(table3_header(r.ev, r.supervisors), table3_rows(r.supervisors)) + "\n";
  s += fmt::format(
      "Q-learning: {} missions, seed {}; within {}% of μ* = {} after {} missions "
      "(for good from {})\n",
      r.learning.missions, r.learning_seed, 100.0 * r.learning_options.target, f4(r.mu_star),
      missions_text(r.learning.missions_to_target), missions_text(r.learning.missions_to_stay));
  s += learning_rows_text(r, false) + "\n";
  s += "Table IV, measured\n";
  {
    std::vector<std::vector<std::string>> rows;
    for (const auto& t : r.table4) rows.push_back({t.item, t.q_learning, t.mu_selection});
    s += text_table({"item", "Q-learning", "μ-selection"}, rows, true) + "\n";
  }
  s += "Conclusions\n";
  for (const auto& c : r.conclusions) s += fmt::format("- {}\n", c);
  if (r.enki) {
    const paper_enki_result& e = *r.enki;
    s += fmt::format("\nOn physics (Enki arena {}, DCM over TCP)\n", e.arena.generic_string());
    s += "identification: " + identification_summary(e.bed.id, e.bed.identify_seed) + "\n";
    s += fmt::format("Table III on physics: {} Enki missions per supervisor\n", e.bed.ev.missions);
    s += text_table(table3_header(e.bed.ev, e.supervisors), table3_rows(e.supervisors)) + "\n";
    s += "The two engines side by side\n";
    s += text_table(engine_comparison_header, engine_comparison_rows(r)) + "\n";
    s += "Conclusions on physics\n";
    for (const auto& c : e.conclusions) s += fmt::format("- {}\n", c);
    s += enki_timing_text(e);
  }
  auto adaptation_text = [&](const adaptation_experiment_result& a,
                             const std::filesystem::path& world, const char* engine) {
    s += fmt::format("\nAdaptation{} ({}: {} after mission {}; {} missions, seed {})\n", engine,
                     world.generic_string(), change_text(a), a.change_at, a.missions, a.seed);
    s += text_table(adaptation_header(a), adaptation_rows(a)) + "\n";
    s += fmt::format("detection delay: {}; redesigns at missions: {}\n", delay_text(a),
                     swaps_text(a));
    if (a.stationary_missions > 0)
      s +=
          fmt::format("stationary run: {} missions, {} false redesigns (budget {:.3f}, {} tests)\n",
                      a.stationary_missions, a.false_redesigns.size(), a.stationary_alpha_spent,
                      a.stationary_tests);
  };
  if (r.adaptation) adaptation_text(*r.adaptation, r.drift_scenario, "");
  if (r.enki && r.enki->adaptation)
    adaptation_text(*r.enki->adaptation, r.enki->arena_drift, " on physics");
  return s;
}

namespace {

// The files a run wrote, listed in OUT/manifest.txt, so that the next run into OUT removes
// what it did not write again (an Enki file after a run without --engine enki), and nothing
// else: a name is removed only if the previous manifest lists it, it is a plain relative
// name inside OUT, and it is a regular file (or a folder it leaves empty).
constexpr std::string_view paper_manifest = "manifest.txt";

void remove_stale_files(const std::filesystem::path& out, const std::vector<std::string>& files,
                        std::vector<std::string>& warnings) {
  namespace fs = std::filesystem;
  const fs::path manifest = out / paper_manifest;
  std::vector<std::string> previous;
  if (std::ifstream in(manifest); in)
    for (std::string line; std::getline(in, line);)
      if (!line.empty() && line.front() != '#') previous.push_back(line);
  const std::set<std::string> now(files.begin(), files.end());
  std::set<fs::path> folders;
  for (const std::string& name : previous) {
    const fs::path rel = fs::path(name).lexically_normal();
    const bool inside = !rel.empty() && rel.is_relative() && *rel.begin() != "..";
    if (!inside || now.count(rel.generic_string())) continue;
    std::error_code ec;
    if (!fs::is_regular_file(fs::symlink_status(out / rel, ec))) continue;
    if (!fs::remove(out / rel, ec) && ec)
      warnings.push_back(fmt::format("could not remove {} of the previous run: {}",
                                     (out / rel).string(), ec.message()));
    if (rel.has_parent_path()) folders.insert(rel.parent_path());
  }
  for (const fs::path& f : folders) {
    std::error_code ec;
    if (fs::is_directory(out / f, ec) && fs::is_empty(out / f, ec)) fs::remove(out / f, ec);
  }
  std::string text =
      "# The files musel paper wrote here; its next run removes those it does not write again.\n";
  for (const std::string& f : files) text += f + "\n";
  write_file_atomically(manifest, text);
}

}  // namespace

paper_result run_paper(const paper_options& o) {
  const auto t_all = clock_type::now();
  std::mutex progress_mutex;
  auto progress = [&](const std::string& stage, std::size_t done = 0, std::size_t total = 0) {
    if (!o.on_progress) return;
    std::lock_guard<std::mutex> lock(progress_mutex);
    o.on_progress(paper_progress{stage, done, total});
  };
  std::mutex times_mutex;
  paper_result r;
  auto timed = [&](const std::string& stage, double seconds) {
    std::lock_guard<std::mutex> lock(times_mutex);
    r.times.push_back({stage, seconds});
  };

  r.seed = o.seed;
  r.identify_seed = o.seed + 1;
  r.learning_seed = o.seed + 2;
  r.robot_dir = o.robot_dir;
  r.learning_options = o.learning;
  r.learning_options.seed = r.learning_seed;
  r.learning_options.on_checkpoint = nullptr;
  validate(r.learning_options);
  if (o.identify_missions == 0 || o.evaluate_missions == 0)
    throw model_error("paper: the identification and the evaluation need at least one mission");

  progress("reading the models");
  auto t0 = clock_type::now();
  const std::filesystem::path dir = o.robot_dir;
  const automaton plant = build_plant(read_model(dir / "plant.yaml"));
  const simulator sim(read_scenario(dir / "scenario.yaml"), plant);
  const automaton spec1 = build_plant(read_model(dir / "spec-s1.yaml"));
  const automaton spec2 = build_plant(read_model(dir / "spec-s2.yaml"));
  std::optional<scenario> drift_world;
  if (o.adaptation) {
    r.drift_scenario = o.drift_scenario.empty() ? dir / "scenario-drift.yaml" : o.drift_scenario;
    drift_world = read_scenario(r.drift_scenario);
    if (!drift_world->change)
      throw model_error(fmt::format(
          "{}: the adaptation experiment needs a scenario with a change after a mission "
          "('change:', docs/scenario-format.md)",
          r.drift_scenario.generic_string()));
  }
  r.plant_states = plant.num_states();
  r.plant_transitions = plant.num_transitions();
  r.plant_events = plant.events().size();
  for (event_id e = 0; e < plant.events().size(); ++e)
    r.controllable_events += plant.events().controllable(e);
  timed("reading the models", seconds_since(t0));

  // The pipeline on the simulator: identification beside supcon, synthesis, the contenders.
  simulator_engine engine(sim);
  experiment_options xo;
  xo.identify_missions = o.identify_missions;
  xo.identify_seed = r.identify_seed;
  xo.identify.theta = o.theta;
  xo.specs = {{"S1", spec1}, {"S2", spec2}};
  xo.evaluate_missions = o.evaluate_missions;
  xo.seed = o.seed;
  xo.threads = o.threads;
  xo.on_progress = [&](const experiment_progress& p) { progress(p.stage, p.done, p.total); };
  experiment_plan plan = plan_experiment(engine, xo);
  r.id = std::move(*plan.id);  // plan.costed is the plant with the costs from here on
  timed("identification", plan.identify_seconds);
  timed("supcon", plan.supcon_seconds);
  const double identify_seconds = plan.identify_seconds;
  const automaton& costed = plan.costed;
  r.paper_rule = std::move(*plan.paper_rule);
  r.optimal_rule = std::move(*plan.optimal_rule);
  t0 = clock_type::now();
  {
    // Q-learning's action space: exactly one controllable event per decision.
    synthesis_options so;
    so.single = true;
    r.mu_star_single = synthesize(costed, so).mu[costed.initial()];
  }
  const double synth_seconds = plan.synthesis_seconds + seconds_since(t0);
  timed("synthesis", synth_seconds);
  r.mu_star = r.optimal_rule.mu[costed.initial()];

  // Table III's first five contenders and Q-learning are independent.
  run_parallel({[&] {
                  progress(fmt::format("Q-learning: {} missions", r.learning_options.missions));
                  qlearning_options lo = r.learning_options;
                  lo.on_checkpoint = [&](const qlearning_checkpoint& c) {
                    progress("Q-learning", c.missions, lo.missions);
                  };
                  r.learning = q_learn(sim, costed, lo, r.mu_star);
                  timed("Q-learning", r.learning.seconds);
                },
                [&] {
                  r.ev = evaluate_plan(engine, plan, xo);
                  timed("evaluation of G, S1, S2, S*, optimal", r.ev.seconds);
                  if (!drift_world) return;
                  progress("the adaptation experiment");
                  const adaptation_experiment_options ao = adaptation_options_for(
                      o, o.identify_missions, 0, o.adaptation_stationary_missions);
                  r.adaptation = run_adaptation_experiment(*drift_world, plant, ao);
                  timed("the adaptation experiment", r.adaptation->seconds);
                }},
               o.threads);

  progress("evaluation: Q-learning's greedy policy");
  {
    evaluation_options eo;
    eo.missions = o.evaluate_missions;
    eo.seed = o.seed;
    const engine_contender q{"Q-learning", supervisor{r.learning.policy}, convention::redistribute};
    evaluation e = engine.evaluate({q}, costed, eo);
    timed("evaluation of Q-learning's greedy policy", e.seconds);
    r.ev.rows.push_back(std::move(e.rows.front()));
    r.ev.runs.push_back(std::move(e.runs.front()));
    r.ev.seconds += e.seconds;
    experiment_contender c;
    c.key = "Q-learning";
    std::tie(c.states, c.transitions) = contender_size(costed, q.sup, q.conv);
    c.contender = q;
    plan.contenders.push_back(std::move(c));
  }
  r.supervisors = paper_supervisors(plan.contenders, r.ev.rows);

  if (o.engine == paper_engine::enki) {
    const auto t = clock_type::now();
    paper_enki_result e;
    e.arena = o.arena.empty() ? dir / "arena.yaml" : o.arena;
    e.robots = std::max<std::size_t>(1, o.threads);
    const arena_scenario world = read_arena_scenario(e.arena);
    testbed_options to;
    to.identify_missions = o.identify_missions;
    to.evaluate_missions = o.evaluate_missions;
    to.seed = o.seed;
    to.theta = o.theta;
    to.robots = e.robots;
    to.snapshot_mission = o.snapshot_mission;
    if (!o.out.empty()) to.supervisor_dir = o.out / "enki-supervisors";
    to.on_progress = [&](const testbed_progress& p) { progress(p.stage, p.done, p.total); };
    if (o.live) {
      to.live = std::make_shared<testbed_live>(*o.live, world);
      to.live->on_attach = o.on_live;
    }
    e.bed = run_testbed(world, plant, plan.supcon[0].supervisor, plan.supcon[1].supervisor, to);
    const automaton& ec = e.bed.id.plant;
    e.supervisors = paper_supervisors(e.bed.contenders, e.bed.ev.rows);
    e.mu_star = e.bed.optimal_rule.mu[ec.initial()];
    e.conclusions = measure_conclusions(e.supervisors, e.bed.paper_rule, e.bed.optimal_rule,
                                        e.bed.id, e.bed.ev.missions, e.optimum_is_best);
    const double bed_seconds = seconds_since(t);  // the adaptation on physics is timed apart
    if (o.adaptation) {
      const auto ta = clock_type::now();
      e.arena_drift = o.arena_drift.empty() ? dir / "arena-drift.yaml" : o.arena_drift;
      const arena_scenario drift_arena = read_arena_scenario(e.arena_drift);
      progress("the adaptation experiment on physics");
      const adaptation_experiment_options ao =
          adaptation_options_for(o, o.enki_adaptation_identify_missions, o.enki_adaptation_missions,
                                 o.enki_adaptation_stationary_missions);
      e.adaptation = run_adaptation_testbed(drift_arena, plant, ao, e.bed.id, e.robots);
      timed("the adaptation experiment on physics", seconds_since(ta));
    }
    if (!o.out.empty())
      for (const std::string& f : e.bed.supervisor_files)
        r.files.push_back(
            std::filesystem::relative(std::filesystem::path(f), o.out).generic_string());
    r.enki = std::move(e);
    timed("the Enki test bed", bed_seconds);
  }

  r.table4 = build_table4(r, identify_seconds, synth_seconds);
  r.conclusions = build_conclusions(r);

  // Files: the CSVs and scripts first, then the figures, then the report that links them.
  bool figures_drawn = false;
  std::vector<std::string> figure_notes;
  if (!o.out.empty()) {
    progress("writing " + o.out.generic_string());
    t0 = clock_type::now();
    std::filesystem::create_directories(o.out);
    auto write = [&](const std::string& name, const std::string& text) {
      write_file_atomically(o.out / name, text);
      r.files.push_back(name);
    };
    write("table2.csv", table2_csv(r));
    write("table3.csv", table3_csv(r));
    write("table4.csv", table4_csv(r));
    write("cumulative.csv", cumulative_csv(r.ev));
    write("qlearning.csv", learning_curve_csv(r.learning));
    write("identification.csv", history_csv(r.id));
    write("costs.csv", to_costs_csv(r.id.plant));
    if (r.adaptation) write("adaptation.csv", adaptation_csv(*r.adaptation));
    std::vector<std::pair<std::string, std::string>> figures = {
        {"identification", identification_gp(r)},
        {"cumulative", cumulative_gp(r.ev, r.supervisors, "cumulative", "")},
        {"qlearning", qlearning_gp(r)}};
    if (r.enki) {
      const testbed_result& b = r.enki->bed;
      write("enki-table3.csv", table3_csv(r.enki->supervisors));
      write("enki-cumulative.csv", cumulative_csv(b.ev));
      write("enki-costs.csv", to_costs_csv(b.id.plant));
      write("enki-identification.csv", history_csv(b.id));
      write("enki-traces.txt",
            fmt::format("# The identification missions of the Enki test bed (musel paper --engine "
                        "enki --seed {}): seed {}, {} missions, open plant, decisions drawn "
                        "uniformly by the DCM. One mission per line (docs/identify.md).\n",
                        r.seed, b.identify_seed, b.identify_traces.size()) +
                to_trace_text(b.identify_traces));
      figures.emplace_back("enki-cumulative", cumulative_gp(b.ev, r.enki->supervisors,
                                                            "enki-cumulative", "Enki test bed"));
      if (r.enki->adaptation) {
        write("enki-adaptation.csv", adaptation_csv(*r.enki->adaptation));
        figures.emplace_back("enki-adaptation", adaptation_gp(*r.enki->adaptation,
                                                              "enki-adaptation", "Enki test bed"));
      }
    }
    if (r.adaptation)
      figures.emplace_back("adaptation", adaptation_gp(*r.adaptation, "adaptation", ""));
    for (const auto& [stem, script] : figures) write(stem + ".gp", script);

    if (o.figures) {
      const auto program = detail::find_program(o.gnuplot);
      if (!program) {
        const std::string w = fmt::format(
            "gnuplot ('{}') was not found on PATH: the figures were not drawn; the CSVs and the "
            "gnuplot scripts are written (scripts/setup.sh installs gnuplot-nox)",
            o.gnuplot);
        r.warnings.push_back(w);
        figure_notes.push_back(w + ".");
      } else {
        progress("figures: gnuplot");
        bool all = true;
        for (const auto& [stem, script] : figures) {
          const std::string png = stem + ".png";
          const std::string tmp = "." + png + ".tmp";
          const auto outcome = detail::run_gnuplot(*program, o.out, stem + ".gp", tmp);
          std::error_code ec;
          if (outcome.ok && std::filesystem::exists(o.out / tmp)) {
            std::filesystem::rename(o.out / tmp, o.out / png, ec);
            if (!ec) {
              r.files.push_back(png);
              continue;
            }
          }
          std::filesystem::remove(o.out / tmp, ec);
          all = false;
          const std::string w =
              fmt::format("gnuplot failed on {}.gp: {}", stem,
                          outcome.message.empty() ? "no figure written" : outcome.message);
          r.warnings.push_back(w);
          figure_notes.push_back(w);
        }
        if (r.enki) {
          try {
            write_snapshot_png(read_arena_scenario(r.enki->arena), r.enki->bed.snapshot,
                               o.out / "enki-arena.png", program->string());
            r.files.push_back("enki-arena.png");
          } catch (const std::exception& ex) {
            all = false;
            r.warnings.push_back(fmt::format("the arena picture was not drawn: {}", ex.what()));
            figure_notes.push_back(r.warnings.back());
          }
        }
        figures_drawn = all;
      }
    } else {
      figure_notes.push_back(
          "Figures were not requested; the CSVs and gnuplot scripts are written.");
    }
    timed("writing the files and figures", seconds_since(t0));
  }

  // Worker threads finish in any order; list the stages in the order they run.
  const std::vector<std::string> order = {"reading the models",
                                          "identification",
                                          "supcon",
                                          "synthesis",
                                          "Q-learning",
                                          "evaluation of G, S1, S2, S*, optimal",
                                          "evaluation of Q-learning's greedy policy",
                                          "the adaptation experiment",
                                          "the Enki test bed",
                                          "the adaptation experiment on physics",
                                          "writing the files and figures"};
  auto rank = [&](const paper_stage_time& t) {
    return std::find(order.begin(), order.end(), t.stage) - order.begin();
  };
  std::stable_sort(r.times.begin(), r.times.end(),
                   [&](const auto& a, const auto& b) { return rank(a) < rank(b); });
  r.seconds = seconds_since(t_all);
  r.report = build_report(r, o, figures_drawn, figure_notes);
  if (!o.out.empty()) {
    write_file_atomically(o.out / "report.md", r.report);
    r.files.insert(r.files.begin(), "report.md");
    r.files.push_back(std::string(paper_manifest));
    remove_stale_files(o.out, r.files, r.warnings);
  }
  return r;
}

}  // namespace musel
