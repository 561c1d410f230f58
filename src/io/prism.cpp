#include "musel/io/prism.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <functional>
#include <iterator>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string_view>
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

// Text handed to a stream in pieces of about 1 MiB.
class text_out {
 public:
  explicit text_out(std::ostream& os) : os_(os) {}
  template <class... A>
  void format(fmt::format_string<A...> f, A&&... args) {
    fmt::format_to(std::back_inserter(buf_), f, std::forward<A>(args)...);
    if (buf_.size() >= (std::size_t{1} << 20)) flush();
  }
  void put(std::string_view s) { buf_.append(s.data(), s.data() + s.size()); }
  void flush() {
    os_.write(buf_.data(), static_cast<std::streamsize>(buf_.size()));
    buf_.clear();
    if (!os_) throw std::runtime_error("writing the PRISM export failed");
  }
  ~text_out() = default;

 private:
  std::ostream& os_;
  fmt::memory_buffer buf_;
};

std::string action_label(const automaton& g, const std::vector<event_id>& enabled) {
  std::string l = "e_";
  for (std::size_t i = 0; i < enabled.size(); ++i) {
    if (i > 0) l += '_';
    for (char c : g.events().name(enabled[i]))
      l += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  }
  return l;
}

// The rows of the exported model, one state at a time (nothing kept between states): the
// chain's one row per state, or the decision process's one row per choice.
class exporter {
 public:
  exporter(const automaton& g, bool mdp, const prism_mdp_options& options)
      : g_(g), mdp_(mdp), options_(options), sink_(static_cast<state_id>(g.num_states())) {
    validate_costs(g);
    m_.mdp = mdp;
    // A first pass for the counts of the headers, the shift and its obstacle.
    std::vector<state_id> mass_losing;
    for (state_id s = 0; s < g.num_states(); ++s) {
      std::size_t choices = 0;
      for_each_choice(
          s,
          [&](const row& r, const std::string&) {
            m_.transitions += r.size();
            ++choices;
          },
          &mass_losing);
      m_.choices += choices;
    }
    m_.transitions += 1;
    m_.choices += 1;
    m_.states = g.num_states() + 1;
    reward_.assign(g.chi().begin(), g.chi().end());
    if (!mdp) return;
    // PRISM refuses negative state rewards. Every choice keeps its state's mass T(q), so adding
    // c·(1 − T(q)) adds c to every value: V = χ + c(1 − T) + Π(μ + c) = μ + c when V = μ + c.
    const std::vector<double> totals = total_costs(g);
    double c = 0.0;
    for (state_id s = 0; s < g.num_states(); ++s)
      if (g.chi(s) < 0.0) c = std::max(c, -g.chi(s) / (1.0 - totals[s]));
    if (c > 0.0 && !mass_losing.empty()) {
      m_.unshifted_because = fmt::format(
          "state '{}' has a choice that leaves only events of cost 0 enabled: under redistribute "
          "the run ends there with probability 1, not 1 - T(q), so shifting the rewards would "
          "change the values; the rewards stay signed (PRISM refuses them; --convention selfloop "
          "has no such choice)",
          g.state_name(mass_losing.front()));
      c = 0.0;
    }
    if (c > 0.0) {
      m_.reward_shift = c;
      for (state_id s = 0; s < g.num_states(); ++s)
        reward_[s] = std::max(0.0, g.chi(s) + c * (1.0 - totals[s]));  // ≥ 0 up to rounding
    }
  }

  const prism_model& summary() const { return m_; }

  void tra(std::ostream& os) {
    text_out out(os);
    if (mdp_)
      out.format("{} {} {}\n", m_.states, m_.choices, m_.transitions);
    else
      out.format("{} {}\n", m_.states, m_.transitions);
    for (state_id s = 0; s < g_.num_states(); ++s) {
      std::size_t choice = 0;
      for_each_choice(s, [&](const row& r, const std::string& label) {
        for (const auto& [t, p] : r) {
          if (mdp_)
            out.format("{} {} {} {} {}\n", s, choice, t, p, label);
          else
            out.format("{} {} {}\n", s, t, p);
        }
        ++choice;
      });
    }
    if (mdp_)
      out.format("{} 0 {} 1 end\n", sink_, sink_);
    else
      out.format("{} {} 1\n", sink_, sink_);
    out.flush();
  }

