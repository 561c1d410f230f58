#pragma once
/// The DES control module's (DCM) session logic, without sockets: the plant and supervisor it
/// serves (dcm), one robot's mission state (dcm_session) and the in-process link over it
/// (session_link). The TCP server (musel/dcm/server.hpp) runs the same sessions, so a mission
/// gives the same replies and decisions over either. Wire format: docs/protocol.md.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/dcm/adaptation.hpp"
#include "musel/dcm/link.hpp"
#include "musel/dcm/live.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel {

/// How the DCM picks a command among the enabled controllable events (restricted to the
/// robot's offer).
enum class decide_mode {
  /// With probability ∝ the event's cost π̃(q,σ) among the candidates: the closed loop's
  /// costs, which under either convention are the plant's costs scaled by one factor per state.
  /// Needs event costs. Candidates whose costs are all 0 are drawn uniformly.
  sample,
  /// Every candidate with equal probability (the null supervisor of identification).
  uniform,
  /// The candidate whose successor has the largest μ of the closed loop (ties: the lowest
  /// event id). Needs event costs; deterministic.
  best,
};
/// "sample", "uniform", "best"; parse_decide_mode throws model_error on other names.
std::string to_string(decide_mode m);
decide_mode parse_decide_mode(const std::string& name);

/// The error codes of docs/protocol.md. The session produces unknown_event, impossible_event,
/// disabled_event and bad_offer; the others come from the wire protocol.
enum class dcm_error : unsigned char {
  none,
  parse_error,       ///< the line is not JSON (or not UTF-8, or empty)
  not_an_object,     ///< JSON, but not an object
  unknown_type,      ///< "type" names no request
  missing_field,     ///< a required member is absent ("type", "event", "seed", ...)
  bad_field,         ///< a member has the wrong JSON type or value
  unknown_event,     ///< the reported event is not an event of the plant
  impossible_event,  ///< the plant does not define the event at the current state
  disabled_event,    ///< the robot reports a command the supervisor disables there
  bad_offer,         ///< an offered name is not a controllable event of the plant
  line_too_long,     ///< the line exceeds the server's limit; the rest of it was discarded
  load_failed,       ///< a new supervisor could not be loaded; the old one stays
  server_full,       ///< the server has as many sessions as it allows; the connection closes
  not_adaptive,      ///< an "adaptation" request to a server started without --adapt
  unauthorized,      ///< no valid token in the first request (--auth); the connection closes
  forbidden,         ///< the session's role may not make this request (a robot's "load")
  timeout,           ///< the session sent nothing for the server's idle timeout; it closes
  shutting_down,     ///< the server stops (SIGTERM): sent unasked before the close
};
/// The code as on the wire ("impossible_event", ...); "" for none.
std::string_view to_string(dcm_error e);

/// What a DCM serves: the plant, an optional supervisor and the decision rule.
///
///     dcm_server_config c{.plant = load(...), .supervisor_name = "S1"};
///     c.initial_supervisor = read_supervisor(c.plant, "s1.yaml");
struct dcm_server_config {
  /// The plant G (composed, with costs when the decision rule needs them).
  automaton plant;
  /// The supervisor; none: the open plant (every controllable event enabled).
  std::optional<supervisor> initial_supervisor;
  /// Its name in greetings and stats ("" for the open plant).
  std::string supervisor_name;
  /// The model's name in greetings ("" : the plant's name).
  std::string model_name;
  decide_mode decide = decide_mode::sample;
  /// The cost convention of the closed loop whose μ `best` maximises (and redesigns use).
  convention conv = convention::redistribute;
  /// Learn the costs from the sessions and redesign on drift (docs/adaptation.md). Needs
  /// costs, and a state-feedback supervisor or none.
  std::optional<adaptation_options> adapt;
  /// Keep what the DCM must not forget in DIR/journal (locked by DIR/lock): every supervisor
  /// loaded, which is in force again after a restart with its generation; adapting, also the
  /// missions and redesigns (when adapt's own state_dir is empty, it is this one).
  std::filesystem::path state_dir;
  /// Keep the picture the live view reads (dcm::live(), musel/dcm/live.hpp; musel serve
  /// --http). Off: sessions keep nothing of it.
  bool live = false;
};

