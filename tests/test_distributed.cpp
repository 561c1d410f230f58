// The PETSc engines against the single-machine ones, run by ctest as
// `mpirun -n 2 --oversubscribe test_distributed` (and on 1 and 3 ranks). Every rank builds the
// same plant (seeded), keeps its block of rows, and compares its part of the answer with the
// single-machine answer it computes itself: μ within the sum of the two certified bounds, the
// policy equal (or, where two actions tie, its μ within the bounds).
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <mpi.h>
#include <unistd.h>

#include <cmath>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <tuple>

#include "musel/compose/compose.hpp"
#include "musel/distributed/compose.hpp"
#include "musel/distributed/petsc.hpp"
#include "musel/generate/generate.hpp"
#include "musel/io/binary_plant.hpp"
#include "musel/io/model_file.hpp"
#include "musel/measure/measure.hpp"
#include "musel/synth/synthesize.hpp"
#include "support/models.hpp"

using namespace musel;
using namespace musel::distributed;

namespace {

int rank_of() {
  int r = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &r);
  return r;
}
int size_of() {
  int s = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &s);
  return s;
}

row_block my_rows(const automaton& g) {
  auto [first, last] = rank_rows(g.num_states(), rank_of(), size_of());
  return slice_rows(g, first, last);
}

// μ of the PETSc engine on this rank's rows against measure() on the whole plant.
void expect_same_measure(const automaton& g, double tolerance, const std::string& what) {
  measure_options o;
  o.tolerance = tolerance;
  const measure_result single = measure(g, o);
  ASSERT_EQ(single.report.status, solve_status::converged) << what;
  const row_block rows = my_rows(g);
  const petsc_measure_result dist = petsc_measure(rows, o);
  EXPECT_EQ(dist.report.status, solve_status::converged) << what;
  EXPECT_LE(dist.report.error_bound, tolerance) << what;
  EXPECT_EQ(dist.ranks, size_of());
  ASSERT_EQ(dist.mu.size(), rows.num_rows());
  const double allowed = single.report.error_bound + dist.report.error_bound;
  double worst = 0.0;
  for (std::size_t i = 0; i < rows.num_rows(); ++i)
    worst = std::max(worst, std::abs(dist.mu[i] - single.mu[rows.first + i]));
  EXPECT_LE(max_over_ranks(worst), allowed) << what;
  // τ is a property of the plant, reduced over ranks: the same on every rank and as measure's.
  EXPECT_EQ(dist.report.max_row_sum, single.report.max_row_sum) << what;
}

TEST(PetscMeasure, RandomChainsMatchTheSingleMachineSolver) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const automaton g = random_chain(3000, 10, 0.90, 0.99, 0.0, seed);
    expect_same_measure(g, 1e-10, "chain seed " + std::to_string(seed));
  }
}

// 40 000 states: state ids of 16 bits, so that the ghost list's radix sort takes two passes
// (the chains above need one).
TEST(PetscMeasure, ALargerChainMatchesTheSingleMachineSolver) {
  const automaton g = random_chain(40000, 10, 0.90, 0.99, 0.0, 4);
  expect_same_measure(g, 1e-10, "chain of 40000 states");
}

TEST(PetscMeasure, RandomPlantsMatchTheSingleMachineSolver) {
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    const automaton g = random_plant(40 + 7 * seed, 5, 2, 0.6, seed);
    expect_same_measure(g, 1e-12, "plant seed " + std::to_string(seed));
  }
}

TEST(PetscMeasure, RobotPlantMatchesTheSingleMachineSolver) {
  expect_same_measure(musel::fixtures::costed_robot_plant(), 1e-12, "robot");
}

