#pragma once
/// On-line adaptation in the DCM (docs/adaptation.md): the running estimate of the event costs
/// from every session's missions, the (ε, δ) drift test state by state as visits arrive, the
/// redesign off the I/O threads when a state drifted, and the journal (--state-dir) that keeps
/// all of it across a crash. A dcm built with dcm_server_config::adapt owns one of these; its
/// sessions hand it each mission when the mission ends (at the next reset, or the session's end).
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "musel/identify/online.hpp"
#include "musel/synth/synthesize.hpp"

namespace musel {

struct adaptation_options {
  /// The recent visits per state the estimate rests on (a sliding window; --forget). 0 keeps
  /// every visit since the state's enabled set last changed.
  std::size_t window = 500;
  /// ε, δ, min_visits and tests per window of the drift test.
  drift_options drift;
  /// The residue θ of the estimate, as in `musel identify --theta`.
  double theta = 0.01;
  /// The synthesis of a redesign: its rule, single and allow_deadlock (the convention is the
  /// DCM's). Warm-started from the policy in force.
  synthesis_options synthesis;
  /// Where the journal and its lock live; empty: nothing is kept across a restart.
  std::filesystem::path state_dir;
  /// fdatasync the journal at every mission's end (off only in benchmarks that say so).
  bool sync_journal = true;
  /// Threads the worker's synthesis may use (OpenMP). 1 by default: on a small machine the
  /// other core answers the robots meanwhile.
  int redesign_threads = 1;
  /// Redesign on the thread that ended the mission, before its reset is answered: the same
  /// swaps for the same missions (the experiment). Off (the server): on a worker thread.
  bool synchronous = false;
  /// Called at the start of every redesign, on the thread that runs it (tests: a slow one).
  std::function<void()> before_redesign;
  /// One line per redesign, pause and journal warning (no newline). Any thread.
  std::function<void(std::string_view)> log;
};

/// A state whose drift triggered a redesign.
struct moved_state {
  state_id state = 0;
  std::size_t visits = 0;  ///< recent visits
  double statistic = 0.0;  ///< largest |estimate − expected| over its outcomes
  double threshold = 0.0;
  /// Which test: false, the design check (against the costs in force); true, the drift test
  /// (against the reference observed under the supervisor in force, of reference_visits).
  bool against_reference = false;
  std::size_t reference_visits = 0;
};

struct redesign_record {
  /// The generation it made; 0 when it failed (the old supervisor stays).
  std::uint64_t generation = 0;
  std::uint64_t mission = 0;  ///< missions counted when it was triggered
  std::string time;           ///< UTC, ISO 8601
  bool ok = false;
  std::string error;  ///< why it failed
  std::vector<moved_state> moved;
  /// μ(initial) of the supervisor that was in force, under the costs it was designed from
  /// and under the new ones; and of the new supervisor under the new ones.
  double mu_initial_designed = 0.0;
  double mu_initial_before = 0.0;
  double mu_initial_after = 0.0;
  std::size_t evaluations = 0;  ///< policy evaluations of the synthesis
  double seconds = 0.0;         ///< the synthesis
};

/// Everything `{"type":"adaptation"}` reports.
struct adaptation_status {
  adaptation_options options;  ///< log and hooks empty
  std::uint64_t missions = 0;  ///< missions counted (not empty, journaled when there is one)
  std::uint64_t events = 0;    ///< outcomes counted
  /// N(q) per plant state, counted since the journal began (every visit, forgotten or not).
  std::vector<std::uint64_t> visits;
  /// Per plant state: recent visits, the last test (tested false: not yet, or too few
  /// visits) and the accuracy (Hoeffding half-width at 1 − δ of the recent visits).
  std::vector<std::size_t> recent_visits;
  std::vector<state_drift> last_test;
  std::vector<double> accuracy;
  /// Per transition: the estimate (per visit, as observed under the supervisor in force),
  /// what the baseline expects, and the costs in force.
  std::vector<double> estimate;
  std::vector<double> expected;
  std::vector<double> costs_in_force;
  /// Per plant state: its costs in force were learned (it gets the drift test, not the design
  /// check), and the visits in its reference sample so far.
  std::vector<unsigned char> learned;
  std::vector<std::size_t> reference_visits;
  std::vector<redesign_record> redesigns;
  bool redesign_running = false;
  /// Σ α of the tests so far: a bound on the expected false redesigns of a stationary run.
  double alpha_spent = 0.0;
  std::uint64_t tests = 0;
  /// "" while learning; else why it is paused (the journal cannot be written).
  std::string paused;
  /// An operator holds the redesigns (dcm::hold_adaptation): none starts meanwhile.
  bool held = false;
  std::uint64_t missions_not_journaled = 0;
  /// The journal: its file ("" without --state-dir), records and bytes, and what the start
  /// replayed.
  std::string journal;
  std::uint64_t journal_records = 0;
  std::uint64_t journal_bytes = 0;
  std::uint64_t replayed_missions = 0;
};

/// A redesign as the `adaptation` reply and the journal carry it (docs/protocol.md).
nlohmann::ordered_json redesign_to_json(const redesign_record& r, const automaton& plant);

/// The plant-state outcome a session records: transition t, or t = plant.num_transitions() + q
/// for an event the model does not allow at q (counted into θ(q)).
using outcome_code = std::uint32_t;

}  // namespace musel
