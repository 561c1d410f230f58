// libFuzzer target for the DCM's protocol (docs/protocol.md): every input line goes to one
// connection on the robot plant; each must get exactly one reply, a JSON object with a
// "type", and nothing may throw, crash or hang. "load" is disabled (it would read files). The
// DCM adapts (synchronously, small windows), so counting, tests, redesigns and the
// "adaptation" reply are fuzzed too, and the live view's picture (poses included) is kept.
#include <cstdint>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "musel/dcm/protocol.hpp"
#include "musel/dcm/session.hpp"
#include "musel/io/model_file.hpp"

namespace {

musel::dcm& robot_dcm() {
  static musel::dcm d([] {
    musel::dcm_server_config c;
    const std::string dir = std::string(MUSEL_SOURCE_DIR) + "/examples/robot/";
    c.plant = musel::build_plant(musel::read_model(dir + "plant.yaml"));
    musel::apply_costs(c.plant, musel::read_costs_csv(dir + "costs.csv"));
    c.decide = musel::decide_mode::sample;
    c.live = true;  // the live picture too: the robots' poses are kept
    musel::adaptation_options o;
    o.window = 40;
    o.drift.min_visits = 20;
    o.synchronous = true;
    c.adapt = o;
    return c;
  }());
  return d;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  musel::dcm_connection connection(robot_dcm(), /*allow_load=*/false);
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  while (!rest.empty() && !connection.closing()) {
    const std::size_t end = rest.find('\n');
    const std::string_view line = rest.substr(0, end);
    rest = end == std::string_view::npos ? std::string_view() : rest.substr(end + 1);
    const std::string reply = connection.handle(line);
    const nlohmann::json j = nlohmann::json::parse(reply, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("type") || !j["type"].is_string())
      std::abort();
    if (reply.find('\n') != std::string::npos) std::abort();  // one reply, one line
  }
  return 0;
}