TEST(PetscMeasure, KnownAnswerOfTheThreeStateMachine) {
  // Ray's three-state example (docs/theory.md): μ(q0) = 15/77 whatever the row split.
  auto events = std::make_shared<event_table>();
  const event_id a = events->add("a", true), b = events->add("b", true);
  automaton_builder bld(events);
  const state_id s0 = bld.add_state("q0", 0.0), s1 = bld.add_state("q1", 0.5),
                 s2 = bld.add_state("q2", -0.25);
  bld.set_initial(s0);
  bld.add_transition(s0, a, s1, 0.5);
  bld.add_transition(s0, b, s2, 0.3);
  bld.add_transition(s1, a, s0, 0.4);
  bld.add_transition(s1, b, s2, 0.4);
  bld.add_transition(s2, a, s0, 0.2);
  bld.add_transition(s2, b, s1, 0.6);
  const automaton g = std::move(bld).build();
  const measure_result single = measure(g);
  measure_options o;
  o.tolerance = 1e-13;
  const row_block rows = my_rows(g);
  const petsc_measure_result dist = petsc_measure(rows, o);
  const std::vector<double> all = gather_on_root(dist.mu);
  if (rank_of() == 0) {
    ASSERT_EQ(all.size(), 3u);
    for (std::size_t s = 0; s < 3; ++s)
      EXPECT_NEAR(all[s], single.mu[s], single.report.error_bound + dist.report.error_bound);
  }
}

TEST(PetscMeasure, InvalidCostsAreTheSameErrorOnEveryRank) {
  automaton g = random_plant(30, 4, 2, 0.7, 5);
  // The last state's first transition gets cost 1: invalid on whichever rank owns it.
  std::vector<double> c(g.costs().begin(), g.costs().end());
  state_id bad = no_state;
  for (state_id s = static_cast<state_id>(g.num_states()); s-- > 0;)
    if (!g.out(s).empty()) {
      bad = s;
      break;
    }
  ASSERT_NE(bad, no_state);
  c[g.offsets()[bad]] = 1.0;
  g.set_costs(c);
  const row_block rows = my_rows(g);
  try {
    petsc_measure(rows);
    FAIL() << "no error for a cost of 1";
  } catch (const model_error& e) {
    EXPECT_NE(std::string(e.what()).find("state " + std::to_string(bad)), std::string::npos)
        << e.what();
  }
}

// The PETSc policy against synthesize(): the same enabled flags, or at a tie the same μ.
void expect_same_synthesis(const automaton& g, const synthesis_options& o,
                           const std::string& what) {
  const synthesis_result single = synthesize(g, o);
  ASSERT_TRUE(single.converged) << what;
  const row_block rows = my_rows(g);
  const petsc_synthesis_result dist = petsc_synthesize(rows, o);
  EXPECT_TRUE(dist.converged) << what;
  EXPECT_LE(dist.certificate, o.tolerance) << what;
  ASSERT_EQ(dist.enabled.size(), rows.transitions.size());
  const std::uint64_t base = g.offsets()[rows.first];
  std::size_t differ = 0;
  for (std::size_t k = 0; k < rows.transitions.size(); ++k)
    differ += (dist.enabled[k] != 0) != single.policy.enabled[base + k];
  const double allowed =
      single.last_solve.error_bound + dist.last_solve.error_bound + 2 * o.tolerance;
  double worst = 0.0;
  for (std::size_t i = 0; i < rows.num_rows(); ++i)
    worst = std::max(worst, std::abs(dist.mu[i] - single.mu[rows.first + i]));
  EXPECT_LE(max_over_ranks(worst), allowed) << what;
  // Differences only where actions tie, which the μ check covers; count them to see.
  double differ_total = max_over_ranks(static_cast<double>(differ));
  if (differ_total > 0) std::cout << what << ": " << differ_total << " flags differ (ties)\n";
  EXPECT_LE(differ_total, 0.0) << what;
}

TEST(PetscSynthesize, RandomPlantsMatchSynthesize) {
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    const automaton g = random_plant(60 + 5 * seed, 6, 3, 0.6, seed);
    synthesis_options o;
    expect_same_synthesis(g, o, "redistribute seed " + std::to_string(seed));
    o.conv = convention::selfloop;
    expect_same_synthesis(g, o, "selfloop seed " + std::to_string(seed));
  }
}

