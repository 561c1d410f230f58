#pragma once
/// Distributed synchronous composition over MPI (docs/scale.md): the product G1 ‖ … ‖ Gn
/// explored with every product state owned by one rank (by a hash of its tuple), successors
/// sent to their owners in batches (MPI_Alltoallv), so that the product never exists on one
/// machine. Same semantics as compose() (musel/compose/compose.hpp): accessible states only,
/// χ the clamped sum, marked iff every component is, no costs; no state names. Every rank
/// passes the same (small) components. Built with -DMUSEL_WITH_PETSC=ON, in
/// musel::distributed; needs MPI to be running (a petsc_session, or MPI_Init).
///
///     distributed_composition c = compose_distributed({&g1, &g2});
///     // c.rows: this rank's block [first, last) of the product, global numbering
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <span>
#include <string>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/distributed/petsc.hpp"

namespace musel::distributed {

struct distributed_compose_options {
  /// States each rank expands per round before the exchange (the batch): bounds the send
  /// buffers to about batch × out-degree tuples.
  std::size_t batch = 1u << 16;
  /// Stop with compose_limit_error (on every rank) once the product has more states (0: only
  /// the 2^32 − 2 of a state_id).
  std::size_t max_states = 0;
};

/// This rank's part of the product. Rank r holds the states it owns, numbered
/// [first, last) globally: the global numbering is the ranks' blocks in rank order (a prefix
/// sum of the per-rank counts), each block in the order its owner discovered its states.
struct distributed_composition {
  row_block rows;                       ///< costs empty
  std::string name;                     ///< as compose() names the product
  std::vector<unsigned char> alphabet;  ///< one flag per event of rows.events
  std::size_t arity = 0;
  std::vector<state_id> origin;     ///< origin[i * arity + k]: component k's state in row i
  std::size_t num_transitions = 0;  ///< of the whole product
  std::size_t rounds = 0;           ///< exchange rounds until termination
  std::size_t sent_tuples = 0;      ///< successor tuples this rank sent (to itself included)
  double seconds = 0.0;
};

/// Explores the product on every rank of MPI_COMM_WORLD (collective). Rounds: each rank expands
/// up to `batch` unexpanded states, sends each successor tuple to its owner, the owners look it
/// up or add it and answer with its local number; the round ends when every answer is back. It
/// terminates when a global sum says no rank has an unexpanded state left: every message of a
/// round has been received inside the round (the exchange is collective), so an empty frontier
/// everywhere at the end of a round is the end. Throws model_error as compose() does
/// (alphabets that disagree on controllability, no parts) and compose_limit_error.
distributed_composition compose_distributed(std::span<const automaton* const> parts,
                                            const distributed_compose_options& options = {});
distributed_composition compose_distributed(std::initializer_list<const automaton*> parts,
                                            const distributed_compose_options& options = {});

/// The whole product on rank 0 (an automaton with the global numbering), an empty automaton
/// elsewhere: for tests and for writing a small product in a text format. Collective.
automaton gather_plant(const distributed_composition& c);

}  // namespace musel::distributed

namespace musel::distributed {

/// Writes a distributed plant as one binary plant (.mbp, musel/io/binary_plant.hpp) with
/// MPI-IO, each rank its own rows (offsets, transitions, costs when every rank has them, χ,
/// marking) at the offsets binary_plant_layout gives, rank 0 the event table, the alphabet
/// and the header; each section's CRC-32 is the ranks' pieces joined with zlib's
/// crc32_combine in rank order. No rank holds more than its rows. Atomic: a temporary file
/// beside `file`, renamed by rank 0 once every rank has written. Collective; throws
/// std::runtime_error (on every rank) when a write fails, model_error for counts the format
/// cannot hold (binary_plant_layout::of).
void write_binary_plant_mpi(const row_block& rows, const std::string& name,
                            std::span<const unsigned char> alphabet,
                            const std::filesystem::path& file);

/// This rank's block of rows of a binary plant (rank_rows of its state count), read with
/// read_binary_plant_rows: only the header, the event table and these rows are read. Throws
/// parse_error as the binary reader does (on the ranks that find it).
row_block read_rows(const std::filesystem::path& file, int rank, int size);

}  // namespace musel::distributed
