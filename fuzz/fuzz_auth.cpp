// libFuzzer target for the DCM's authenticated handshake (docs/protocol.md, "Authentication")
// and the auth file's parser. Input: the first line is parsed as an auth file (flow-style
// YAML fits on one line), the rest are request lines to a connection on the robot plant under
// two fixed tokens. Every line gets one JSON reply with a "type";
// before a valid hello nothing but an unauthorized error may come back; nothing may throw,
// crash or hang.
#include <cstdint>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "musel/dcm/auth.hpp"
#include "musel/dcm/protocol.hpp"
#include "musel/dcm/session.hpp"
#include "musel/error.hpp"
#include "musel/io/model_file.hpp"

namespace {

musel::dcm& robot_dcm() {
  static musel::dcm d([] {
    musel::dcm_server_config c;
    const std::string dir = std::string(MUSEL_SOURCE_DIR) + "/examples/robot/";
    c.plant = musel::build_plant(musel::read_model(dir + "plant.yaml"));
    musel::apply_costs(c.plant, musel::read_costs_csv(dir + "costs.csv"));
    return c;
  }());
  return d;
}

const musel::dcm_auth& tokens() {
  static const musel::dcm_auth a = musel::dcm_auth::parse(
      "musel-auth: 1\ntokens:\n"
      "  - {name: robot-1, role: robot, token: robot-token-0123456789}\n"
      "  - {name: alice, role: operator, token: operator-token-abcdefghij}\n",
      "tokens");
  return a;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  const std::size_t first = rest.find('\n');
  try {  // the auth file's parser: located errors only
    musel::dcm_auth::parse(std::string(rest.substr(0, first)), "fuzz");
  } catch (const musel::parse_error&) {
  }
  rest = first == std::string_view::npos ? std::string_view() : rest.substr(first + 1);
  musel::dcm_connection connection(robot_dcm(), /*allow_load=*/false, musel::dcm_max_line,
                                   &tokens());
  bool authenticated = false;
  while (!rest.empty() && !connection.closing()) {
    const std::size_t end = rest.find('\n');
    const std::string_view line = rest.substr(0, end);
    rest = end == std::string_view::npos ? std::string_view() : rest.substr(end + 1);
    const std::string reply = connection.handle(line);
    const nlohmann::json j = nlohmann::json::parse(reply, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("type") || !j["type"].is_string())
      std::abort();
    if (!authenticated && j["type"] != "hello" && j.value("code", "") != "unauthorized")
      std::abort();  // something answered before a token
    if (!authenticated && j.contains("state_name")) std::abort();  // the model leaked
    authenticated = connection.principal().has_value();
  }
  return 0;
}
