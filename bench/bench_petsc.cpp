// The PETSc engines' scaling (bench/README.md, "PETSc engine"). Under mpirun:
//
//   bench_petsc chain N [K]       every rank generates random_chain(N, K) (seed 1), keeps its
//                                 block of rows, and solves μ with PETSc to 1e-10; rank 0
//                                 prints the build and solve times, iterations, the bound and
//                                 the largest peak resident set of a rank
//   bench_petsc single N [K]      the same chain solved by measure() on this machine (bicgstab,
//                                 1e-10, OpenMP threads as OMP_NUM_THREADS says)
//   bench_petsc file PLANT.mbp    every rank reads its rows of a binary plant (read_rows) and
//                                 solves with PETSc, as `chain`
//   bench_petsc single-file PLANT.mbp   read_binary_plant, then measure() as `single`
//   bench_petsc compose N         the AGV-like product (a random N-state automaton with 10
//                                 events, out-degree 5, and its renamed copy: N² states)
//                                 explored by compose_distributed; states/s per rank
//   bench_petsc compose-single N  the same product by compose() (names off), for comparison
//
// Each prints one line of `key=value` fields, for bench/README.md.
#include <fmt/format.h>
#include <mpi.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <iostream>
#include <random>
#include <string>

#include "musel/compose/compose.hpp"
#include "musel/distributed/compose.hpp"
#include "musel/distributed/petsc.hpp"
#include "musel/generate/generate.hpp"
#include "musel/io/binary_plant.hpp"
#include "musel/measure/measure.hpp"

using namespace musel;
using namespace musel::distributed;

namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double peak_mb() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0.0;
}

double load_average() {
  std::ifstream f("/proc/loadavg");
  double l = 0.0;
  f >> l;
  return l;
}

// As bench_compose's random_automaton: every state reachable, up to `degree` distinct events
// per state with random targets; events prefix0 .. prefix9 on a table of its own.
automaton agv_part(std::size_t states, const std::string& prefix) {
  std::mt19937_64 rng(7);
  auto table = std::make_shared<event_table>();
  const std::size_t events = 10, degree = 5;
  for (std::size_t e = 0; e < events; ++e) table->add(prefix + std::to_string(e), e % 2 == 0);
  automaton_builder b(table);
  for (std::size_t s = 0; s < states; ++s) b.add_state({}, s == 0 ? 0.5 : 0.0);
  std::vector<std::vector<unsigned char>> used(states, std::vector<unsigned char>(events, 0));
  std::vector<std::size_t> out(states, 0);
  auto uniform = [&](std::size_t n) {
    return std::uniform_int_distribution<std::size_t>(0, n - 1)(rng);
  };
  for (std::size_t s = 1; s < states; ++s) {
    for (;;) {
      const std::size_t from = uniform(s);
      if (out[from] >= degree) continue;
      std::size_t e = uniform(events);
      while (used[from][e]) e = (e + 1) % events;
      used[from][e] = 1;
      ++out[from];
      b.add_transition(static_cast<state_id>(from), static_cast<event_id>(e),
                       static_cast<state_id>(s));
      break;
    }
  }
  for (std::size_t s = 0; s < states; ++s)
    while (out[s] < degree) {
      std::size_t e = uniform(events);
      while (used[s][e]) e = (e + 1) % events;
      used[s][e] = 1;
      ++out[s];
      b.add_transition(static_cast<state_id>(s), static_cast<event_id>(e),
                       static_cast<state_id>(uniform(states)));
    }
  b.set_initial(0);
  return std::move(b).build();
}

