#pragma once
// The adaptive DCM's learner (private to the library): the estimate, the tests, the redesigns
// and the journal behind musel/dcm/adaptation.hpp. One mutex guards it all; the synthesis of a
// redesign runs outside it, so missions keep being counted (and robots answered) meanwhile.
#include <condition_variable>
#include <cstddef>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <thread>
#include <vector>

#include "musel/dcm/adaptation.hpp"
#include "musel/dcm/journal.hpp"

namespace musel {
class dcm;
namespace detail {

class dcm_learner {
 public:
  /// Replays the journal (installing the last supervisor it holds into `d`) and starts the
  /// worker. `policy`: the supervisor `d` starts with (none: the open plant). Throws
  /// model_error / journal_error.
  dcm_learner(dcm& d, adaptation_options options, std::optional<state_feedback> policy);
  ~dcm_learner();
  dcm_learner(const dcm_learner&) = delete;
  dcm_learner& operator=(const dcm_learner&) = delete;

  /// A mission that ran under `generation` ended: journal it, then count it.
  void commit(std::uint64_t generation, std::span<const outcome_code> outcomes);
  adaptation_status status() const;
  bool redesigning() const;
  /// A redesign from the current estimate, drifted or not.
  void request_redesign();
  /// An operator's pause: no redesign starts while held (the tests go on).
  void hold(bool held);

 private:
  void count(std::uint64_t generation, std::span<const outcome_code> outcomes);
  void test_due_and_redesign(std::unique_lock<std::mutex>& lock);
  // A supervisor to put in force, prepared without the lock (the plant does not change, and
  // only one redesign runs at a time), installed with it in time linear in what changed.
  struct prepared {
    state_feedback policy;
    std::vector<double> costs;
    automaton plant;  // with those costs
    drift_baseline baseline;
    std::vector<unsigned char> learned;  // per state: its costs came from observations
    std::vector<state_id> changed;       // states whose enabled set differs from the one in force
  };
  prepared prepare(state_feedback policy, std::vector<double> costs,
                   std::vector<unsigned char> learned,
                   const std::optional<state_feedback>& in_force) const;
  // Whether q can be tested now: enough recent visits and, once its costs are learned, a
  // complete reference and a window wholly observed after it.
  bool testable(state_id q) const;
  void install(prepared p, std::uint64_t generation);
  void replay(std::uint8_t type, std::span<const std::byte> payload);
  void journal_redesign(const redesign_record& r, const state_feedback* policy,
                        std::span<const double> costs, std::span<const unsigned char> learned);
  void worker();
  void log(std::string_view line) const;
  std::size_t period() const;

  dcm& dcm_;
  const automaton& plant_;
  adaptation_options o_;

  mutable std::mutex m_;
  std::condition_variable cv_;
  bool stopping_ = false;
  bool replaying_ = false;
  online_estimator est_;
  reference_sample ref_;                       // per state, under the generation in force
  std::vector<std::uint64_t> ref_generation_;  // per state: the generation its reference is of
  std::vector<std::uint32_t> after_ref_;       // per state: visits counted since its reference
  std::vector<unsigned char> learned_;         // per state: its costs in force were learned
  std::vector<std::uint64_t> visits_;          // per state, since the journal began
  std::vector<std::uint64_t> changed_at_;      // per state: generation its enabled set last changed
  std::vector<std::uint32_t> since_test_;      // per state: visits since its last test
  std::vector<unsigned char> queued_;          // per state: in due_
  std::vector<state_id> due_;
  std::vector<state_drift> last_;         // per state: the last test
  std::vector<state_id> source_;          // per transition
  std::optional<state_feedback> policy_;  // in force; none: the open plant
  std::vector<double> costs_in_force_;
  automaton in_force_;  // the plant with the costs in force
  drift_baseline baseline_;
  double mu_designed_ = 0.0;  // μ(initial) of the policy in force, its costs
  std::vector<redesign_record> redesigns_;
  std::uint64_t missions_ = 0, events_ = 0, tests_ = 0, replayed_ = 0;
  double alpha_spent_ = 0.0;
  bool redesign_running_ = false;
  bool requested_ = false;
  bool held_ = false;
  std::string paused_;
  std::uint64_t not_journaled_ = 0;
  std::vector<std::byte> buffer_;  // a record's payload, reused
  std::unique_ptr<journal> journal_;
  std::thread thread_;
};

}  // namespace detail
}  // namespace musel