/// The supervisor in force, as data: its name, generation and the supervisor itself (none:
/// the open plant).
struct dcm_supervisor_info {
  std::string name;
  std::uint64_t generation = 0;
  std::optional<supervisor> sup;
};

/// Counts of one session, or summed over every session of a DCM.
struct dcm_counts {
  std::uint64_t events = 0;     ///< events accepted (reports that changed the state)
  std::uint64_t decisions = 0;  ///< replies that carried a decision
  std::uint64_t errors = 0;     ///< requests refused, of any kind
  std::uint64_t resets = 0;
  /// Decisions per controllable event of the plant, by ascending event id (zeros included).
  std::vector<std::pair<std::string, std::uint64_t>> decided;
};

/// A session's counts and the supervisor it runs.
struct dcm_session_stats {
  std::uint64_t session = 0;  ///< the session's number (1, 2, ... per DCM)
  dcm_counts counts;
  std::string supervisor;  ///< "" for the open plant
  std::uint64_t generation = 0;
  /// The DCM has a newer supervisor, which this session takes at its next reset.
  bool newer_supervisor_pending = false;
};

/// The DCM's counts over all its sessions.
struct dcm_stats {
  std::uint64_t sessions_open = 0;
  std::uint64_t sessions_total = 0;
  dcm_counts counts;
  double uptime_seconds = 0.0;  ///< since the dcm was built
  std::string supervisor;       ///< the current one ("" for the open plant)
  std::uint64_t generation = 0;
};

namespace detail {
struct dcm_supervisor;  // a supervisor compiled against the plant (src/dcm/session.cpp)
class dcm_learner;      // the adaptation (src/dcm/learner.hpp)
}  // namespace detail
class journal;  // namespace detail

/// The DCM: an immutable plant and decision rule, and the current supervisor, which
/// load_supervisor can replace while sessions run (plug and play). Sessions take the current
/// supervisor when they open and at every reset, so no mission runs under two supervisors.
/// Thread-safe: sessions on different threads may share one dcm.
///
///     dcm d(std::move(config));          // throws model_error for a plant it cannot serve
///     session_link link(d);
///     dcm_reply r = link.reset(7);
class dcm {
 public:
  /// Checks and prepares the configuration: the plant needs an initial state; sample and best
  /// need event costs (model_error suggesting --costs or --decide uniform otherwise); the
  /// supervisor must fit the plant (validate(), apply()); best solves μ of the closed loop
  /// once. Throws model_error.
  explicit dcm(dcm_server_config config);
  ~dcm();
  dcm(const dcm&) = delete;
  dcm& operator=(const dcm&) = delete;

  const automaton& plant() const noexcept { return plant_; }
  const std::string& model_name() const noexcept { return model_name_; }
  decide_mode decide() const noexcept { return decide_; }
  convention conv() const noexcept { return conv_; }
  /// The plant's events and its controllable events, by ascending id.
  const std::vector<std::string>& event_names() const noexcept { return event_names_; }
  const std::vector<std::string>& controllable_names() const noexcept {
    return controllable_names_;
  }

  /// Reads a supervisor file (read_supervisor) and makes it the current supervisor; returns
  /// its generation. Its name is the automaton's name, else the file's stem. On failure
  /// (parse_error, model_error) the current supervisor stays. An adaptive dcm refuses
  /// (model_error): it designs its own supervisors.
  std::uint64_t load_supervisor(const std::filesystem::path& file);
  /// Makes `s` (none: the open plant) the current supervisor; returns its generation.
  /// Throws model_error when it does not fit the plant, or (with state_dir) when it cannot be
  /// journaled; the current one then stays.
  std::uint64_t set_supervisor(std::optional<supervisor> s, std::string name);
  /// The current supervisor's name ("" for the open plant) and generation (1 for the
  /// configured one, +1 per successful load).
  std::string supervisor_name() const;
  std::uint64_t generation() const;

  dcm_stats stats() const;