int run(int argc, char** argv, int rank, int size) {
  const std::string what = argc > 1 ? argv[1] : "";
  if (what == "file" || what == "single-file") {
    if (argc < 3) return 2;
    measure_options o;
    o.tolerance = 1e-10;
    auto t0 = std::chrono::steady_clock::now();
    if (what == "single-file") {
      const automaton g = read_binary_plant(argv[2]);
      const double read = since(t0);
      o.method = solver_method::bicgstab;
      const measure_result r = measure(g, o);
      std::cout << fmt::format(
          "engine=single states={} transitions={} read_s={:.2f} setup_s={:.3f} solve_s={:.3f} "
          "iterations={} bound={:.3g} peak_MB={:.0f} load={:.2f}\n",
          g.num_states(), g.num_transitions(), read, r.report.setup_seconds,
          r.report.seconds - r.report.setup_seconds, r.report.iterations, r.report.error_bound,
          peak_mb(), load_average());
      return r.report.status == solve_status::converged ? 0 : 1;
    }
    const row_block rows = read_rows(argv[2], rank, size);
    const double read = max_over_ranks(since(t0));
    MPI_Barrier(MPI_COMM_WORLD);
    const auto t1 = std::chrono::steady_clock::now();
    const petsc_measure_result r = petsc_measure(rows, o);
    const double wall = max_over_ranks(since(t1));
    const double peak = max_over_ranks(peak_mb());
    // The set-up's parts, the slowest rank's each: the ghost list, the two CSR blocks, PETSc's
    // assembly (ghost compaction, scatter), the values of the solve.
    const double ghosts = max_over_ranks(r.ghost_seconds);
    const double pattern = max_over_ranks(r.pattern_seconds);
    const double assembly = max_over_ranks(r.build_seconds - r.ghost_seconds - r.pattern_seconds);
    const double values = max_over_ranks(r.report.setup_seconds - r.build_seconds);
    if (rank == 0)
      std::cout << fmt::format(
          "engine=petsc ranks={} ksp={} states={} read_s={:.2f} ghosts_s={:.3f} pattern_s={:.3f} "
          "assembly_s={:.3f} values_s={:.3f} build_s={:.3f} setup_s={:.3f} solve_s={:.3f} "
          "wall_s={:.3f} iterations={} bound={:.3g} max_rank_peak_MB={:.0f} load={:.2f}\n",
          r.ranks, r.ksp, rows.num_states, read, ghosts, pattern, assembly, values, r.build_seconds,
          r.report.setup_seconds, r.report.seconds - r.report.setup_seconds, wall,
          r.report.iterations, r.report.error_bound, peak, load_average());
    return r.report.status == solve_status::converged ? 0 : 1;
  }
  const std::size_t n = argc > 2 ? std::stoul(argv[2]) : 1000000;
  const std::size_t k = argc > 3 ? std::stoul(argv[3]) : 10;
  if (what == "chain" || what == "single") {
    auto t0 = std::chrono::steady_clock::now();
    row_block rows;
    measure_options o;
    o.tolerance = 1e-10;
    if (what == "single") {
      const automaton g = random_chain(n, k);
      const double gen = since(t0);
      o.method = solver_method::bicgstab;
      const measure_result r = measure(g, o);
      std::cout << fmt::format(
          "engine=single states={} transitions={} generate_s={:.2f} setup_s={:.3f} "
          "solve_s={:.3f} iterations={} bound={:.3g} peak_MB={:.0f} load={:.2f}\n",
          g.num_states(), g.num_transitions(), gen, r.report.setup_seconds,
          r.report.seconds - r.report.setup_seconds, r.report.iterations, r.report.error_bound,
          peak_mb(), load_average());
      return r.report.status == solve_status::converged ? 0 : 1;
    }
    {
      const automaton g = random_chain(n, k);
      auto [first, last] = rank_rows(n, rank, size);
      rows = slice_rows(g, first, last);
    }
    const double gen = max_over_ranks(since(t0));
    MPI_Barrier(MPI_COMM_WORLD);
    const auto t1 = std::chrono::steady_clock::now();
    const petsc_measure_result r = petsc_measure(rows, o);
    const double wall = max_over_ranks(since(t1));
    const double peak = max_over_ranks(peak_mb());
    if (rank == 0)
      std::cout << fmt::format(
          "engine=petsc ranks={} ksp={} states={} generate_s={:.2f} build_s={:.3f} "
          "setup_s={:.3f} solve_s={:.3f} wall_s={:.3f} iterations={} bound={:.3g} "
          "max_rank_peak_MB={:.0f} load={:.2f}\n",
          r.ranks, r.ksp, n, gen, r.build_seconds, r.report.setup_seconds,
          r.report.seconds - r.report.setup_seconds, wall, r.report.iterations,
          r.report.error_bound, peak, load_average());
    return r.report.status == solve_status::converged ? 0 : 1;
  }
  if (what == "compose-single") {
    const automaton a = agv_part(n, "a"), b = agv_part(n, "b");
    compose_options co;
    co.name_states = false;
    const auto t0 = std::chrono::steady_clock::now();
    const composition c = compose({&a, &b}, co);
    const double wall = since(t0);
    std::cout << fmt::format(
        "engine=compose states={} transitions={} wall_s={:.2f} states_per_s={:.3g} "
        "peak_MB={:.0f} load={:.2f}\n",
        c.plant.num_states(), c.plant.num_transitions(), wall,
        static_cast<double>(c.plant.num_states()) / wall, peak_mb(), load_average());
    return 0;
  }
  if (what == "compose") {
    const automaton a = agv_part(n, "a"), b = agv_part(n, "b");
    MPI_Barrier(MPI_COMM_WORLD);
    const auto t0 = std::chrono::steady_clock::now();
    const distributed_composition c = compose_distributed({&a, &b});
    const double wall = max_over_ranks(since(t0));
    const double most = max_over_ranks(static_cast<double>(c.rows.num_rows()));
    const double peak = max_over_ranks(peak_mb());
    if (rank == 0)
      std::cout << fmt::format(
          "engine=mpi ranks={} states={} transitions={} rounds={} wall_s={:.2f} "
          "states_per_s={:.3g} states_per_s_per_rank={:.3g} most_on_a_rank={:.0f} "
          "max_rank_peak_MB={:.0f} load={:.2f}\n",
          size, c.rows.num_states, c.num_transitions, c.rounds, wall,
          static_cast<double>(c.rows.num_states) / wall,
          static_cast<double>(c.rows.num_states) / wall / size, most, peak, load_average());
    return 0;
  }
  if (rank == 0) std::cerr << "usage: bench_petsc chain|single|compose N [K]\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  int code = 0;
  {
    petsc_session session;
    code = run(argc, argv, session.rank(), session.size());
  }
  return code;
}
