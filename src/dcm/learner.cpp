// The adaptive DCM's learner: missions counted into the windowed estimate (after the journal
// has them), states tested as their visits arrive, a redesign when one drifted, warm-started
// from the policy in force and published as the next generation.
#include "learner.hpp"

#include <fmt/chrono.h>
#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#ifdef _OPENMP
#include <omp.h>
#endif

#include "musel/dcm/session.hpp"
#include "musel/error.hpp"
#include "musel/synth/synthesize.hpp"
#include "util/timer.hpp"

namespace musel {

nlohmann::ordered_json redesign_to_json(const redesign_record& r, const automaton& g) {
  using ojson = nlohmann::ordered_json;
  ojson moved = ojson::array();
  for (const moved_state& m : r.moved)
    moved.push_back(
        {{"state", m.state},
         {"name", g.state_name(m.state)},
         {"visits", m.visits},
         {"statistic", m.statistic},
         {"threshold", m.threshold},
         {"test", m.against_reference ? "drift" : "design"},
         {"reference_visits", m.against_reference ? ojson(m.reference_visits) : ojson(nullptr)}});
  ojson j;
  j["mission"] = r.mission;
  j["time"] = r.time;
  j["ok"] = r.ok;
  j["generation"] = r.ok ? ojson(r.generation) : ojson(nullptr);
  j["error"] = r.error.empty() ? ojson(nullptr) : ojson(r.error);
  j["moved"] = std::move(moved);
  j["mu_initial_designed"] = r.mu_initial_designed;
  j["mu_initial_before"] = r.mu_initial_before;
  j["mu_initial_after"] = r.mu_initial_after;
  j["evaluations"] = r.evaluations;
  j["seconds"] = r.seconds;
  return j;
}

}  // namespace musel