TEST(PetscSynthesize, RobotMatchesSynthesize) {
  const automaton g = musel::fixtures::costed_robot_plant();
  synthesis_options o;
  expect_same_synthesis(g, o, "robot optimal");
  o.rule = synthesis_rule::paper;
  expect_same_synthesis(g, o, "robot paper");
}

TEST(PetscSynthesize, ControllableChainMatchesSynthesize) {
  const automaton g = random_chain(2000, 6, 0.90, 0.99, 0.5, 4);
  expect_same_synthesis(g, synthesis_options{}, "chain");
}

// The canonical form of an automaton: states renumbered in BFS order from the initial state,
// each state's transitions in event order (as CSR stores them), with χ and marking; the
// event names, so that two event tables compare by name.
struct canonical {
  std::vector<std::tuple<std::size_t, std::string, std::size_t>> edges;
  std::vector<double> chi;
  std::vector<int> marked;
  std::size_t states = 0;
  bool operator==(const canonical&) const = default;
};

canonical canonical_form(const automaton& g) {
  canonical c;
  if (g.initial() == no_state) return c;
  std::vector<std::size_t> order(g.num_states(), static_cast<std::size_t>(-1));
  std::deque<state_id> queue{g.initial()};
  order[g.initial()] = 0;
  std::size_t next = 1;
  while (!queue.empty()) {
    const state_id s = queue.front();
    queue.pop_front();
    c.chi.push_back(g.chi(s));
    c.marked.push_back(g.marked(s) ? 1 : 0);
    for (const auto& t : g.out(s)) {
      if (order[t.target] == static_cast<std::size_t>(-1)) {
        order[t.target] = next++;
        queue.push_back(t.target);
      }
      c.edges.emplace_back(order[s], g.events().name(t.event), order[t.target]);
    }
  }
  c.states = next;
  return c;
}

// g with every event but `keep` renamed prefix + name, on a table of its own (the AGV's
// second copy when nothing is kept).
automaton renamed(const automaton& g, const std::string& prefix, const std::string& keep = "") {
  auto table = std::make_shared<event_table>();
  for (event_id e = 0; e < g.events().size(); ++e) {
    const std::string& name = g.events().name(e);
    table->add(name == keep ? name : prefix + name, g.events().controllable(e));
  }
  automaton::parts p;
  p.name = prefix + g.name();
  p.events = table;
  p.alphabet.resize(g.events().size());
  for (event_id e = 0; e < g.events().size(); ++e) p.alphabet[e] = g.in_alphabet(e) ? 1 : 0;
  p.offsets.assign(g.offsets().begin(), g.offsets().end());
  p.transitions.assign(g.transitions().begin(), g.transitions().end());
  p.chi.assign(g.chi().begin(), g.chi().end());
  for (state_id s = 0; s < g.num_states(); ++s) p.marked.push_back(g.marked(s) ? 1 : 0);
  p.initial = g.initial();
  return automaton::from_parts(std::move(p));
}

void expect_same_composition(const std::vector<const automaton*>& parts, std::size_t batch,
                             const std::string& what) {
  const composition single = compose(parts);
  // A product worth distributing: more states than ranks, so that every rank owns some.
  EXPECT_GE(single.plant.num_states(), 10u) << what;
  distributed_compose_options o;
  o.batch = batch;
  const distributed_composition dist = compose_distributed(parts, o);
  EXPECT_EQ(dist.rows.num_states, single.plant.num_states()) << what;
  EXPECT_EQ(dist.num_transitions, single.plant.num_transitions()) << what;
  // Every tuple a rank owns is one of the product's, with the product's χ.
  const automaton gathered = gather_plant(dist);
  if (rank_of() == 0) {
    ASSERT_EQ(gathered.num_states(), single.plant.num_states()) << what;
    EXPECT_TRUE(canonical_form(gathered) == canonical_form(single.plant)) << what;
    EXPECT_EQ(gathered.num_marked(), single.plant.num_marked()) << what;
  }
}

