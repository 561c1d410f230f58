// A DCM with the live view and an arena, for the browser test of the arena canvas
// (web/test/live_arena.test.mjs). `musel serve` has no arena (only `musel paper --live`, whose
// robots are Enki's and move by themselves): here the test's own robots send the poses, so it
// knows where each must be drawn.
//
//   web_arena_server PLANT.yaml COSTS.csv ARENA.yaml
//
// Prints one JSON line {"port": robot port, "http": "http://127.0.0.1:P"} and serves until its
// standard input closes.
#include <iostream>
#include <string>

#include "musel/dcm/http_view.hpp"
#include "musel/dcm/server.hpp"
#include "musel/io/model_file.hpp"
#include "musel/robot/enki/arena.hpp"
#include "musel/robot/testbed/testbed.hpp"
#include "view_assets.hpp"

int main(int argc, char** argv) {
  using namespace musel;
  if (argc != 4) {
    std::cerr << "usage: web_arena_server PLANT.yaml COSTS.csv ARENA.yaml\n";
    return 2;
  }
  try {
    automaton g = build_plant(read_model(argv[1]));
    apply_costs(g, read_costs_csv(argv[2]));
    dcm_server server(dcm_server_config{.plant = std::move(g), .live = true},
                      dcm_server_options{.max_sessions_per_peer = 0});
    server.start();
    http_view view(server.model(), {.assets = view_assets(),
                                    .arena = arena_geometry_json(read_arena_scenario(argv[3]))});
    view.start();
    std::cout << "{\"port\": " << server.port() << ", \"http\": \"http://127.0.0.1:" << view.port()
              << "\"}" << std::endl;
    // Until the test closes the pipe (or dies): no signal handling needed.
    for (std::string line; std::getline(std::cin, line);) {
    }
    view.stop();
    server.stop();
  } catch (const std::exception& e) {
    std::cerr << "web_arena_server: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
