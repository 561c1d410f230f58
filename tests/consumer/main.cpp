// Builds the worked example of docs/theory.md §2 through the installed headers and library.
#include <cmath>
#include <cstdio>
#include <musel/automaton/automaton.hpp>
#include <musel/measure/measure.hpp>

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
  return std::abs(mu - 15.0 / 77.0) < 1e-12 ? 0 : 1;
}
