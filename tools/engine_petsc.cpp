// --engine petsc: options, then one call of musel::distributed per command; gathering on rank 0.
#include "engine_petsc.hpp"

#include <fmt/format.h>

#include <iostream>

#include "common.hpp"
#include "musel/io/model_file.hpp"
#ifdef MUSEL_WITH_PETSC
#include "musel/distributed/compose.hpp"
#include "musel/distributed/petsc.hpp"
#include "musel/io/binary_plant.hpp"
#endif

namespace musel::cli {

void add_engine_options(CLI::App& cmd, engine_options& e, bool per_rank) {
  cmd.add_option("--engine", e.engine,
                 "local (this machine) or petsc (PETSc over MPI: run under mpirun -n N; "
                 "docs/scale.md)")
      ->check(CLI::IsMember({"local", "petsc"}))
      ->capture_default_str();
  cmd.add_option("--ksp", e.ksp, "The PETSc engine's Krylov solver: bcgs (BiCGSTAB) or gmres")
      ->check(CLI::IsMember({"bcgs", "gmres"}))
      ->capture_default_str();
  if (per_rank)
    cmd.add_flag("--per-rank", e.per_rank,
                 "With --engine petsc and --csv FILE: every rank writes its rows to FILE.<rank> "
                 "(state_index,mu,chi,error_bound) instead of gathering them on rank 0");
}

void check_engine(const engine_options& e) {
  if (e.engine != "petsc") {
    if (e.per_rank) throw usage_error("--per-rank applies to --engine petsc only");
    if (e.ksp != "bcgs") throw usage_error("--ksp applies to --engine petsc only");
    return;
  }
#ifndef MUSEL_WITH_PETSC
  throw usage_error(
      "--engine petsc: this musel was built without the PETSc engine; configure with "
      "-DMUSEL_WITH_PETSC=ON (needs PETSc and MPI: Debian petsc-dev, or scripts/setup.sh)");
#endif
}

#ifdef MUSEL_WITH_PETSC
namespace {
// Only rank 0 speaks: the other ranks' output (results, warnings, the same errors) is dropped.
void quiet_unless_root(int rank) {
  if (rank == 0) return;
  std::cout.setstate(std::ios::badbit);
  std::cerr.setstate(std::ios::badbit);
}

// This rank's rows; `whole` keeps the plant on rank 0 when it was read whole anyway.
distributed::row_block rows_of(const plant_source& src, const distributed::petsc_session& session,
                               automaton& whole) {
  distributed::row_block rows;
  if (is_binary_plant_path(src.model) && !src.costs_override) {
    rows = distributed::read_rows(src.model, session.rank(), session.size());
  } else {
    whole = src.load();
    auto [first, last] = distributed::rank_rows(whole.num_states(), session.rank(), session.size());
    rows = distributed::slice_rows(whole, first, last);
    if (session.rank() != 0) whole = automaton();
  }
  if (rows.initial == no_state)
    throw model_error(src.model.string() + ": the plant has no initial state");
  return rows;
}

}  // namespace

std::optional<petsc_run<measure_result>> measure_on_petsc(
    const plant_source& src, const measure_options& o, const engine_options& e,
    const std::optional<std::filesystem::path>& csv) {
  distributed::petsc_session session;
  quiet_unless_root(session.rank());
  distributed::petsc_options po;
  po.ksp = e.ksp;
  petsc_run<measure_result> run;
  const distributed::row_block rows = rows_of(src, session, run.plant);
  run.states = rows.num_states;
  distributed::petsc_measure_result d = distributed::petsc_measure(rows, o, po);
  run.result.report = d.report;
  if (e.per_rank && csv) {
    std::string out = "state_index,mu,chi,error_bound\n";
    for (std::size_t i = 0; i < rows.num_rows(); ++i)
      out +=
          fmt::format("{},{},{},{}\n", rows.first + i, d.mu[i], rows.chi[i], d.report.error_bound);
    write_file_atomically(csv->string() + "." + std::to_string(session.rank()), out);
    if (session.rank() != 0) return std::nullopt;
    run.result.mu = std::move(d.mu);
    return run;
  }
  run.result.mu = distributed::gather_on_root(d.mu);
  if (session.rank() != 0) return std::nullopt;
  if (run.plant.num_states() != rows.num_states) run.plant = src.load();
  return run;
}

std::optional<petsc_run<synthesis_result>> synthesize_on_petsc(const plant_source& src,
                                                               const synthesis_options& o,
                                                               const engine_options& e) {
  distributed::petsc_session session;
  quiet_unless_root(session.rank());
  distributed::petsc_options po;
  po.ksp = e.ksp;
  petsc_run<synthesis_result> run;
  const distributed::row_block rows = rows_of(src, session, run.plant);
  run.states = rows.num_states;
  distributed::petsc_synthesis_result d = distributed::petsc_synthesize(rows, o, po);
  std::vector<double> mu = distributed::gather_on_root(d.mu);
  std::vector<unsigned char> enabled = distributed::gather_on_root(d.enabled);
  if (session.rank() != 0) return std::nullopt;
  if (run.plant.num_states() != rows.num_states) run.plant = src.load();
  synthesis_result& r = run.result;
  r.rule = o.rule;
  r.conv = o.conv;
  r.single = o.single;
  r.allow_deadlock = o.allow_deadlock;
  r.iterations = std::move(d.iterations);
  r.mu = std::move(mu);
  r.policy.enabled.assign(enabled.begin(), enabled.end());
  r.converged = d.converged;
  r.certificate = d.certificate;
  r.certificate_state = d.certificate_state;
  r.last_solve = d.last_solve;
  r.warnings = std::move(d.warnings);
  return run;
}

std::optional<mpi_compose_summary> compose_on_mpi(
    const std::vector<automaton>& parts, const std::optional<std::filesystem::path>& output,
    std::size_t max_states, const common_options& common) {
  distributed::petsc_session session;
  quiet_unless_root(session.rank());
  std::vector<const automaton*> ptrs;
  for (const auto& p : parts) ptrs.push_back(&p);
  distributed::distributed_compose_options o;
  o.max_states = max_states;
  const distributed::distributed_composition c = distributed::compose_distributed(ptrs, o);
  if (output && is_binary_plant_path(*output)) {
    distributed::write_binary_plant_mpi(c.rows, c.name, c.alphabet, *output);
  } else if (output) {
    const automaton whole = distributed::gather_plant(c);
    if (session.rank() == 0) write_output(whole, *output, common);
  }
  const double largest = distributed::max_over_ranks(static_cast<double>(c.rows.num_rows()));
  const double seconds = distributed::max_over_ranks(c.seconds);
  if (session.rank() != 0) return std::nullopt;
  mpi_compose_summary s;
  s.states = c.rows.num_states;
  s.transitions = c.num_transitions;
  s.rounds = c.rounds;
  s.ranks = session.size();
  s.seconds = seconds;
  s.largest_rank_states = static_cast<std::size_t>(largest);
  return s;
}
#else
std::optional<mpi_compose_summary> compose_on_mpi(const std::vector<automaton>&,
                                                  const std::optional<std::filesystem::path>&,
                                                  std::size_t, const common_options&) {
  engine_options e;
  e.engine = "petsc";
  check_engine(e);
  return std::nullopt;
}

std::optional<petsc_run<measure_result>> measure_on_petsc(
    const plant_source&, const measure_options&, const engine_options& e,
    const std::optional<std::filesystem::path>&) {
  check_engine(e);
  return std::nullopt;
}

std::optional<petsc_run<synthesis_result>> synthesize_on_petsc(const plant_source&,
                                                               const synthesis_options&,
                                                               const engine_options& e) {
  check_engine(e);
  return std::nullopt;
}
#endif

}  // namespace musel::cli