TEST(DistributedCompose, RobotComponentsMatchCompose) {
  const model m = read_model(musel::fixtures::example_file("robot/plant.yaml"));
  std::vector<const automaton*> parts;
  for (const auto& c : m.components) parts.push_back(&c);
  expect_same_composition(parts, 1u << 16, "robot");
  expect_same_composition(parts, 3, "robot, batches of 3");
}

TEST(DistributedCompose, AgvLikeSelfProductMatchesCompose) {
  // A random automaton and its renamed copy: all events interleave (bench_compose's "self").
  for (std::uint64_t seed : {1u, 2u}) {
    const automaton a = random_plant(25, 10, 5, 0.5, seed);
    const automaton b = renamed(a, "b_");
    expect_same_composition({&a, &b}, 64, "agv-like seed " + std::to_string(seed));
  }
}

TEST(DistributedCompose, RandomSynchronisingComponentsMatchCompose) {
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    // Three parts that synchronise on one event each: a and b on c0, a and c on u0.
    const automaton a = random_plant(12, 4, 2, 0.7, seed);
    const automaton b = renamed(random_plant(9, 4, 2, 0.7, seed + 100), "b_", "c0");
    const automaton c = renamed(random_plant(7, 4, 2, 0.7, seed + 200), "c_", "u0");
    expect_same_composition({&a, &b, &c}, 1 + seed * 7, "random seed " + std::to_string(seed));
  }
}

// A path every rank agrees on (rank 0's pid), in the build folder.
std::filesystem::path shared_temp(const std::string& stem) {
  long pid = rank_of() == 0 ? static_cast<long>(::getpid()) : 0;
  MPI_Bcast(&pid, 1, MPI_LONG, 0, MPI_COMM_WORLD);
  return std::filesystem::path(MUSEL_BINARY_DIR) / fmt::format("{}-{}.mbp", stem, pid);
}

TEST(DistributedCompose, TheBinaryPlantWrittenByAllRanksReadsBackAsTheProduct) {
  // The AGV-like product written with MPI-IO: read_binary_plant checks every section's CRC
  // (joined from the ranks' pieces), the layout and every index; the plant is compose()'s.
  const automaton a = random_plant(30, 10, 5, 0.5, 3);
  const automaton b = renamed(a, "b_");
  const distributed_composition dist = compose_distributed({&a, &b});
  const auto file = shared_temp("mpi-product");
  write_binary_plant_mpi(dist.rows, dist.name, dist.alphabet, file);
  MPI_Barrier(MPI_COMM_WORLD);
  if (rank_of() == 0) {
    const automaton back = read_binary_plant(file);
    const composition single = compose({&a, &b});
    EXPECT_TRUE(canonical_form(back) == canonical_form(single.plant));
    EXPECT_EQ(back.alphabet(), single.plant.alphabet());
    EXPECT_EQ(back.name(), single.plant.name());
  }
  // Every rank's rows read back by the row-block reader are the rows it wrote, when the
  // blocks are the same (rank_rows of the count: the composition's blocks are not, so compare
  // against the whole plant read once).
  const row_block mine = read_rows(file, rank_of(), size_of());
  const automaton whole = read_binary_plant(file);
  const row_block expected = slice_rows(whole, mine.first, mine.last);
  EXPECT_EQ(mine.offsets, expected.offsets);
  EXPECT_EQ(mine.transitions, expected.transitions);
  EXPECT_EQ(mine.chi, expected.chi);
  EXPECT_EQ(mine.marked, expected.marked);
  EXPECT_EQ(mine.initial, expected.initial);
  MPI_Barrier(MPI_COMM_WORLD);
  if (rank_of() == 0) std::filesystem::remove(file);
}