  void lab(std::ostream& os) const {
    text_out out(os);
    out.put("0=\"init\" 1=\"sink\" 2=\"good\" 3=\"bad\"\n");
    for (state_id s = 0; s < g_.num_states(); ++s) {
      if (s != g_.initial() && g_.chi(s) == 0) continue;
      out.format("{}:{}{}{}\n", s, s == g_.initial() ? " 0" : "", g_.chi(s) > 0 ? " 2" : "",
                 g_.chi(s) < 0 ? " 3" : "");
    }
    out.format("{}: 1\n", sink_);
    out.flush();
  }

  // The state rewards: χ (or the shifted ones) when sign is 0, max(±χ, 0) for sign ±1.
  void srew(std::ostream& os, int sign) const {
    auto value = [&](state_id s) {
      if (sign == 0) return reward_[s];
      const double x = g_.chi(s);
      return sign > 0 ? (x > 0 ? x : 0.0) : (x < 0 ? -x : 0.0);
    };
    std::size_t nonzero = 0;
    for (state_id s = 0; s < g_.num_states(); ++s) nonzero += value(s) != 0.0;
    text_out out(os);
    out.format("{} {}\n", m_.states, nonzero);
    for (state_id s = 0; s < g_.num_states(); ++s)
      if (value(s) != 0.0) out.format("{} {}\n", s, value(s));
    out.flush();
  }

  // The same model in the PRISM language.
  void language(std::ostream& os) {
    const std::size_t n = g_.num_states();
    text_out out(os);
    out.format(
        "// {} exported by musel: state i of the model is s = i, the sink is s = {}.\n{}\n\n"
        "module {}\n  s : [0..{}] init {};\n",
        g_.name().empty() ? "model" : g_.name(), n, mdp_ ? "mdp" : "dtmc", "m", n,
        g_.initial() == no_state ? 0 : g_.initial());
    for (state_id s = 0; s < n; ++s)
      for_each_choice(s, [&](const row& r, const std::string&) {
        out.format("  [] s={} -> ", s);
        for (std::size_t k = 0; k < r.size(); ++k)
          out.format("{}{}:(s'={})", k > 0 ? " + " : "", r[k].second, r[k].first);
        out.put(";\n");
      });
    out.format("  [] s={} -> 1:(s'={});\nendmodule\n\n", n, n);
    if (m_.reward_shift > 0.0)
      out.format(
          "// The rewards are chi(s) + c*(1 - T(s)) with c = {}, so that none is negative: the "
          "value of a state is mu + c.\n",
          m_.reward_shift);
    out.put("rewards \"chi\"\n");
    for (state_id s = 0; s < n; ++s)
      if (reward_[s] != 0.0) out.format("  s={} : {};\n", s, reward_[s]);
    out.put("endrewards\n\n");
    auto set = [&](auto pred) {
      bool any = false;
      for (state_id s = 0; s < n; ++s) {
        if (!pred(s)) continue;
        out.format("{}s={}", any ? " | " : "", s);
        any = true;
      }
      if (!any) out.put("false");
    };
    out.format("label \"sink\" = s={};\n", n);
    out.put("label \"good\" = ");
    set([&](state_id s) { return g_.chi(s) > 0; });
    out.put(";\nlabel \"bad\" = ");
    set([&](state_id s) { return g_.chi(s) < 0; });
    out.put(";\n");
    out.flush();
  }