  /// Whether it was built with `adapt`, and what it has learned (model_error if not adaptive).
  bool adaptive() const noexcept { return learner_ != nullptr; }
  /// Holds redesigns (an operator's pause; the drift tests go on and missions are counted)
  /// or lets them run again. model_error if not adaptive.
  void hold_adaptation(bool held);
  /// The live view's picture (dcm_server_config::live), or null.
  const dcm_live* live() const noexcept { return live_.get(); }
  /// The supervisor in force, copied.
  dcm_supervisor_info supervisor_in_force() const;
  adaptation_status adaptation() const;
  /// Redesigns from what has been learned so far, whatever the drift tests say (an operator's
  /// choice, and benchmarks): on the worker thread, or before returning when synchronous.
  /// model_error if not adaptive.
  void redesign();

 private:
  friend class dcm_session;
  friend class detail::dcm_learner;
  std::shared_ptr<const detail::dcm_supervisor> current() const;
  /// `costs`: those `best` solves under (empty: the plant's).
  std::shared_ptr<const detail::dcm_supervisor> compile(std::optional<supervisor> s,
                                                        std::string name,
                                                        std::span<const double> costs = {}) const;
  /// Makes `c` current as `generation` (0: the next one); returns its generation.
  std::uint64_t publish(std::shared_ptr<const detail::dcm_supervisor> c,
                        std::uint64_t generation = 0);

  automaton plant_;
  std::string model_name_;
  decide_mode decide_;
  convention conv_;
  std::vector<std::string> event_names_;
  std::vector<std::string> controllable_names_;
  std::vector<unsigned char> controllable_;  // per event of the table: controllable and in Σ
  std::vector<unsigned char> in_plant_;      // per event of the table: in the plant's alphabet
  std::chrono::steady_clock::time_point started_;

  mutable std::mutex mutex_;  // guards current_ and generation_
  std::mutex load_mutex_;     // serialises journaled loads
  std::shared_ptr<const detail::dcm_supervisor> current_;
  std::uint64_t generation_ = 0;

  std::atomic<std::uint64_t> sessions_open_{0};
  std::atomic<std::uint64_t> sessions_total_{0};
  std::atomic<std::uint64_t> events_{0};
  std::atomic<std::uint64_t> decisions_{0};
  std::atomic<std::uint64_t> errors_{0};
  std::atomic<std::uint64_t> resets_{0};
  std::unique_ptr<std::atomic<std::uint64_t>[]> decided_;  // per event of the table
  std::unique_ptr<journal> journal_;              // not adapting: the loads, with state_dir
  std::unique_ptr<dcm_live> live_;                // with config.live
  std::unique_ptr<detail::dcm_learner> learner_;  // last: stopped before the rest goes
  void replay_load(std::span<const std::byte> payload);
};

/// What a request did: an error code (none on success) with its message, the reported
/// event (when it was an event of the plant) and the decision.
struct dcm_outcome {
  dcm_error error = dcm_error::none;
  std::string message;
  std::optional<event_id> event;
  std::optional<event_id> decision;
};

/// One robot's session with a DCM: the plant state, the supervisor state (automaton
/// supervisors, run beside the plant and matched by event name), the decision stream and
/// counts. A session starts as after reset(0) (not counted as a reset). Requests that fail
/// change nothing (state, supervisor, random stream). In sample and uniform mode every
/// successful reset, report and decide consumes exactly one 64-bit draw, whatever the
/// candidates, so that two sessions with the same seed and requests give the same decisions.
/// Not thread-safe (one robot).
///
///     dcm_session s(d);
///     s.reset(7);
///     s.report("start_mission");
///     const dcm_outcome& o = s.report("find_enemy");   // o.decision: fight or avoid
class dcm_session {
 public:
  /// Opens a session (counted in d.stats()); `d` must outlive it.
  explicit dcm_session(dcm& d);
  ~dcm_session();
  dcm_session(const dcm_session&) = delete;
  dcm_session& operator=(const dcm_session&) = delete;

