// Builds the worked example of docs/theory.md §2 through the installed headers and library,
// and writes a DCM journal (which links zlib, a private dependency of a static libmusel).
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <musel/automaton/automaton.hpp>
#include <musel/dcm/journal.hpp>
#include <musel/measure/measure.hpp>
#include <nlohmann/json.hpp>
#include <string>

int main() {
  auto events = std::make_shared<musel::event_table>();
  auto a = events->add("a", true), b = events->add("b"), f = events->add("f"),
       r = events->add("r", true);
  musel::automaton_builder builder(events, "machine");
  auto idle = builder.add_state("idle", 0.2), busy = builder.add_state("busy"),
       down = builder.add_state("down", -1.0);
  builder.set_initial(idle);
  builder.add_transition(idle, a, busy, 0.5);
  builder.add_transition(busy, b, idle, 0.4);
  builder.add_transition(busy, f, down, 0.1);
  builder.add_transition(down, r, idle, 0.6);
  musel::automaton g = std::move(builder).build();
  double mu = musel::measure(g).mu[idle];
  std::printf("mu(idle) = %.15g\n", mu);

  const auto dir = std::filesystem::temp_directory_path() /
                   ("musel-consumer-journal-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::uint64_t replayed = 0;
  for (int pass = 0; pass < 2; ++pass) {
    musel::journal j(dir, nlohmann::json{{"states", 3}},
                     [&](std::uint8_t, std::span<const std::byte>) { ++replayed; });
    const std::byte event[4] = {};
    j.append(1, event);
    if (j.sync()) return 1;
  }
  std::filesystem::remove_all(dir);
  std::printf("journal records replayed = %llu\n", static_cast<unsigned long long>(replayed));
  return std::abs(mu - 15.0 / 77.0) < 1e-12 && replayed == 1 ? 0 : 1;
}
