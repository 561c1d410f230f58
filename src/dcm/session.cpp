// The DCM's session logic: supervisors compiled against the plant once, then per request a
// hash lookup of the event, one CSR row scan and at most one random draw.
#include "musel/dcm/session.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>

#include "learner.hpp"
#include "musel/dcm/journal.hpp"
#include "musel/error.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/measure/measure.hpp"
#include "musel/policy/policy.hpp"
#include "util/random.hpp"
#include "util/timer.hpp"

namespace musel {

namespace {
// The non-adaptive DCM's journal record: a loaded supervisor (meta JSON, then its text). Type
// 4, after the learner's 1 to 3 (docs/adaptation.md, "The journal").
constexpr std::uint8_t loaded_record = 4;
}  // namespace

namespace detail {

struct dcm_supervisor {
  enum class kind { open, feedback, automaton };
  kind k = kind::open;
  std::string name;
  std::uint64_t generation = 0;
  std::vector<unsigned char> enabled;  // feedback: per plant transition
  automaton sup;                       // automaton: the supervisor
  std::vector<event_id> to_sup;        // automaton: plant event -> its event, or none
  static constexpr event_id none = std::numeric_limits<event_id>::max();
  // For decide_mode::best: μ of the closed loop, by plant state (open, feedback) or by
  // closed-loop state, found from (plant state, supervisor state) through loop_state.
  std::vector<double> mu;
  std::unordered_map<std::uint64_t, state_id> loop_state;