  /// Back to the initial states, under the DCM's current supervisor, decisions drawn from
  /// `seed`; then decides at the initial state.
  const dcm_outcome& reset(std::uint64_t seed);
  /// Follows `event` and decides at the new state among the enabled commands in `offered`
  /// (empty: all enabled ones). Errors: unknown_event (with a did-you-mean hint),
  /// impossible_event (naming the state and what is possible), disabled_event (a command the
  /// supervisor disables: the robot must not start it), bad_offer.
  const dcm_outcome& report(std::string_view event, std::span<const std::string_view> offered = {});
  /// Decides again at the current state. Error: bad_offer.
  const dcm_outcome& decide(std::span<const std::string_view> offered = {});
  /// Counts an error found outside the session (a malformed request) and returns an
  /// outcome with it, the state unchanged.
  const dcm_outcome& refuse(dcm_error code, std::string message);

  /// The last outcome (a default one before any request).
  const dcm_outcome& last() const noexcept { return last_; }
  std::uint64_t id() const noexcept { return id_; }
  const dcm& server() const noexcept { return dcm_; }
  state_id plant_state() const noexcept { return plant_state_; }
  /// The supervisor automaton's state; none for state feedback and the open plant.
  std::optional<state_id> supervisor_state() const;
  /// The controllable events the plant defines at the current state and the supervisor
  /// enables, by ascending id (before any offer).
  std::span<const event_id> enabled() const noexcept { return enabled_; }
  /// The name and generation of the supervisor this session runs.
  const std::string& supervisor_name() const;
  std::uint64_t generation() const;

  /// The last outcome with the current state, as a dcm_link returns it.
  dcm_reply reply() const;
  dcm_session_stats stats() const;
  /// Who the live view shows this session as (its token's holder, or the robot's address).
  void set_robot(std::string name);
  /// The robot's latest pose (the protocol's `pose` field), kept for the live view; nothing
  /// without one.
  void set_pose(const dcm_pose& where);

 private:
  bool resolve_offer(std::span<const std::string_view> offered);
  void enter(state_id plant_state, state_id supervisor_state);
  void refresh_enabled();
  std::optional<event_id> choose();
  const dcm_outcome& fail(dcm_error code, std::string message);
  const dcm_outcome& succeed(std::optional<event_id> event,
                             std::optional<std::size_t> transition = std::nullopt);
  void publish_live(std::optional<std::size_t> transition);

  dcm& dcm_;
  std::uint64_t id_;
  std::shared_ptr<const detail::dcm_supervisor> sup_;
  state_id plant_state_ = 0;
  state_id sup_state_ = no_state;
  std::mt19937_64 rng_;
  dcm_outcome last_;
  std::vector<event_id> enabled_;            // at the current state
  std::vector<std::size_t> enabled_index_;   // their plant transitions
  std::vector<event_id> offer_;              // scratch: the resolved offer
  std::vector<event_id> candidates_;         // scratch: enabled ∩ offer
  std::vector<double> weights_;              // scratch: costs of the candidates
  dcm_counts counts_;                        // `decided` stays empty; see decided_
  std::vector<std::uint64_t> decided_;       // per event of the table
  std::vector<outcome_code> mission_;        // adaptive dcm: the outcomes since the last reset
  std::shared_ptr<detail::live_slot> live_;  // live dcm: this session's picture
  std::uint64_t mission_events_ = 0;         // live dcm: events accepted since the last reset
  double mission_performance_ = 0.0;         // live dcm: their Σ χ
  void end_mission();
};

/// A dcm_link over an in-process session: the robot and the DCM in one program, no sockets.
///
///     session_link link(d);
///     link.reset(1);
///     dcm_reply r = link.report("start_mission");
class session_link final : public dcm_link {
 public:
  explicit session_link(dcm& d) : session_(d) {}
  dcm_reply reset(std::uint64_t seed) override;
  dcm_reply report(std::string_view event, std::span<const std::string> offered = {}) override;
  dcm_reply decide(std::span<const std::string> offered = {}) override;
  void pose(const dcm_pose& where) override { session_.set_pose(where); }
  dcm_session& session() noexcept { return session_; }

 private:
  std::span<const std::string_view> views(std::span<const std::string> offered);
  dcm_session session_;
  std::vector<std::string_view> views_;
};

}  // namespace musel