namespace musel::detail {

namespace {

using json = nlohmann::json;

// Journal record types (docs/adaptation.md, "The journal").
constexpr std::uint8_t mission_record = 1;
constexpr std::uint8_t supervisor_record = 2;
constexpr std::uint8_t failed_redesign_record = 3;

template <class T>
void put(std::vector<std::byte>& out, T value) {
  const auto* p = reinterpret_cast<const std::byte*>(&value);
  out.insert(out.end(), p, p + sizeof(T));  // little-endian machines only (x86-64, arm64)
}

template <class T>
T get(std::span<const std::byte> in, std::size_t& at) {
  if (at + sizeof(T) > in.size()) throw model_error("journal: a record is shorter than it says");
  T value;
  std::memcpy(&value, in.data() + at, sizeof(T));
  at += sizeof(T);
  return value;
}

std::string utc_now() {
  return fmt::format(
      "{:%Y-%m-%dT%H:%M:%SZ}",
      fmt::gmtime(std::chrono::system_clock::to_time_t(std::chrono::system_clock::now())));
}

redesign_record record_from_json(const json& j) {
  redesign_record r;
  r.generation = j.at("generation").is_null() ? 0 : j.at("generation").get<std::uint64_t>();
  r.mission = j.at("mission").get<std::uint64_t>();
  r.time = j.at("time").get<std::string>();
  r.ok = j.at("ok").get<bool>();
  r.error = j.at("error").is_null() ? std::string() : j.at("error").get<std::string>();
  for (const json& m : j.at("moved")) {
    const bool drift = m.value("test", "design") == "drift";
    r.moved.push_back({m.at("state").get<state_id>(), m.at("visits").get<std::size_t>(),
                       m.at("statistic").get<double>(), m.at("threshold").get<double>(), drift,
                       drift ? m.at("reference_visits").get<std::size_t>() : 0});
  }
  r.mu_initial_designed = j.at("mu_initial_designed").get<double>();
  r.mu_initial_before = j.at("mu_initial_before").get<double>();
  r.mu_initial_after = j.at("mu_initial_after").get<double>();
  r.evaluations = j.at("evaluations").get<std::size_t>();
  r.seconds = j.at("seconds").get<double>();
  return r;
}

double mu_initial(const automaton& g, const std::optional<state_feedback>& policy, convention c) {
  const measure_result m = evaluate(g, policy ? *policy : permissive(g), c);
  return g.initial() == no_state ? 0.0 : m.mu[g.initial()];
}

}  // namespace

dcm_learner::dcm_learner(dcm& d, adaptation_options options, std::optional<state_feedback> policy)
    : dcm_(d),
      plant_(d.plant()),
      o_(std::move(options)),
      est_(d.plant(), o_.theta, o_.window),
      ref_(d.plant(), o_.theta,
           o_.window > 0 ? o_.window : std::max<std::size_t>(o_.drift.min_visits, 1)),
      ref_generation_(d.plant().num_states(), 0),
      after_ref_(d.plant().num_states(), 0),
      learned_(d.plant().num_states(), 0),
      visits_(d.plant().num_states(), 0),
      changed_at_(d.plant().num_states(), 0),
      since_test_(d.plant().num_states(), 0),
      queued_(d.plant().num_states(), 0),
      last_(d.plant().num_states()),
      source_(d.plant().num_transitions()),
      in_force_(d.plant()) {
  for (state_id q = 0; q < plant_.num_states(); ++q)
    for (std::size_t t = plant_.offsets()[q]; t < plant_.offsets()[q + 1]; ++t) source_[t] = q;
  // Checked here, before any visit: test_state_drift would only say so at the first test.
  test_state_drift(est_, make_baseline(plant_, nullptr), 0, o_.drift);
  if (o_.synthesis.max_iterations == 0)
    throw model_error("adaptation: the synthesis needs at least one policy evaluation");
  for (state_id q = 0; q < plant_.num_states(); ++q) last_[q].state = q;
  std::vector<double> costs(plant_.costs().begin(), plant_.costs().end());
  install(prepare(policy ? *policy : permissive(plant_), std::move(costs),
                  std::vector<unsigned char>(plant_.num_states(), 0), std::nullopt),
          1);
  if (!policy) policy_.reset();
  mu_designed_ = mu_initial(in_force_, policy_, dcm_.conv());
  if (!o_.state_dir.empty()) {
    replaying_ = true;
    journal_options jo;
    jo.sync = o_.sync_journal;
    journal_ = std::make_unique<journal>(
        o_.state_dir, model_identity(plant_, d.model_name()),
        [this](std::uint8_t type, std::span<const std::byte> payload) { replay(type, payload); },
        [this](std::string_view warning) { log(warning); }, jo);
    replaying_ = false;
    replayed_ = missions_;
    // What the journal counted gets its tests now, as if its missions had just ended.
    for (state_id q = 0; q < plant_.num_states(); ++q)
      if (since_test_[q] >= period() && testable(q) && !queued_[q]) {
        queued_[q] = 1;
        due_.push_back(q);
      }
    if (replayed_ > 0 || !redesigns_.empty())
      log(fmt::format(
          "journal {}: replayed {} missions ({} events) and {} redesigns; generation {}",
          journal_->file().string(), missions_, events_, redesigns_.size(), dcm_.generation()));
  }
  if (!o_.synchronous) thread_ = std::thread([this] { worker(); });
}

dcm_learner::~dcm_learner() {
  {
    std::lock_guard lock(m_);
    stopping_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void dcm_learner::log(std::string_view line) const {
  if (o_.log) o_.log(line);
}

std::size_t dcm_learner::period() const {
  const std::size_t span =
      o_.window > 0 ? o_.window : std::max<std::size_t>(o_.drift.min_visits, 1);
  return std::max<std::size_t>(1, span / std::max<std::size_t>(o_.drift.tests_per_window, 1));
}

bool dcm_learner::testable(state_id q) const {
  const std::size_t n = est_.recent_visits(q);
  if (n < std::max<std::size_t>(o_.drift.min_visits, 1)) return false;
  return !learned_[q] || (ref_.complete(q) && after_ref_[q] >= n);
}

dcm_learner::prepared dcm_learner::prepare(state_feedback policy, std::vector<double> costs,
                                           std::vector<unsigned char> learned,
                                           const std::optional<state_feedback>& in_force) const {
  prepared p{std::move(policy), std::move(costs), plant_, {}, std::move(learned), {}};
  p.plant.set_costs(p.costs);
  p.baseline = make_baseline(p.plant, &p.policy);
  const auto& offsets = plant_.offsets();
  for (state_id q = 0; q < plant_.num_states(); ++q)
    for (std::size_t t = offsets[q]; t < offsets[q + 1]; ++t)
      if ((!in_force || in_force->enabled[t] != 0) != (p.policy.enabled[t] != 0)) {
        p.changed.push_back(q);
        break;
      }
  return p;
}

void dcm_learner::install(prepared p, std::uint64_t generation) {
  // Lock held (or construction). States whose enabled set changes start their window anew.
  for (state_id q : p.changed) {
    changed_at_[q] = generation;
    est_.forget(q);
    since_test_[q] = 0;
  }
  // Every state's closed loop may differ under the new supervisor (a state of the model need
  // not be Markov): every reference starts anew. The last tests were of the old supervisor:
  // the reply shows the new one's only.
  for (state_id q = 0; q < plant_.num_states(); ++q) {
    ref_.restart(q);
    ref_generation_[q] = generation;
    after_ref_[q] = 0;
    last_[q] = state_drift{.state = q};
  }
  learned_ = std::move(p.learned);
  policy_ = std::move(p.policy);
  in_force_ = std::move(p.plant);
  costs_in_force_ = std::move(p.costs);
  baseline_ = std::move(p.baseline);
}

void dcm_learner::count(std::uint64_t generation, std::span<const outcome_code> outcomes) {
  const std::size_t n_transitions = plant_.num_transitions();
  const std::size_t every = period();
  for (outcome_code o : outcomes) {
    const bool other = o >= n_transitions;
    const state_id q = other ? static_cast<state_id>(o - n_transitions) : source_[o];
    ++visits_[q];
    // A mission that began under an older supervisor saw another closed loop at the states
    // whose enabled set has changed since: counted in N(q), not in the estimate.
    if (generation < changed_at_[q]) continue;
    if (other)
      est_.observe_other(q);
    else
      est_.observe_transition(o);
    if (ref_.complete(q))
      ++after_ref_[q];
    else if (generation >= ref_generation_[q]) {  // the reference is of the closed loop in force
      if (other)
        ref_.observe_other(q);
      else
        ref_.observe_transition(q, o);
      // Without a window the estimate would hold the reference's visits too: it restarts.
      if (o_.window == 0 && ref_.complete(q) && learned_[q]) est_.forget(q);
    }
    if (++since_test_[q] >= every && !queued_[q] && testable(q)) {
      queued_[q] = 1;
      due_.push_back(q);
    }
  }
  ++missions_;
  events_ += outcomes.size();
}

void dcm_learner::commit(std::uint64_t generation, std::span<const outcome_code> outcomes) {
  if (outcomes.empty()) return;
  std::unique_lock lock(m_);
  if (journal_) {
    buffer_.clear();
    put<std::uint64_t>(buffer_, generation);
    put<std::uint32_t>(buffer_, static_cast<std::uint32_t>(outcomes.size()));
    for (outcome_code o : outcomes) put<std::uint32_t>(buffer_, o);
    journal_->append(mission_record, buffer_);
    if (const std::error_code ec = journal_->sync()) {
      ++not_journaled_;
      if (paused_.empty()) {
        paused_ = fmt::format(
            "the journal {} cannot be written ({}): learning paused, robots still served",
            journal_->file().string(), ec.message());
        log(paused_);
      }
      return;
    }
    if (!paused_.empty()) {
      log(
          fmt::format("journal {} is writable again: learning resumed ({} missions were not "
                      "journaled and are not counted)",
                      journal_->file().string(), not_journaled_));
      paused_.clear();
    }
  }
  count(generation, outcomes);
  if (due_.empty()) return;
  if (o_.synchronous)
    test_due_and_redesign(lock);
  else
    cv_.notify_one();
}

void dcm_learner::test_due_and_redesign(std::unique_lock<std::mutex>& lock) {
  std::vector<moved_state> moved;
  for (state_id q : due_) {
    queued_[q] = 0;
    since_test_[q] = 0;
    // A state still on the model's costs is checked against them (the design check); once
    // learned, against what the supervisor in force showed (the drift test).
    const state_test t = learned_[q]
                             ? test_state_against_reference(est_, ref_, baseline_, q, o_.drift)
                             : test_state_drift(est_, baseline_, q, o_.drift);
    if (!t.drift.tested) continue;
    ++tests_;
    alpha_spent_ += t.alpha;
    last_[q] = t.drift;
    if (t.drift.drifted)
      moved.push_back({q, t.drift.visits, t.drift.statistic, t.drift.threshold,
                       t.drift.against_reference, t.drift.reference_visits});
  }
  due_.clear();
  if ((moved.empty() && !requested_) || redesign_running_ || held_) return;
  requested_ = false;

  redesign_running_ = true;
  redesign_record r;
  r.mission = missions_;
  r.time = utc_now();
  r.moved = std::move(moved);
  r.mu_initial_designed = mu_designed_;
  std::vector<double> costs = adapted_costs(est_, baseline_, costs_in_force_, o_.drift.min_visits);
  std::vector<unsigned char> learned = learned_;  // adapted_costs' rule: enough recent visits
  for (state_id q = 0; q < plant_.num_states(); ++q)
    if (est_.recent_visits(q) >= std::max<std::size_t>(o_.drift.min_visits, 1)) learned[q] = 1;
  const std::optional<state_feedback> old_policy = policy_;
  std::string moved_text = r.moved.empty() ? "nothing (requested)" : "";
  for (const moved_state& m : r.moved)
    moved_text += fmt::format(
        "{}{} ({}: {:.3f} > {:.3f})", moved_text.empty() ? "" : ", ", plant_.state_name(m.state),
        m.against_reference ? "drift test" : "design check", m.statistic, m.threshold);
  lock.unlock();

  // Off the lock: missions keep being counted, robots keep being answered.
  std::optional<prepared> next;
  std::shared_ptr<const dcm_supervisor> compiled;
  try {
    if (o_.before_redesign) o_.before_redesign();
    automaton g = plant_;
    g.set_costs(costs);
    synthesis_options so = o_.synthesis;
    so.conv = dcm_.conv();
    if (so.rule == synthesis_rule::optimal && old_policy) so.initial_policy = old_policy;
    const auto t0 = std::chrono::steady_clock::now();
    synthesis_result s = synthesize(g, so);
    r.seconds = seconds_since(t0);
    r.evaluations = s.iterations.size();
    if (!s.converged)
      throw model_error(fmt::format("the synthesis did not converge{}",
                                    s.warnings.empty() ? "" : ": " + s.warnings.front()));
    r.mu_initial_before = mu_initial(g, old_policy, dcm_.conv());
    r.mu_initial_after = g.initial() == no_state ? 0.0 : s.mu[g.initial()];
    compiled =
        dcm_.compile(supervisor(s.policy), fmt::format("adapted-{}", dcm_.generation() + 1), costs);
    next = prepare(std::move(s.policy), std::move(costs), std::move(learned), old_policy);
    r.ok = true;
  } catch (const std::exception& e) {
    r.ok = false;
    r.error = e.what();
  }

  lock.lock();
  if (r.ok) {
    r.generation = dcm_.publish(compiled);
    install(std::move(*next), r.generation);
    mu_designed_ = r.mu_initial_after;
    log(
        fmt::format("redesign after mission {}: {} moved; generation {} (mu(initial) {:.6f} -> "
                    "{:.6f} under the new costs, {} evaluations, {:.1f} ms); it applies at each "
                    "session's next reset",
                    r.mission, moved_text, r.generation, r.mu_initial_before, r.mu_initial_after,
                    r.evaluations, r.seconds * 1e3));
  } else {
    log(
        fmt::format("redesign after mission {} failed ({}): {} moved; the supervisor in force "
                    "stays",
                    r.mission, r.error, moved_text));
  }
  journal_redesign(r, r.ok ? &*policy_ : nullptr, costs_in_force_, learned_);
  redesigns_.push_back(std::move(r));
  redesign_running_ = false;
}

void dcm_learner::journal_redesign(const redesign_record& r, const state_feedback* policy,
                                   std::span<const double> costs,
                                   std::span<const unsigned char> learned) {
  if (!journal_) return;
  const std::string meta = redesign_to_json(r, plant_).dump();
  buffer_.clear();
  put<std::uint32_t>(buffer_, static_cast<std::uint32_t>(meta.size()));
  const auto* p = reinterpret_cast<const std::byte*>(meta.data());
  buffer_.insert(buffer_.end(), p, p + meta.size());
  if (policy) {
    for (unsigned char e : policy->enabled) buffer_.push_back(std::byte{e});
    for (double c : costs) put<double>(buffer_, c);
    for (unsigned char l : learned) buffer_.push_back(std::byte{l});
  }
  journal_->append(policy ? supervisor_record : failed_redesign_record, buffer_);
  if (const std::error_code ec = journal_->sync())
    log(
        fmt::format("the journal {} cannot be written ({}): redesign {} is in force but not "
                    "journaled; a restart designs it again from the missions",
                    journal_->file().string(), ec.message(), r.generation));
}

void dcm_learner::replay(std::uint8_t type, std::span<const std::byte> payload) {
  const std::size_t n_transitions = plant_.num_transitions();
  const std::size_t n_codes = n_transitions + plant_.num_states();
  std::size_t at = 0;
  if (type == mission_record) {
    const auto generation = get<std::uint64_t>(payload, at);
    const auto n = get<std::uint32_t>(payload, at);
    if (payload.size() != at + std::size_t{n} * 4)
      throw model_error(
          fmt::format("journal: a mission record of {} bytes says {} outcomes", payload.size(), n));
    std::vector<outcome_code> outcomes(n);
    std::memcpy(outcomes.data(), payload.data() + at, std::size_t{n} * 4);
    for (outcome_code o : outcomes)
      if (o >= n_codes)
        throw model_error(
            fmt::format("journal: outcome {} of a mission is out of range ({} codes)", o, n_codes));
    count(generation, outcomes);
    due_.clear();  // replayed missions are tested once, at the end of the replay
    std::fill(queued_.begin(), queued_.end(), 0);
    return;
  }
  if (type != supervisor_record && type != failed_redesign_record) return;  // a later version's
  const auto size = get<std::uint32_t>(payload, at);
  if (at + size > payload.size()) throw model_error("journal: a redesign record is truncated");
  const std::string meta(reinterpret_cast<const char*>(payload.data() + at), size);
  at += size;
  redesign_record r;
  try {
    r = record_from_json(json::parse(meta));
  } catch (const json::exception& e) {
    throw model_error(fmt::format("journal: a redesign record is not valid: {}", e.what()));
  }
  if (type == supervisor_record) {
    // Since the two-sample drift test the record ends with the learned flags (a byte per
    // state); an older one without them has learned what differs from the model's costs.
    const std::size_t without = at + n_transitions * (1 + sizeof(double));
    if (payload.size() != without && payload.size() != without + plant_.num_states())
      throw model_error("journal: a supervisor record does not fit this model's transitions");
    state_feedback f;
    f.enabled.resize(n_transitions);
    for (std::size_t t = 0; t < n_transitions; ++t)
      f.enabled[t] = static_cast<unsigned char>(payload[at + t]);
    at += n_transitions;
    std::vector<double> costs(n_transitions);
    std::memcpy(costs.data(), payload.data() + at, n_transitions * sizeof(double));
    at += n_transitions * sizeof(double);
    std::vector<unsigned char> learned(plant_.num_states(), 0);
    const auto design = plant_.costs();
    for (state_id q = 0; q < plant_.num_states(); ++q) {
      if (at < payload.size()) {
        learned[q] = payload[at + q] != std::byte{0} ? 1 : 0;
        continue;
      }
      for (std::size_t t = plant_.offsets()[q]; t < plant_.offsets()[q + 1]; ++t)
        if (costs[t] != design[t]) learned[q] = 1;
    }
    dcm_.publish(dcm_.compile(supervisor(f), fmt::format("adapted-{}", r.generation), costs),
                 r.generation);
    install(prepare(f, std::move(costs), std::move(learned), policy_), r.generation);
    mu_designed_ = r.mu_initial_after;
  }
  redesigns_.push_back(std::move(r));
}

void dcm_learner::worker() {
#ifdef _OPENMP
  omp_set_num_threads(std::max(1, o_.redesign_threads));  // this thread's parallel regions only
#endif
  std::unique_lock lock(m_);
  for (;;) {
    cv_.wait(lock, [&] { return stopping_ || !due_.empty() || (requested_ && !held_); });
    if (stopping_) return;
    test_due_and_redesign(lock);
  }
}

void dcm_learner::request_redesign() {
  std::unique_lock lock(m_);
  requested_ = true;
  if (o_.synchronous)
    test_due_and_redesign(lock);
  else
    cv_.notify_one();
}

void dcm_learner::hold(bool held) {
  std::unique_lock lock(m_);
  if (held_ == held) return;
  held_ = held;
  log(held ? "redesigns held by an operator (the drift tests go on)"
           : "redesigns resumed by an operator");
  if (!held && requested_) {
    if (o_.synchronous)
      test_due_and_redesign(lock);
    else
      cv_.notify_one();
  }
}

bool dcm_learner::redesigning() const {
  std::lock_guard lock(m_);
  return redesign_running_;
}

adaptation_status dcm_learner::status() const {
  std::lock_guard lock(m_);
  adaptation_status s;
  s.options = o_;
  s.options.log = {};
  s.options.before_redesign = {};
  s.missions = missions_;
  s.events = events_;
  s.visits = visits_;
  s.last_test = last_;
  const std::size_t n = plant_.num_states();
  s.recent_visits.resize(n);
  s.accuracy.assign(n, 0.0);
  const double m = static_cast<double>(std::max<std::size_t>(baseline_.total_outcomes, 1));
  const double k = static_cast<double>(std::max<std::size_t>(o_.drift.tests_per_window, 1));
  for (state_id q = 0; q < n; ++q) {
    s.recent_visits[q] = est_.recent_visits(q);
    if (s.recent_visits[q] > 0)
      s.accuracy[q] = (1.0 - o_.theta) * std::sqrt(std::log(2.0 * k * m / o_.drift.delta) /
                                                   (2.0 * static_cast<double>(s.recent_visits[q])));
  }
  s.estimate.resize(plant_.num_transitions());
  for (state_id q = 0; q < n; ++q)
    for (std::size_t t = plant_.offsets()[q]; t < plant_.offsets()[q + 1]; ++t)
      s.estimate[t] = est_.estimate(q, t);
  s.expected = baseline_.expected;
  s.learned = learned_;
  s.reference_visits.resize(n);
  for (state_id q = 0; q < n; ++q) s.reference_visits[q] = ref_.visits(q);
  s.costs_in_force = costs_in_force_;
  s.redesigns = redesigns_;
  s.redesign_running = redesign_running_;
  s.alpha_spent = alpha_spent_;
  s.tests = tests_;
  s.paused = paused_;
  s.held = held_;
  s.missions_not_journaled = not_journaled_;
  if (journal_) {
    s.journal = journal_->file().string();
    s.journal_records = journal_->records();
    s.journal_bytes = journal_->bytes();
  }
  s.replayed_missions = replayed_;
  return s;
}

}  // namespace musel::detail
