#pragma once
/// The robot's side of the DES control module (DCM): what the continuous control module
/// (CVCM) needs from it. The robot reports every event it observes or starts, and executes the
/// decision the DCM answers with. Implemented over TCP by tcp_link (musel/dcm/client.hpp, the
/// JSON-lines protocol of docs/protocol.md) and in process by session_link (musel/dcm/session.hpp),
/// which share the same session logic, so a mission gives the same events through either.
#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace musel {

/// The DCM's answer to a reset, an event or a request for a decision.
struct dcm_reply {
  /// False when the DCM refused the request (an unknown event, an event impossible in the
  /// current state, ...); the DCM's state is then unchanged and `enabled`/`decision` describe
  /// the unchanged state.
  bool ok = true;
  std::string error;    ///< the error code of docs/protocol.md ("impossible_event", ...)
  std::string message;  ///< what went wrong, for people
  /// The DCM's state after the request: the plant state (id and name) and, for an automaton
  /// supervisor, the supervisor's state id.
  std::size_t plant_state = 0;
  std::string state_name;
  std::optional<std::size_t> supervisor_state;
  /// The controllable events the supervisor enables at that state and the plant defines.
  std::vector<std::string> enabled;
  /// The command the DCM decides on, one of `enabled` (restricted to the robot's offer when it
  /// gave one), or nothing: no controllable event there, or the supervisor enables none of
  /// the offer (the robot then waits and asks again after its next event).
  std::optional<std::string> decision;
};

/// Thrown by a link when the DCM cannot be reached any more (connection refused or closed,
/// no answer within the link's timeout). The robot stops its motors and ends the mission.
class dcm_unavailable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Where the robot is (the live view's arena, docs/protocol.md "pose"): position and heading
/// in the arena's frame and units (the Enki arena: cm, radians counter-clockwise from +x).
struct dcm_pose {
  double x = 0.0;
  double y = 0.0;
  double angle = 0.0;
  friend bool operator==(const dcm_pose&, const dcm_pose&) = default;
};

/// One session with the DCM.
class dcm_link {
 public:
  virtual ~dcm_link() = default;
  /// Starts a mission: the DCM returns to the plant's (and supervisor's) initial state and
  /// draws its decisions from `seed` from now on.
  virtual dcm_reply reset(std::uint64_t seed) = 0;
  /// Reports an event: a finding or outcome of the robot (C/D), or a command it has started
  /// (the decision it was given). `offered`: the commands the robot can start now, when it
  /// is at a decision point (empty: any the supervisor enables).
  virtual dcm_reply report(std::string_view event, std::span<const std::string> offered = {}) = 0;
  /// Asks again for a decision at the current state, without an event (after waiting).
  virtual dcm_reply decide(std::span<const std::string> offered = {}) = 0;
  /// Whether the DCM is still there, without waiting: false once the link knows the DCM is
  /// gone (a closed connection). The robot asks between events, so that it stops when the
  /// DCM goes away, not at its next event, which may be minutes later. Never throws.
  virtual bool probe() { return true; }
  /// The robot's pose, sent with its next report or decide (the optional `pose` field):
  /// the DCM keeps the latest per session for its live view. Links that carry no pose
  /// ignore it; a pose is sent at most once.
  virtual void pose(const dcm_pose& /*where*/) {}
};

}  // namespace musel