  static std::uint64_t key(state_id p, state_id s) { return (std::uint64_t{p} << 32) | s; }
};

}  // namespace detail

using detail::dcm_supervisor;

std::string to_string(decide_mode m) {
  switch (m) {
    case decide_mode::sample:
      return "sample";
    case decide_mode::uniform:
      return "uniform";
    case decide_mode::best:
      return "best";
  }
  return "?";
}

decide_mode parse_decide_mode(const std::string& name) {
  if (name == "sample") return decide_mode::sample;
  if (name == "uniform") return decide_mode::uniform;
  if (name == "best") return decide_mode::best;
  throw model_error(fmt::format("unknown decision mode {}{} (sample, uniform or best)",
                                quote_for_message(name),
                                did_you_mean(name, {"sample", "uniform", "best"})));
}

std::string_view to_string(dcm_error e) {
  switch (e) {
    case dcm_error::none:
      return "";
    case dcm_error::parse_error:
      return "parse_error";
    case dcm_error::not_an_object:
      return "not_an_object";
    case dcm_error::unknown_type:
      return "unknown_type";
    case dcm_error::missing_field:
      return "missing_field";
    case dcm_error::bad_field:
      return "bad_field";
    case dcm_error::unknown_event:
      return "unknown_event";
    case dcm_error::impossible_event:
      return "impossible_event";
    case dcm_error::disabled_event:
      return "disabled_event";
    case dcm_error::bad_offer:
      return "bad_offer";
    case dcm_error::line_too_long:
      return "line_too_long";
    case dcm_error::load_failed:
      return "load_failed";
    case dcm_error::server_full:
      return "server_full";
    case dcm_error::not_adaptive:
      return "not_adaptive";
    case dcm_error::unauthorized:
      return "unauthorized";
    case dcm_error::forbidden:
      return "forbidden";
    case dcm_error::timeout:
      return "timeout";
    case dcm_error::shutting_down:
      return "shutting_down";
  }
  return "?";
}

// ---------------------------------------------------------------------------------------------
// dcm

dcm::dcm(dcm_server_config config)
    : plant_(std::move(config.plant)),
      model_name_(config.model_name.empty() ? plant_.name() : std::move(config.model_name)),
      decide_(config.decide),
      conv_(config.conv),
      started_(std::chrono::steady_clock::now()) {
  if (plant_.initial() == no_state)
    throw model_error("the plant has no initial state, so there is nothing to serve");
  if (decide_ != decide_mode::uniform) {
    if (!plant_.has_costs())
      throw model_error(fmt::format(
          "--decide {} needs event costs and the plant has none: give them with --costs "
          "COSTS.csv, or decide with --decide uniform",
          to_string(decide_)));
    validate_costs(plant_);
  }
  const event_table& events = plant_.events();
  controllable_.assign(events.size(), 0);
  in_plant_.assign(events.size(), 0);
  for (event_id e : plant_.alphabet()) {
    in_plant_[e] = 1;
    event_names_.push_back(events.name(e));
    if (events.controllable(e)) {
      controllable_[e] = 1;
      controllable_names_.push_back(events.name(e));
    }
  }
  decided_ = std::make_unique<std::atomic<std::uint64_t>[]>(events.size());
  std::optional<state_feedback> policy;
  if (config.adapt) {
    if (!plant_.has_costs())
      throw model_error(
          "--adapt needs the event costs in force (the supervisor's design costs): give --costs");
    if (config.initial_supervisor) {
      const auto* f = std::get_if<state_feedback>(&*config.initial_supervisor);
      if (!f)
        throw model_error(
            "--adapt redesigns state-feedback supervisors: give a policy JSON from musel "
            "synthesize --json (or no --supervisor: the open plant), not a supervisor automaton");
      policy = *f;
    }
  }
  if (config.live) live_ = std::make_unique<dcm_live>(plant_, started_);
  auto first = compile(std::move(config.initial_supervisor), std::move(config.supervisor_name));
  std::const_pointer_cast<dcm_supervisor>(first)->generation = generation_ = 1;
  current_ = std::move(first);
  if (config.adapt) {
    if (config.adapt->state_dir.empty()) config.adapt->state_dir = config.state_dir;
    learner_ =
        std::make_unique<detail::dcm_learner>(*this, std::move(*config.adapt), std::move(policy));
  } else if (!config.state_dir.empty()) {
    journal_ =
        std::make_unique<journal>(config.state_dir, model_identity(plant_, model_name_),
                                  [this](std::uint8_t type, std::span<const std::byte> payload) {
                                    if (type == loaded_record) replay_load(payload);
                                  });
  }
}

dcm::~dcm() = default;

void dcm::replay_load(std::span<const std::byte> payload) {
  std::uint32_t size = 0;
  if (payload.size() < 4) throw model_error("journal: a load record is truncated");
  std::memcpy(&size, payload.data(), 4);
  if (4 + std::size_t{size} > payload.size())
    throw model_error("journal: a load record is truncated");
  const auto meta = nlohmann::json::parse(
      std::string_view(reinterpret_cast<const char*>(payload.data()) + 4, size), nullptr, false);
  if (!meta.is_object() || !meta.contains("generation") || !meta.contains("name"))
    throw model_error("journal: a load record has no generation and name");
  const std::string text(reinterpret_cast<const char*>(payload.data()) + 4 + size,
                         payload.size() - 4 - size);
  supervisor s = parse_supervisor(plant_, text, "the journal's supervisor");
  publish(compile(std::move(s), meta["name"].get<std::string>()),
          meta["generation"].get<std::uint64_t>());
}

adaptation_status dcm::adaptation() const {
  if (!learner_) throw model_error("this DCM does not adapt (start it with --adapt)");
  return learner_->status();
}

void dcm::hold_adaptation(bool held) {
  if (!learner_) throw model_error("this DCM does not adapt (start it with --adapt)");
  learner_->hold(held);
}

dcm_supervisor_info dcm::supervisor_in_force() const {
  auto c = current();
  dcm_supervisor_info r{c->name, c->generation, std::nullopt};
  if (c->k == dcm_supervisor::kind::feedback)
    r.sup = state_feedback{std::vector<bool>(c->enabled.begin(), c->enabled.end())};
  else if (c->k == dcm_supervisor::kind::automaton)
    r.sup = c->sup;
  return r;
}

void dcm::redesign() {
  if (!learner_) throw model_error("this DCM does not adapt (start it with --adapt)");
  learner_->request_redesign();
}

std::uint64_t dcm::publish(std::shared_ptr<const dcm_supervisor> c, std::uint64_t generation) {
  auto m = std::const_pointer_cast<dcm_supervisor>(std::move(c));
  std::lock_guard lock(mutex_);
  generation_ = generation != 0 ? generation : generation_ + 1;
  m->generation = generation_;
  current_ = std::move(m);
  return generation_;
}

std::shared_ptr<const dcm_supervisor> dcm::compile(std::optional<supervisor> s, std::string name,
                                                   std::span<const double> costs) const {
  auto c = std::make_shared<dcm_supervisor>();
  c->name = std::move(name);
  const bool best = decide_ == decide_mode::best;
  std::optional<automaton> recosted;
  if (best && !costs.empty()) {
    recosted = plant_;
    recosted->set_costs(std::vector<double>(costs.begin(), costs.end()));
  }
  const automaton& solved = recosted ? *recosted : plant_;
  auto solve = [&](const closed_loop& cl) {
    measure_result m = measure(cl.loop);
    if (m.report.status != solve_status::converged)
      throw model_error(fmt::format("the measure of the closed loop{} did not converge",
                                    c->name.empty() ? "" : " of '" + c->name + "'"));
    c->mu = std::move(m.mu);
  };
  if (!s) {
    c->k = dcm_supervisor::kind::open;
    if (best) solve(apply(solved, permissive(plant_), conv_));
    return c;
  }
  if (auto* f = std::get_if<state_feedback>(&*s)) {
    validate(plant_, *f);
    c->k = dcm_supervisor::kind::feedback;
    c->enabled.assign(f->enabled.begin(), f->enabled.end());
    if (best) solve(apply(solved, *f, conv_));
    return c;
  }
  c->k = dcm_supervisor::kind::automaton;
  c->sup = std::move(std::get<automaton>(*s));
  // apply() checks what a session relies on: the supervisor's events are the plant's, it has
  // an initial state, and it never disables an uncontrollable event in the reachable
  // product. Without costs it is given a cost-free copy of the plant, just to check.
  closed_loop cl;
  if (plant_.has_costs()) {
    cl = apply(plant_, c->sup, conv_);
  } else {
    automaton free = plant_;
    free.set_costs(std::vector<double>(free.num_transitions(), 0.0));
    cl = apply(free, c->sup, conv_);
  }
  const event_table& pev = plant_.events();
  c->to_sup.assign(pev.size(), dcm_supervisor::none);
  for (event_id se : c->sup.alphabet()) c->to_sup[*pev.find(c->sup.events().name(se))] = se;
  if (best) {
    solve(cl);
    // Walk the closed loop beside the supervisor to learn which pair each state stands for.
    std::vector<state_id> sup_of(cl.loop.num_states(), no_state);
    std::vector<state_id> stack{cl.loop.initial()};
    sup_of[cl.loop.initial()] = c->sup.initial();
    while (!stack.empty()) {
      const state_id x = stack.back();
      stack.pop_back();
      c->loop_state.emplace(dcm_supervisor::key(cl.plant_state[x], sup_of[x]), x);
      const auto off = cl.loop.offsets();
      for (auto i = off[x]; i < off[x + 1]; ++i) {
        if (cl.plant_transition[i] == automaton::npos) continue;  // selfloop's waiting mass
        const transition& t = cl.loop.transitions()[i];
        if (sup_of[t.target] != no_state) continue;
        const event_id se = c->to_sup[t.event];
        sup_of[t.target] = se == dcm_supervisor::none ? sup_of[x] : c->sup.next(sup_of[x], se);
        stack.push_back(t.target);
      }
    }
  }
  return c;
}

std::uint64_t dcm::set_supervisor(std::optional<supervisor> s, std::string name) {
  if (learner_)
    throw model_error(
        "this DCM adapts (--adapt) and designs its own supervisors; restart it to change them");
  std::string text;
  if (journal_) {
    if (!s)
      text = state_feedback_json(plant_, permissive(plant_));
    else if (const auto* f = std::get_if<state_feedback>(&*s))
      text = state_feedback_json(plant_, *f);
    else
      text = to_yaml(std::get<automaton>(*s));
  }
  auto compiled = compile(std::move(s), name);
  // One load at a time past this point: the journal's order is the generations' order.
  std::lock_guard serial(load_mutex_);
  if (journal_) {
    const std::string meta =
        nlohmann::json{{"name", name}, {"generation", generation() + 1}}.dump();
    std::vector<std::byte> payload(4 + meta.size() + text.size());
    const auto size = static_cast<std::uint32_t>(meta.size());
    std::memcpy(payload.data(), &size, 4);
    std::memcpy(payload.data() + 4, meta.data(), meta.size());
    std::memcpy(payload.data() + 4 + meta.size(), text.data(), text.size());
    journal_->append(loaded_record, payload);
    if (const std::error_code ec = journal_->sync())
      throw model_error(fmt::format("it could not be kept in {} ({}), so it was not loaded",
                                    journal_->file().string(), ec.message()));
  }
  return publish(std::move(compiled));
}

std::uint64_t dcm::load_supervisor(const std::filesystem::path& file) {
  if (learner_)
    throw model_error(
        "this DCM adapts (--adapt) and designs its own supervisors; restart it to change them");
  supervisor s = read_supervisor(plant_, file);
  std::string name = file.stem().string();
  if (const auto* a = std::get_if<automaton>(&s); a && !a->name().empty()) name = a->name();
  return set_supervisor(std::move(s), std::move(name));
}

std::shared_ptr<const dcm_supervisor> dcm::current() const {
  std::lock_guard lock(mutex_);
  return current_;
}

std::string dcm::supervisor_name() const {
  return current()->name;
}

std::uint64_t dcm::generation() const {
  std::lock_guard lock(mutex_);
  return generation_;
}

namespace {
std::vector<std::pair<std::string, std::uint64_t>> decided_list(
    const automaton& plant, const std::vector<unsigned char>& controllable, auto&& count_of) {
  std::vector<std::pair<std::string, std::uint64_t>> out;
  for (event_id e = 0; e < controllable.size(); ++e)
    if (controllable[e]) out.emplace_back(plant.events().name(e), count_of(e));
  return out;
}
}  // namespace

dcm_stats dcm::stats() const {
  dcm_stats s;
  s.sessions_open = sessions_open_.load(std::memory_order_relaxed);
  s.sessions_total = sessions_total_.load(std::memory_order_relaxed);
  s.counts.events = events_.load(std::memory_order_relaxed);
  s.counts.decisions = decisions_.load(std::memory_order_relaxed);
  s.counts.errors = errors_.load(std::memory_order_relaxed);
  s.counts.resets = resets_.load(std::memory_order_relaxed);
  s.counts.decided = decided_list(plant_, controllable_, [&](event_id e) {
    return decided_[e].load(std::memory_order_relaxed);
  });
  s.uptime_seconds = detail::seconds_since(started_);
  auto c = current();
  s.supervisor = c->name;
  s.generation = c->generation;
  return s;
}

// ---------------------------------------------------------------------------------------------
// dcm_session

dcm_session::dcm_session(dcm& d)
    : dcm_(d),
      id_(d.sessions_total_.fetch_add(1, std::memory_order_relaxed) + 1),
      decided_(d.plant_.events().size(), 0) {
  d.sessions_open_.fetch_add(1, std::memory_order_relaxed);
  const std::size_t width = d.controllable_names_.size();
  enabled_.reserve(width);
  enabled_index_.reserve(width);
  offer_.reserve(width);
  candidates_.reserve(width);
  weights_.reserve(width);
  sup_ = d.current();
  rng_.seed(0);
  enter(d.plant_.initial(),
        sup_->k == dcm_supervisor::kind::automaton ? sup_->sup.initial() : no_state);
  last_.decision = choose();  // as reset(0) would, uncounted: nobody asked yet
  if (d.live_) {
    live_ = d.live_->open(id_);
    publish_live(std::nullopt);
  }
}

void dcm_session::publish_live(std::optional<std::size_t> transition) {
  dcm_.live_->update(*live_, plant_state_, supervisor_state(), enabled_, last_.decision,
                     sup_->generation, transition);
}

void dcm_session::set_robot(std::string name) {
  if (live_) dcm_.live_->set_robot(*live_, std::move(name));
}

void dcm_session::set_pose(const dcm_pose& where) {
  if (live_) dcm_.live_->set_pose(*live_, where);
}

dcm_session::~dcm_session() {
  try {
    end_mission();  // the session's end ends its mission
  } catch (...) {
    // A destructor may not throw; the learner logs its own failures.
  }
  if (live_) dcm_.live_->close(live_);
  dcm_.sessions_open_.fetch_sub(1, std::memory_order_relaxed);
}

void dcm_session::end_mission() {
  if (live_ && mission_events_ > 0)
    dcm_.live_->mission_ended(*live_, sup_->generation, sup_->name, mission_performance_);
  mission_events_ = 0;
  mission_performance_ = 0.0;
  if (!dcm_.learner_ || mission_.empty()) return;
  dcm_.learner_->commit(sup_->generation, mission_);
  mission_.clear();
}

std::optional<state_id> dcm_session::supervisor_state() const {
  if (sup_->k != dcm_supervisor::kind::automaton) return std::nullopt;
  return sup_state_;
}

const std::string& dcm_session::supervisor_name() const {
  return sup_->name;
}

std::uint64_t dcm_session::generation() const {
  return sup_->generation;
}

void dcm_session::enter(state_id plant_state, state_id supervisor_state) {
  plant_state_ = plant_state;
  sup_state_ = supervisor_state;
  refresh_enabled();
}

void dcm_session::refresh_enabled() {
  enabled_.clear();
  enabled_index_.clear();
  const automaton& g = dcm_.plant_;
  const auto off = g.offsets();
  const auto tr = g.transitions();
  for (auto i = off[plant_state_]; i < off[plant_state_ + 1]; ++i) {
    const event_id e = tr[i].event;
    if (!dcm_.controllable_[e]) continue;
    bool allowed = true;
    switch (sup_->k) {
      case dcm_supervisor::kind::open:
        break;
      case dcm_supervisor::kind::feedback:
        allowed = sup_->enabled[i] != 0;
        break;
      case dcm_supervisor::kind::automaton: {
        const event_id se = sup_->to_sup[e];
        allowed = se == dcm_supervisor::none || sup_->sup.next(sup_state_, se) != no_state;
        break;
      }
    }
    if (!allowed) continue;
    enabled_.push_back(e);
    enabled_index_.push_back(i);
  }
}

bool dcm_session::resolve_offer(std::span<const std::string_view> offered) {
  offer_.clear();
  const event_table& events = dcm_.plant_.events();
  for (std::string_view name : offered) {
    const auto e = events.find(name);
    if (e && dcm_.controllable_[*e]) {
      offer_.push_back(*e);
      continue;
    }
    const std::string text(name);
    if (e && dcm_.in_plant_[*e])
      fail(dcm_error::bad_offer,
           fmt::format("offered event {} is uncontrollable: the robot offers only commands "
                       "(controllable events) it could start",
                       quote_for_message(text)));
    else
      fail(dcm_error::bad_offer,
           fmt::format("offered event {} is not a controllable event of the plant{}",
                       quote_for_message(text), did_you_mean(text, dcm_.controllable_names_)));
    return false;
  }
  return true;
}

std::optional<event_id> dcm_session::choose() {
  candidates_.clear();
  weights_.clear();
  const auto costs = dcm_.plant_.costs();
  for (std::size_t k = 0; k < enabled_.size(); ++k) {
    if (!offer_.empty() && std::find(offer_.begin(), offer_.end(), enabled_[k]) == offer_.end())
      continue;
    candidates_.push_back(enabled_[k]);
    if (!costs.empty()) weights_.push_back(costs[enabled_index_[k]]);
  }
  switch (dcm_.decide_) {
    case decide_mode::uniform:
      return uniform_choice(candidates_, rng_);
    case decide_mode::sample: {
      // One draw, as uniform_choice, and the portable conversion: the same decisions with every
      // standard library (uniform_real_distribution is not specified exactly).
      const double u = detail::uniform01(rng_);
      if (candidates_.empty()) return std::nullopt;
      double total = 0.0;
      for (double w : weights_) total += w;
      if (!(total > 0.0))
        return candidates_[std::min(candidates_.size() - 1,
                                    static_cast<std::size_t>(u * candidates_.size()))];
      const double target = u * total;
      double sum = 0.0;
      std::size_t last_positive = 0;
      for (std::size_t k = 0; k < candidates_.size(); ++k) {
        if (weights_[k] <= 0.0) continue;
        last_positive = k;
        sum += weights_[k];
        if (target < sum) return candidates_[k];
      }
      return candidates_[last_positive];  // rounding left target at the very top
    }
    case decide_mode::best: {
      const automaton& g = dcm_.plant_;
      std::optional<event_id> pick;
      double best = -std::numeric_limits<double>::infinity();
      for (event_id e : candidates_) {
        const std::size_t t = g.find_transition(plant_state_, e);
        const state_id p = g.transitions()[t].target;
        double mu = -std::numeric_limits<double>::infinity();
        if (sup_->k == dcm_supervisor::kind::automaton) {
          const event_id se = sup_->to_sup[e];
          const state_id s =
              se == dcm_supervisor::none ? sup_state_ : sup_->sup.next(sup_state_, se);
          if (auto it = sup_->loop_state.find(dcm_supervisor::key(p, s));
              it != sup_->loop_state.end())
            mu = sup_->mu[it->second];
        } else {
          mu = sup_->mu[p];
        }
        if (!pick || mu > best) {  // ascending ids: the first of equals wins
          pick = e;
          best = mu;
        }
      }
      return pick;
    }
  }
  return std::nullopt;
}

const dcm_outcome& dcm_session::fail(dcm_error code, std::string message) {
  last_.error = code;
  last_.message = std::move(message);
  last_.event.reset();
  last_.decision.reset();
  ++counts_.errors;
  dcm_.errors_.fetch_add(1, std::memory_order_relaxed);
  return last_;
}

const dcm_outcome& dcm_session::refuse(dcm_error code, std::string message) {
  return fail(code, std::move(message));
}

const dcm_outcome& dcm_session::succeed(std::optional<event_id> event,
                                        std::optional<std::size_t> transition) {
  last_.error = dcm_error::none;
  last_.message.clear();
  last_.event = event;
  last_.decision = choose();
  if (last_.decision) {
    ++counts_.decisions;
    ++decided_[*last_.decision];
    dcm_.decisions_.fetch_add(1, std::memory_order_relaxed);
    dcm_.decided_[*last_.decision].fetch_add(1, std::memory_order_relaxed);
  }
  if (live_) publish_live(transition);
  return last_;
}

const dcm_outcome& dcm_session::reset(std::uint64_t seed) {
  end_mission();  // counted (and journaled) before the reset is answered
  offer_.clear();
  sup_ = dcm_.current();
  rng_.seed(seed);
  enter(dcm_.plant_.initial(),
        sup_->k == dcm_supervisor::kind::automaton ? sup_->sup.initial() : no_state);
  ++counts_.resets;
  dcm_.resets_.fetch_add(1, std::memory_order_relaxed);
  return succeed(std::nullopt);
}

namespace {
std::string names_of(const event_table& events, auto&& ids) {
  std::string out;
  for (event_id e : ids) {
    if (!out.empty()) out += ", ";
    out += events.name(e);
  }
  return out;
}
}  // namespace

const dcm_outcome& dcm_session::report(std::string_view event,
                                       std::span<const std::string_view> offered) {
  const automaton& g = dcm_.plant_;
  const event_table& events = g.events();
  const auto found = events.find(event);
  const bool learning = dcm_.learner_ != nullptr;
  // Adaptive: an event the model does not allow here is a visit that left by no transition.
  auto unmodelled = [&] {
    if (learning) mission_.push_back(static_cast<outcome_code>(g.num_transitions() + plant_state_));
    if (live_) dcm_.live_->unmodelled(plant_state_, event.substr(0, 64));
  };
  if (!found || !dcm_.in_plant_[*found]) {
    unmodelled();
    const std::string text(event);
    return fail(dcm_error::unknown_event, fmt::format("unknown event {}{}", quote_for_message(text),
                                                      did_you_mean(text, dcm_.event_names_)));
  }
  const event_id e = *found;
  const std::size_t t = g.find_transition(plant_state_, e);
  if (t == automaton::npos) {
    unmodelled();
    std::vector<event_id> possible;
    for (const auto& tr : g.out(plant_state_)) possible.push_back(tr.event);
    return fail(dcm_error::impossible_event,
                fmt::format("event '{}' is not possible in state '{}' ({})", events.name(e),
                            g.state_name(plant_state_),
                            possible.empty() ? "no event is possible there"
                                             : "possible there: " + names_of(events, possible)));
  }
  state_id next_sup = sup_state_;
  bool allowed = true;
  switch (sup_->k) {
    case dcm_supervisor::kind::open:
      break;
    case dcm_supervisor::kind::feedback:
      allowed = sup_->enabled[t] != 0;
      break;
    case dcm_supervisor::kind::automaton:
      if (const event_id se = sup_->to_sup[e]; se != dcm_supervisor::none) {
        next_sup = sup_->sup.next(sup_state_, se);
        allowed = next_sup != no_state;
      }
      break;
  }
  if (!allowed) {
    // Uncontrollable events cannot get here: dcm::compile checked, through apply(), that the
    // supervisor follows every one the reachable closed loop can produce.
    return fail(dcm_error::disabled_event,
                fmt::format("the supervisor{} disables '{}' in state '{}' (enabled there: {})",
                            sup_->name.empty() ? "" : " '" + sup_->name + "'", events.name(e),
                            g.state_name(plant_state_),
                            enabled_.empty() ? "none" : names_of(events, enabled_)));
  }
  if (!resolve_offer(offered)) return last_;
  if (learning) mission_.push_back(static_cast<outcome_code>(t));
  enter(g.transitions()[t].target, next_sup);
  ++counts_.events;
  dcm_.events_.fetch_add(1, std::memory_order_relaxed);
  if (live_) {
    ++mission_events_;
    mission_performance_ += g.chi(plant_state_);
  }
  return succeed(e, t);
}

const dcm_outcome& dcm_session::decide(std::span<const std::string_view> offered) {
  if (!resolve_offer(offered)) return last_;
  return succeed(std::nullopt);
}

dcm_reply dcm_session::reply() const {
  dcm_reply r;
  r.ok = last_.error == dcm_error::none;
  r.error = std::string(to_string(last_.error));
  r.message = last_.message;
  r.plant_state = plant_state_;
  r.state_name = dcm_.plant_.state_name(plant_state_);
  r.supervisor_state = supervisor_state();
  const event_table& events = dcm_.plant_.events();
  r.enabled.reserve(enabled_.size());
  for (event_id e : enabled_) r.enabled.push_back(events.name(e));
  if (last_.decision) r.decision = events.name(*last_.decision);
  return r;
}

dcm_session_stats dcm_session::stats() const {
  dcm_session_stats s;
  s.session = id_;
  s.counts = counts_;
  s.counts.decided =
      decided_list(dcm_.plant_, dcm_.controllable_, [&](event_id e) { return decided_[e]; });
  s.supervisor = sup_->name;
  s.generation = sup_->generation;
  s.newer_supervisor_pending = dcm_.generation() != sup_->generation;
  return s;
}

// ---------------------------------------------------------------------------------------------
// session_link

std::span<const std::string_view> session_link::views(std::span<const std::string> offered) {
  views_.assign(offered.begin(), offered.end());
  return views_;
}

dcm_reply session_link::reset(std::uint64_t seed) {
  session_.reset(seed);
  return session_.reply();
}

dcm_reply session_link::report(std::string_view event, std::span<const std::string> offered) {
  session_.report(event, views(offered));
  return session_.reply();
}

dcm_reply session_link::decide(std::span<const std::string> offered) {
  session_.decide(views(offered));
  return session_.reply();
}

}  // namespace musel
