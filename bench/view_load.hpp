#pragma once
// The load of the live-view benchmarks (bench_http_view, http_view_clients): the simulated
// robot and the simulated page.
#include <httplib.h>

#include <atomic>
#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/dcm/client.hpp"

namespace musel::bench {

/// The robot takes the DCM's decision, else a random uncontrollable event of its plant state,
/// and starts a new mission every 30 events or where no uncontrollable event is defined.
/// The event to report after `reply` at the robot's k-th step, or none: reset then.
inline std::optional<std::string> next_robot_event(const automaton& g, const dcm_reply& reply,
                                                   int k, std::mt19937_64& rng) {
  if (reply.decision) return *reply.decision;
  std::vector<event_id> unc;
  for (const transition& t : g.out(static_cast<state_id>(reply.plant_state)))
    if (!g.events().controllable(t.event)) unc.push_back(t.event);
  if (unc.empty() || k % 30 == 29) return std::nullopt;
  return g.events().name(unc[rng() % unc.size()]);
}

/// A page: reads /api/stream on `port` until `stop`, and for every update calls `on_update`
/// and fetches what its `changed` names, as the page does. The names are found by a string
/// search (a browser's own JSON parsing is not the server's work).
template <class F>
void read_page(int port, const std::atomic<bool>& stop, F&& on_update) {
  httplib::Client stream("127.0.0.1", port);
  httplib::Client fetch("127.0.0.1", port);
  stream.set_read_timeout(30, 0);
  std::string buffer;
  stream.Get("/api/stream", [&](const char* data, std::size_t n) {
    buffer.append(data, n);
    for (std::size_t end; (end = buffer.find("\n\n")) != std::string::npos;) {
      const std::string block = buffer.substr(0, end);
      buffer.erase(0, end + 2);
      const auto at = block.find("data: ");
      if (at == std::string::npos) continue;
      on_update();
      const std::string_view text = std::string_view(block).substr(at + 6);
      const auto from = text.find("\"changed\":[");
      const auto to = text.find(']', from);
      if (from == std::string_view::npos || to == std::string_view::npos) continue;
      const std::string_view names = text.substr(from, to - from);
      for (const char* w : {"identification", "performance", "supervisor"})
        if (names.find(w) != std::string_view::npos) fetch.Get((std::string("/api/") + w).c_str());
    }
    return !stop.load();
  });
}

}  // namespace musel::bench
