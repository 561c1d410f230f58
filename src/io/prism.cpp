#include "musel/io/prism.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <utility>

#include "musel/error.hpp"
#include "musel/io/model_file.hpp"
#include "musel/measure/measure.hpp"

namespace musel {

namespace {

using row = std::vector<std::pair<state_id, double>>;

// Sorts by target, merges parallel events, drops zero entries and adds the sink.
void finish_row(row& r, state_id sink) {
  std::sort(r.begin(), r.end());
  row merged;
  double sum = 0.0;
  for (const auto& [t, p] : r) {
    if (p <= 0.0) continue;
    sum += p;
    if (!merged.empty() && merged.back().first == t)
      merged.back().second += p;
    else
      merged.emplace_back(t, p);
  }
  const double theta = 1.0 - sum;
  if (theta > 0.0) merged.emplace_back(sink, theta);
  r = std::move(merged);
}

std::string labels(const automaton& g) {
  const std::size_t n = g.num_states();
  std::string out = "0=\"init\" 1=\"sink\" 2=\"good\" 3=\"bad\"\n";
  for (state_id s = 0; s < n; ++s) {
    std::string l;
    if (s == g.initial()) l += " 0";
    if (g.chi(s) > 0) l += " 2";
    if (g.chi(s) < 0) l += " 3";
    if (!l.empty()) out += fmt::format("{}:{}\n", s, l);
  }
  out += fmt::format("{}: 1\n", n);
  return out;
}

void rewards(const automaton& g, prism_model& m) {
  std::string all, pos, neg;
  std::size_t n_all = 0, n_pos = 0, n_neg = 0;
  for (state_id s = 0; s < g.num_states(); ++s) {
    const double x = g.chi(s);
    if (x == 0.0) continue;
    all += fmt::format("{} {}\n", s, x);
    ++n_all;
    if (x > 0) {
      pos += fmt::format("{} {}\n", s, x);
      ++n_pos;
    } else {
      neg += fmt::format("{} {}\n", s, -x);
      ++n_neg;
    }
  }
  const std::size_t states = g.num_states() + 1;
  m.srew = fmt::format("{} {}\n", states, n_all) + all;
  m.srew_positive = fmt::format("{} {}\n", states, n_pos) + pos;
  m.srew_negative = fmt::format("{} {}\n", states, n_neg) + neg;
}

// The PRISM-language text of a model given as rows[state][choice].
std::string language(const automaton& g, bool mdp, const std::vector<std::vector<row>>& rows,
                     const std::vector<double>& reward, double shift) {
  const std::size_t n = g.num_states();
  std::string out = fmt::format(
      "// {} exported by musel: state i of the model is s = i, the sink is s = {}.\n{}\n\n"
      "module {}\n  s : [0..{}] init {};\n",
      g.name().empty() ? "model" : g.name(), n, mdp ? "mdp" : "dtmc", "m", n,
      g.initial() == no_state ? 0 : g.initial());
  for (state_id s = 0; s < n; ++s)
    for (const auto& r : rows[s]) {
      out += fmt::format("  [] s={} -> ", s);
      for (std::size_t k = 0; k < r.size(); ++k)
        out += fmt::format("{}{}:(s'={})", k > 0 ? " + " : "", r[k].second, r[k].first);
      out += ";\n";
    }
  out += fmt::format("  [] s={} -> 1:(s'={});\nendmodule\n\n", n, n);
  if (shift > 0.0)
    out += fmt::format(
        "// The rewards are chi(s) + c*(1 - T(s)) with c = {}, so that none is negative: the "
        "value of a state is mu + c.\n",
        shift);
  out += "rewards \"chi\"\n";
  for (state_id s = 0; s < n; ++s)
    if (reward[s] != 0.0) out += fmt::format("  s={} : {};\n", s, reward[s]);
  out += "endrewards\n\n";
  auto set = [&](auto pred) {
    std::string e;
    for (state_id s = 0; s < n; ++s)
      if (pred(s)) e += fmt::format("{}s={}", e.empty() ? "" : " | ", s);
    return e.empty() ? std::string("false") : e;
  };
  out += fmt::format("label \"sink\" = s={};\n", n);
  out += fmt::format("label \"good\" = {};\n", set([&](state_id s) { return g.chi(s) > 0; }));
  out += fmt::format("label \"bad\" = {};\n", set([&](state_id s) { return g.chi(s) < 0; }));
  return out;
}

std::string action_label(const automaton& g, const std::vector<event_id>& enabled) {
  std::string l = "e_";
  for (std::size_t i = 0; i < enabled.size(); ++i) {
    if (i > 0) l += '_';
    for (char c : g.events().name(enabled[i]))
      l += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  }
  return l;
}

}  // namespace

prism_model to_prism_dtmc(const automaton& g) {
  validate_costs(g);
  prism_model m;
  const std::size_t n = g.num_states();
  const auto sink = static_cast<state_id>(n);
  std::string body;
  row r;
  std::vector<std::vector<row>> rows(n);
  for (state_id s = 0; s < n; ++s) {
    r.clear();
    const auto off = g.offsets();
    for (auto i = off[s]; i < off[s + 1]; ++i)
      r.emplace_back(g.transitions()[i].target, g.costs()[i]);
    finish_row(r, sink);
    for (const auto& [t, p] : r) body += fmt::format("{} {} {}\n", s, t, p);
    m.transitions += r.size();
    rows[s].push_back(r);
  }
  body += fmt::format("{} {} 1\n", sink, sink);
  m.transitions += 1;
  m.states = n + 1;
  m.choices = n + 1;
  m.tra = fmt::format("{} {}\n", m.states, m.transitions) + body;
  m.lab = labels(g);
  rewards(g, m);
  m.language = language(g, false, rows, std::vector<double>(g.chi().begin(), g.chi().end()), 0.0);
  return m;
}

prism_model to_prism_mdp(const automaton& plant, const prism_mdp_options& options) {
  validate_costs(plant);
  prism_model m;
  m.mdp = true;
  const std::size_t n = plant.num_states();
  const auto sink = static_cast<state_id>(n);
  const auto tr = plant.transitions();
  const auto off = plant.offsets();
  const auto cost = plant.costs();
  const event_table& ev = plant.events();
  std::string body;
  row r;
  std::vector<std::size_t> ctrl;
  std::vector<std::vector<row>> rows(n);
  std::vector<state_id> mass_losing;  // states with a choice whose row loses mass T(q)
  for (state_id s = 0; s < n; ++s) {
    ctrl.clear();
    bool has_unc = false;
    double total = 0.0;
    for (auto i = off[s]; i < off[s + 1]; ++i) {
      total += cost[i];
      if (ev.controllable(tr[i].event))
        ctrl.push_back(i);
      else
        has_unc = true;
    }
    const std::size_t k = ctrl.size();
    if (k >= 63 || (std::size_t{1} << k) > options.max_choices)
      throw model_error(fmt::format(
          "state '{}' has {} controllable events: its 2^{} enabled sets exceed the limit of {} "
          "choices (export with --single, or raise the limit)",
          plant.state_name(s), k, k, options.max_choices));
    const bool keep_one = options.single || (!has_unc && !options.allow_deadlock);
    std::size_t choice = 0;
    for (std::uint64_t mask = 0; mask < (std::uint64_t{1} << k); ++mask) {
      const auto bits = static_cast<std::size_t>(__builtin_popcountll(mask));
      if (k > 0 && options.single && bits != 1) continue;
      if (k > 0 && keep_one && bits == 0) continue;
      // The closed-loop row of this enabled set, with apply()'s costs.
      r.clear();
      std::vector<event_id> enabled;
      double enabled_mass = 0.0;
      double disabled_mass = 0.0;
      std::size_t disabled = 0;
      std::size_t j = 0;
      for (auto i = off[s]; i < off[s + 1]; ++i) {
        bool on = true;
        if (j < k && ctrl[j] == i) {
          on = (mask >> j) & 1u;
          if (on) enabled.push_back(tr[i].event);
          ++j;
        }
        if (on) {
          enabled_mass += cost[i];
          r.emplace_back(tr[i].target, cost[i]);
        } else {
          disabled_mass += cost[i];
          ++disabled;
        }
      }
      if (disabled > 0) {
        if (options.conv == convention::redistribute) {
          if (enabled_mass > 0.0)
            for (auto& e : r) e.second *= total / enabled_mass;
          else if (total > 0.0)
            mass_losing.push_back(s);
        } else if (disabled_mass > 0.0) {
          r.emplace_back(s, disabled_mass);
        }
      }
      finish_row(r, sink);
      const std::string label = k == 0 ? "all" : action_label(plant, enabled);
      for (const auto& [t, p] : r) body += fmt::format("{} {} {} {} {}\n", s, choice, t, p, label);
      m.transitions += r.size();
      rows[s].push_back(r);
      ++choice;
    }
    m.choices += choice;
  }
  body += fmt::format("{} 0 {} 1 end\n", sink, sink);
  m.transitions += 1;
  m.choices += 1;
  m.states = n + 1;
  m.tra = fmt::format("{} {} {}\n", m.states, m.choices, m.transitions) + body;
  m.lab = labels(plant);
  rewards(plant, m);
  // PRISM refuses negative state rewards. Every choice keeps its state's mass T(q), so adding
  // c·(1 − T(q)) adds c to every value: V = χ + c(1 − T) + Π(μ + c) = μ + c when V = μ + c.
  const std::vector<double> totals = total_costs(plant);
  double c = 0.0;
  for (state_id s = 0; s < n; ++s)
    if (plant.chi(s) < 0.0) c = std::max(c, -plant.chi(s) / (1.0 - totals[s]));
  std::vector<double> reward(plant.chi().begin(), plant.chi().end());
  if (c > 0.0 && !mass_losing.empty()) {
    m.unshifted_because = fmt::format(
        "state '{}' has a choice that leaves only events of cost 0 enabled: under redistribute "
        "the run ends there with probability 1, not 1 - T(q), so shifting the rewards would "
        "change the values; the rewards stay signed (PRISM refuses them; --convention selfloop "
        "has no such choice)",
        plant.state_name(mass_losing.front()));
    c = 0.0;
  }
  if (c > 0.0) {
    m.reward_shift = c;
    std::string text;
    std::size_t nonzero = 0;
    for (state_id s = 0; s < n; ++s) {
      reward[s] = std::max(0.0, plant.chi(s) + c * (1.0 - totals[s]));  // ≥ 0 up to rounding
      if (reward[s] == 0.0) continue;
      text += fmt::format("{} {}\n", s, reward[s]);
      ++nonzero;
    }
    m.srew = fmt::format("{} {}\n", n + 1, nonzero) + text;
  }
  m.language = language(plant, true, rows, reward, c);
  return m;
}

std::vector<std::filesystem::path> write_prism(const prism_model& m,
                                               const std::filesystem::path& prefix,
                                               bool split_rewards) {
  std::vector<std::filesystem::path> written;
  auto put = [&](const std::string& suffix, const std::string& text) {
    std::filesystem::path p = prefix;
    p += suffix;
    write_file_atomically(p, text);
    written.push_back(p);
  };
  put(".tra", m.tra);
  put(".lab", m.lab);
  put(".srew", m.srew);
  put(m.mdp ? ".nm" : ".pm", m.language);
  if (split_rewards) {
    put(".pos.srew", m.srew_positive);
    put(".neg.srew", m.srew_negative);
  }
  return written;
}

}  // namespace musel
