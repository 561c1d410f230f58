#pragma once
/// What the live view (musel serve --http, musel/dcm/http_view.hpp) reads of a DCM, kept by
/// the DCM itself when it is built with dcm_server_config::live: a picture of every open
/// session, the identification counts of every session's events, the performance of the
/// missions per supervisor generation. The sessions write it as they answer (a per-session
/// mutex nobody else holds but a snapshot's copy, and relaxed atomic counters); readers take
/// snapshots. Without `live` none of it exists and a session pays one pointer test.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/dcm/link.hpp"

namespace musel {

/// An event a session accepted, at its time (seconds since the DCM started).
struct live_event {
  event_id event = 0;
  double time = 0.0;
};

/// One open session, as the fleet table shows it.
struct live_session {
  std::uint64_t id = 0;
  /// Its token's holder (--auth), else the robot's address and port.
  std::string robot;
  state_id state = 0;
  std::optional<state_id> supervisor_state;  ///< none for state feedback and the open plant
  std::vector<event_id> enabled;             ///< controllable events enabled, ascending ids
  std::vector<event_id> disabled;            ///< defined at the state, disabled by the supervisor
  std::optional<event_id> decision;          ///< the last reply's
  std::vector<live_event> last_events;       ///< newest last, at most live_last_events
  std::uint64_t missions = 0;                ///< missions ended (non-empty ones)
  /// Uncontrollable events accepted (the environment's answers), per event id, sparse.
  std::vector<std::pair<event_id, std::uint64_t>> outcomes;
  std::uint64_t generation = 0;  ///< the supervisor generation it runs
  /// The robot's latest reported pose (the protocol's `pose` field); none before one.
  std::optional<dcm_pose> pose;
};

inline constexpr std::size_t live_last_events = 10;
/// A series keeps at most this many points: past it, every other point is dropped and the
/// sampling stride doubles (the first and the latest point always stay).
inline constexpr std::size_t live_max_points = 512;

struct live_fleet {
  double time = 0.0;  ///< seconds since the DCM started
  std::vector<live_session> sessions;
};

/// A point of a series: after `missions` missions, the value.
using live_point = std::pair<std::uint64_t, double>;

/// π̃ as the sessions showed it: n(q,σ)/N(q), N(q) the departures from q (its transitions
/// taken and the unmodelled events reported there).
struct live_identification {
  std::vector<std::uint64_t> departures;  ///< N(q), per plant state
  std::vector<std::uint64_t> counts;      ///< n(q,σ), per plant transition
  struct series {
    std::size_t transition = 0;  ///< index into plant.transitions()
    std::vector<live_point> points;
  };
  /// The tracked entries: the transitions of the first states (breadth first from the initial
  /// state) with two events or more, at most live_tracked_entries, sampled at every mission's end.
  std::vector<series> tracked;
  struct unmodelled_event {
    state_id state = 0;
    std::string event;
    std::uint64_t count = 0;
  };
  std::vector<unmodelled_event> unmodelled;  ///< by state, then name
  std::uint64_t missions = 0;
};
inline constexpr std::size_t live_tracked_entries = 12;

/// Cumulative performance (Σ χ of the states entered) of the missions per supervisor
/// generation, each point at the mission count (over every generation) it ended at.
struct live_performance {
  struct generation_series {
    std::uint64_t generation = 0;
    std::string name;
    std::vector<live_point> points;
    std::uint64_t missions = 0;
    double cumulative = 0.0;
  };
  std::vector<generation_series> generations;  ///< by generation
  std::uint64_t missions = 0;
};

namespace detail {
class live_slot;
}

/// The live state of one dcm (dcm::live()).
class dcm_live {
 public:
  dcm_live(const automaton& plant, std::chrono::steady_clock::time_point started);
  ~dcm_live();
  dcm_live(const dcm_live&) = delete;
  dcm_live& operator=(const dcm_live&) = delete;

  /// Snapshots: copies taken under the locks, a few microseconds per session.
  live_fleet fleet() const;
  live_identification identification() const;
  live_performance performance() const;
  /// Counters that grow when the fleet changes (every answered request) and when a mission
  /// ends: a reader compares them to what it saw to know what to fetch again.
  std::uint64_t fleet_changes() const noexcept { return fleet_changes_.load(); }
  std::uint64_t missions() const noexcept { return missions_.load(); }
  double seconds() const;

  // The session side (dcm_session calls these; not for other callers).
  std::shared_ptr<detail::live_slot> open(std::uint64_t id);
  void close(const std::shared_ptr<detail::live_slot>& slot);
  void set_robot(detail::live_slot& slot, std::string name);
  void set_pose(detail::live_slot& slot, const dcm_pose& where);
  /// After every answered request: the session's state, enabled and decision, and the event
  /// it accepted (if any) through plant transition `transition`.
  void update(detail::live_slot& slot, state_id state, std::optional<state_id> sup_state,
              std::span<const event_id> enabled, std::optional<event_id> decision,
              std::uint64_t generation, std::optional<std::size_t> transition);
  /// An event the model does not allow at `state` (or does not know).
  void unmodelled(state_id state, std::string_view event);
  /// A mission ended with `performance` under `generation` (`name`).
  void mission_ended(detail::live_slot& slot, std::uint64_t generation, const std::string& name,
                     double performance);

 private:
  const automaton& plant_;
  std::chrono::steady_clock::time_point started_;
  std::vector<unsigned char> controllable_;  // per event of the table
  std::unique_ptr<std::atomic<std::uint64_t>[]> departures_;
  std::unique_ptr<std::atomic<std::uint64_t>[]> counts_;
  std::vector<state_id> source_;      // per transition
  std::vector<std::size_t> tracked_;  // transitions
  std::atomic<std::uint64_t> fleet_changes_{0};
  std::atomic<std::uint64_t> missions_{0};

  mutable std::mutex slots_mutex_;  // the open sessions
  std::map<std::uint64_t, std::shared_ptr<detail::live_slot>> slots_;

  // A series of at most live_max_points: every stride-th point, and the latest.
  struct sampler {
    std::vector<live_point> points;
    std::uint64_t stride = 1;
    bool tail = false;  // the last point is the latest, off the stride
    void add(std::uint64_t k, live_point p);
  };
  struct generation_state {
    std::uint64_t generation = 0;
    std::string name;
    std::uint64_t missions = 0;
    double cumulative = 0.0;
    sampler points;
  };

  mutable std::mutex m_;                       // series, performance, unmodelled
  std::vector<sampler> series_;                // per tracked entry
  std::vector<generation_state> generations_;  // by generation
  std::map<std::pair<state_id, std::string>, std::uint64_t> unmodelled_;
};

}  // namespace musel
