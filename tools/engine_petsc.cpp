// --engine petsc: options, then one call of musel::distributed per command; gathering on rank 0.
#include "engine_petsc.hpp"

#include <fmt/format.h>

#include <iostream>

#include "common.hpp"
#include "musel/io/model_file.hpp"
#ifdef MUSEL_WITH_PETSC
#include "musel/distributed/petsc.hpp"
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
}  // namespace

std::optional<measure_result> measure_on_petsc(const automaton& plant, const measure_options& o,
                                               const engine_options& e,
                                               const std::optional<std::filesystem::path>& csv) {
  distributed::petsc_session session;
  quiet_unless_root(session.rank());
  distributed::petsc_options po;
  po.ksp = e.ksp;
  auto [first, last] = distributed::rank_rows(plant.num_states(), session.rank(), session.size());
  const distributed::row_block rows = distributed::slice_rows(plant, first, last);
  distributed::petsc_measure_result d = distributed::petsc_measure(rows, o, po);
  measure_result r;
  r.report = d.report;
  if (e.per_rank && csv) {
    std::string out = "state_index,mu,chi,error_bound\n";
    for (std::size_t i = 0; i < rows.num_rows(); ++i)
      out += fmt::format("{},{},{},{}\n", first + i, d.mu[i], rows.chi[i], d.report.error_bound);
    write_file_atomically(csv->string() + "." + std::to_string(session.rank()), out);
    if (session.rank() != 0) return std::nullopt;
    r.mu = std::move(d.mu);
    return r;
  }
  r.mu = distributed::gather_on_root(d.mu);
  if (session.rank() != 0) return std::nullopt;
  return r;
}

std::optional<synthesis_result> synthesize_on_petsc(const automaton& plant,
                                                    const synthesis_options& o,
                                                    const engine_options& e) {
  distributed::petsc_session session;
  quiet_unless_root(session.rank());
  distributed::petsc_options po;
  po.ksp = e.ksp;
  auto [first, last] = distributed::rank_rows(plant.num_states(), session.rank(), session.size());
  const distributed::row_block rows = distributed::slice_rows(plant, first, last);
  distributed::petsc_synthesis_result d = distributed::petsc_synthesize(rows, o, po);
  std::vector<double> mu = distributed::gather_on_root(d.mu);
  std::vector<unsigned char> enabled = distributed::gather_on_root(d.enabled);
  if (session.rank() != 0) return std::nullopt;
  synthesis_result r;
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
  return r;
}
#else
std::optional<measure_result> measure_on_petsc(const automaton&, const measure_options&,
                                               const engine_options& e,
                                               const std::optional<std::filesystem::path>&) {
  check_engine(e);
  return std::nullopt;
}

std::optional<synthesis_result> synthesize_on_petsc(const automaton&, const synthesis_options&,
                                                    const engine_options& e) {
  check_engine(e);
  return std::nullopt;
}
#endif

}  // namespace musel::cli