 private:
  // Calls f(row, label) for each choice of state s, in choice order.
  template <class F>
  void for_each_choice(state_id s, F&& f, std::vector<state_id>* mass_losing = nullptr) {
    const auto tr = g_.transitions();
    const auto off = g_.offsets();
    const auto cost = g_.costs();
    if (!mdp_) {
      r_.clear();
      for (auto i = off[s]; i < off[s + 1]; ++i) r_.emplace_back(tr[i].target, cost[i]);
      finish_row(r_, sink_);
      f(r_, no_label_);
      return;
    }
    const event_table& ev = g_.events();
    ctrl_.clear();
    bool has_unc = false;
    double total = 0.0;
    for (auto i = off[s]; i < off[s + 1]; ++i) {
      total += cost[i];
      if (ev.controllable(tr[i].event))
        ctrl_.push_back(i);
      else
        has_unc = true;
    }
    const std::size_t k = ctrl_.size();
    if (k >= 63 || (std::size_t{1} << k) > options_.max_choices)
      throw model_error(fmt::format(
          "state '{}' has {} controllable events: its 2^{} enabled sets exceed the limit of {} "
          "choices (export with --single, or raise the limit)",
          g_.state_name(s), k, k, options_.max_choices));
    const bool keep_one = options_.single || (!has_unc && !options_.allow_deadlock);
    bool lost = false;
    for (std::uint64_t mask = 0; mask < (std::uint64_t{1} << k); ++mask) {
      const auto bits = static_cast<std::size_t>(__builtin_popcountll(mask));
      if (k > 0 && options_.single && bits != 1) continue;
      if (k > 0 && keep_one && bits == 0) continue;
      // The closed-loop row of this enabled set, with apply()'s costs.
      r_.clear();
      enabled_.clear();
      double enabled_mass = 0.0;
      double disabled_mass = 0.0;
      std::size_t disabled = 0;
      std::size_t j = 0;
      for (auto i = off[s]; i < off[s + 1]; ++i) {
        bool on = true;
        if (j < k && ctrl_[j] == i) {
          on = (mask >> j) & 1u;
          if (on) enabled_.push_back(tr[i].event);
          ++j;
        }
        if (on) {
          enabled_mass += cost[i];
          r_.emplace_back(tr[i].target, cost[i]);
        } else {
          disabled_mass += cost[i];
          ++disabled;
        }
      }
      if (disabled > 0) {
        if (options_.conv == convention::redistribute) {
          if (enabled_mass > 0.0)
            for (auto& e : r_) e.second *= total / enabled_mass;
          else if (total > 0.0)
            lost = true;
        } else if (disabled_mass > 0.0) {
          r_.emplace_back(s, disabled_mass);
        }
      }
      finish_row(r_, sink_);
      f(r_, k == 0 ? all_label_ : action_label(g_, enabled_));
    }
    if (lost && mass_losing) mass_losing->push_back(s);
  }

  const automaton& g_;
  bool mdp_;
  prism_mdp_options options_;
  state_id sink_;
  prism_model m_;
  std::vector<double> reward_;
  row r_;
  std::vector<std::size_t> ctrl_;
  std::vector<event_id> enabled_;
  const std::string no_label_, all_label_ = "all";
};

std::string text_of(const std::function<void(std::ostream&)>& write) {
  std::ostringstream os;
  write(os);
  return std::move(os).str();
}

prism_model to_text(exporter& x) {
  prism_model m = x.summary();
  m.tra = text_of([&](std::ostream& os) { x.tra(os); });
  m.lab = text_of([&](std::ostream& os) { x.lab(os); });
  m.srew = text_of([&](std::ostream& os) { x.srew(os, 0); });
  m.srew_positive = text_of([&](std::ostream& os) { x.srew(os, 1); });
  m.srew_negative = text_of([&](std::ostream& os) { x.srew(os, -1); });
  m.language = text_of([&](std::ostream& os) { x.language(os); });
  return m;
}

prism_model write_files(exporter& x, const std::filesystem::path& prefix, bool split_rewards,
                        std::vector<std::filesystem::path>* written) {
  auto put = [&](const std::string& suffix, const std::function<void(std::ostream&)>& write) {
    std::filesystem::path p = prefix;
    p += suffix;
    write_file_atomically(p, write);
    if (written) written->push_back(p);
  };
  put(".tra", [&](std::ostream& os) { x.tra(os); });
  put(".lab", [&](std::ostream& os) { x.lab(os); });
  put(".srew", [&](std::ostream& os) { x.srew(os, 0); });
  put(x.summary().mdp ? ".nm" : ".pm", [&](std::ostream& os) { x.language(os); });
  if (split_rewards) {
    put(".pos.srew", [&](std::ostream& os) { x.srew(os, 1); });
    put(".neg.srew", [&](std::ostream& os) { x.srew(os, -1); });
  }
  return x.summary();
}

}  // namespace

prism_model to_prism_dtmc(const automaton& g) {
  exporter x(g, false, {});
  return to_text(x);
}

prism_model to_prism_mdp(const automaton& plant, const prism_mdp_options& options) {
  exporter x(plant, true, options);
  return to_text(x);
}

prism_model write_prism_dtmc(const automaton& g, const std::filesystem::path& prefix,
                             bool split_rewards, std::vector<std::filesystem::path>* written) {
  exporter x(g, false, {});
  return write_files(x, prefix, split_rewards, written);
}

prism_model write_prism_mdp(const automaton& plant, const prism_mdp_options& options,
                            const std::filesystem::path& prefix, bool split_rewards,
                            std::vector<std::filesystem::path>* written) {
  exporter x(plant, true, options);
  return write_files(x, prefix, split_rewards, written);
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