TEST(DistributedCompose, ACostedPlantWrittenByAllRanksIsMeasuredFromItsRows) {
  // A chain with costs, sliced, written by every rank with MPI-IO, read back by blocks of rows
  // and measured with PETSc: μ within the bounds of measure() on the chain.
  const automaton g = random_chain(1500, 6, 0.9, 0.99, 0.3, 9);
  const row_block rows = my_rows(g);
  const auto file = shared_temp("mpi-chain");
  std::vector<unsigned char> alphabet(g.events().size());
  for (event_id e = 0; e < g.events().size(); ++e) alphabet[e] = g.in_alphabet(e) ? 1 : 0;
  write_binary_plant_mpi(rows, g.name(), alphabet, file);
  MPI_Barrier(MPI_COMM_WORLD);
  const row_block back = read_rows(file, rank_of(), size_of());
  EXPECT_EQ(back.costs, rows.costs);
  measure_options o;
  o.tolerance = 1e-11;
  const petsc_measure_result pm = petsc_measure(back, o);
  const measure_result sm = measure(g, o);
  double worst = 0.0;
  for (std::size_t i = 0; i < back.num_rows(); ++i)
    worst = std::max(worst, std::abs(pm.mu[i] - sm.mu[back.first + i]));
  EXPECT_LE(max_over_ranks(worst), pm.report.error_bound + sm.report.error_bound);
  MPI_Barrier(MPI_COMM_WORLD);
  if (rank_of() == 0) {
    EXPECT_EQ(read_binary_plant(file).num_transitions(), g.num_transitions());
    std::filesystem::remove(file);
  }
}

TEST(DistributedCompose, TheProductIsMeasuredOnTheRanksItLivesOn) {
  // Compose on the ranks, give the product costs row by row, measure it with PETSc: the same
  // μ as composing and measuring on one machine with the same costs (a function of the tuple).
  const automaton a = random_plant(20, 6, 3, 0.5, 11);
  const automaton b = renamed(a, "b_");
  distributed_composition dist = compose_distributed({&a, &b});
  auto cost_of = [](const state_id* tuple, std::size_t out_degree) {
    return 0.9 / static_cast<double>(out_degree) * (1.0 + 0.1 * ((tuple[0] + tuple[1]) % 2)) / 1.1;
  };
  row_block& rows = dist.rows;
  rows.costs.resize(rows.transitions.size());
  for (std::size_t i = 0; i < rows.num_rows(); ++i)
    for (auto k = rows.offsets[i]; k < rows.offsets[i + 1]; ++k)
      rows.costs[k] = cost_of(dist.origin.data() + 2 * i, rows.offsets[i + 1] - rows.offsets[i]);
  const petsc_measure_result pm = petsc_measure(rows);
  composition single = compose({&a, &b});
  std::vector<double> costs(single.plant.num_transitions());
  for (state_id s = 0; s < single.plant.num_states(); ++s)
    for (auto k = single.plant.offsets()[s]; k < single.plant.offsets()[s + 1]; ++k)
      costs[k] = cost_of(single.tuple(s).data(), single.plant.out(s).size());
  single.plant.set_costs(costs);
  const measure_result sm = measure(single.plant);
  // Match rows by tuple: the single-machine product's state of each of this rank's tuples.
  std::map<std::pair<state_id, state_id>, state_id> by_tuple;
  for (state_id s = 0; s < single.plant.num_states(); ++s)
    by_tuple[{single.tuple(s)[0], single.tuple(s)[1]}] = s;
  double worst = 0.0;
  for (std::size_t i = 0; i < rows.num_rows(); ++i) {
    const state_id s = by_tuple.at({dist.origin[2 * i], dist.origin[2 * i + 1]});
    worst = std::max(worst, std::abs(pm.mu[i] - sm.mu[s]));
  }
  EXPECT_LE(max_over_ranks(worst), pm.report.error_bound + sm.report.error_bound);
}

}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  petsc_session session;
  // Every rank prints its own results (a failure on rank 1 shows where it happened).
  const int failed = RUN_ALL_TESTS();
  int any = failed;
  MPI_Allreduce(&failed, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  return any;
}
