// Runs the paper's robot through the installed musel::robot: the shipped plant and scenario,
// 20 missions of the open plant, the same missions twice (seeded), and μ of the open plant
// under the shipped costs.
#include <cstdio>
#include <musel/io/model_file.hpp>
#include <musel/robot/sim/evaluate.hpp>

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const std::string dir = argv[1];
  const musel::automaton plant = musel::build_plant(musel::read_model(dir + "/plant.yaml"));
  const musel::simulator sim(musel::read_scenario(dir + "/scenario.yaml"), plant);
  musel::automaton costed = plant;
  musel::apply_costs(costed, musel::read_costs_csv(dir + "/costs.csv"));
  const musel::contender g = musel::null_contender(costed);
  const musel::evaluation a = musel::evaluate_supervisors(sim, {g}, {.missions = 20, .seed = 7});
  const musel::evaluation b = musel::evaluate_supervisors(sim, {g}, {.missions = 20, .seed = 7});
  std::printf("20 missions: %zu events, mu(initial) = %.6f\n", a.rows[0].events,
              a.rows[0].mu_initial.value_or(0.0));
  return a.rows[0].events == b.rows[0].events && a.rows[0].events > 0 ? 0 : 1;
}
