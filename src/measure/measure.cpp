#include "musel/measure/measure.hpp"

#include <fmt/format.h>
#include <Eigen/SparseCore>
#include <Eigen/SparseLU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <new>
#include <optional>
#include <utility>

#ifdef __linux__
#include <sys/mman.h>
#endif

#ifdef _OPENMP
#include <omp.h>
#endif

#include "musel/error.hpp"
#include "util/memory.hpp"
#include "util/timer.hpp"

namespace musel {

std::string to_string(solver_method m) {
  switch (m) {
    case solver_method::automatic:
      return "automatic";
    case solver_method::direct:
      return "direct";
    case solver_method::gauss_seidel:
      return "gauss-seidel";
    case solver_method::bicgstab:
      return "bicgstab";
  }
  return "unknown";
}

solver_method parse_solver_method(const std::string& name) {
  if (name == "auto") return solver_method::automatic;
  for (auto m : {solver_method::automatic, solver_method::direct, solver_method::gauss_seidel,
                 solver_method::bicgstab})
    if (to_string(m) == name) return m;
  throw model_error(
      fmt::format("unknown solver method '{}'{}; use automatic, direct, "
                  "gauss-seidel or bicgstab",
                  name, did_you_mean(name, {"automatic", "direct", "gauss-seidel", "bicgstab"})));
}

std::string to_string(solve_status s) {
  switch (s) {
    case solve_status::converged:
      return "converged";
    case solve_status::not_converged:
      return "not-converged";
    case solve_status::failed:
      return "failed";
  }
  return "unknown";
}

namespace {

constexpr double eps = std::numeric_limits<double>::epsilon();

// Costs in messages: 15 significant digits hide the binary noise of a sum (0.5 + 0.55 shows
// as 1.05) and can only round a sum that is not below 1 to a value that is not below 1.
std::string number(double x) {
  return fmt::format("{:.15g}", x);
}

[[noreturn]] void throw_missing_costs(const automaton& g) {
  throw model_error(g.name().empty()
                        ? std::string("no event costs: the measure needs a cost on every "
                                      "transition")
                        : fmt::format("automaton '{}' has no event costs: the measure needs a "
                                      "cost on every transition",
                                      g.name()));
}

using detail::clock_type;
using detail::seconds_since;

// Contiguous row ranges of roughly equal work (rows plus entries). The partition depends only
// on the matrix, never on the thread count, and reductions combine the per-range partial
// results in range order, so every solve is bitwise reproducible whatever OMP_NUM_THREADS is.
// Threads take ranges dynamically, which keeps both cores busy when other work slows one.
std::vector<std::size_t> partition_rows(std::span<const std::uint64_t> row_ptr, std::size_t parts) {
  const std::size_t n = row_ptr.size() - 1;
  const double total = static_cast<double>(row_ptr[n] + n);
  std::vector<std::size_t> bounds(parts + 1, n);
  bounds[0] = 0;
  for (std::size_t c = 1; c < parts; ++c) {
    const double want = total * static_cast<double>(c) / static_cast<double>(parts);
    std::size_t lo = bounds[c - 1], hi = n;
    while (lo < hi) {
      const std::size_t mid = lo + (hi - lo) / 2;
      if (static_cast<double>(row_ptr[mid] + mid) < want)
        lo = mid + 1;
      else
        hi = mid;
    }
    bounds[c] = lo;
  }
  return bounds;
}

std::size_t chunk_count(std::size_t rows, std::size_t entries) {
  return std::clamp<std::size_t>((rows + entries) / 65536, 1, 256);
}

int max_threads() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

int thread_index() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

// Large arrays on 2 MiB pages where the kernel offers them (THP in "madvise" mode): the solvers
// gather from vectors of tens of MB at random, and with 4 KiB pages nearly every gather also
// misses the TLB (bench/README.md). They are mapped and unmapped directly, so a solve gives
// its memory back to the system when it returns.
template <class T>
struct huge_page_allocator {
  using value_type = T;
  static constexpr std::size_t page = detail::huge_page_bytes;
  huge_page_allocator() = default;
  template <class U>
  huge_page_allocator(const huge_page_allocator<U>&) noexcept {}
  static bool big(std::size_t n) { return n * sizeof(T) >= 2 * page; }
  static std::size_t rounded(std::size_t n) { return (n * sizeof(T) + page - 1) / page * page; }
  T* allocate(std::size_t n) {
    if (!big(n)) return static_cast<T*>(::operator new(n * sizeof(T)));
    const std::size_t bytes = rounded(n);
#ifdef __linux__
    // Map one page more than needed and trim both ends so the array starts on a 2 MiB boundary.
    void* raw =
        mmap(nullptr, bytes + page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (raw == MAP_FAILED) throw std::bad_alloc();
    auto* base = static_cast<char*>(raw);
    char* start = base + (page - reinterpret_cast<std::uintptr_t>(base) % page) % page;
    if (start > base) munmap(base, static_cast<std::size_t>(start - base));
    if (base + bytes + page > start + bytes)
      munmap(start + bytes, static_cast<std::size_t>(base + bytes + page - (start + bytes)));
    detail::advise_huge_pages(start, bytes);
    return reinterpret_cast<T*>(start);
#else
    void* p = std::aligned_alloc(page, bytes);
    if (!p) throw std::bad_alloc();
    return static_cast<T*>(p);
#endif
  }
  void deallocate(T* p, std::size_t n) noexcept {
    if (!big(n)) return ::operator delete(p);
#ifdef __linux__
    munmap(p, rounded(n));
#else
    std::free(p);
#endif
  }
  // resize() leaves elements uninitialised (every user writes before it reads): fresh pages
  // are zero already, and another pass of zeros over 100 MB would cost more than several of
  // the solver's vector steps.
  template <class U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... A>
  void construct(U* p, A&&... a) {
    ::new (static_cast<void*>(p)) U(std::forward<A>(a)...);
  }
  friend bool operator==(const huge_page_allocator&, const huge_page_allocator&) {
    return true;
  }
};
template <class T>
using big_vector = std::vector<T, huge_page_allocator<T>>;

// Π in tiles for the products of BiCGSTAB on large plants. With CSR the product gathers x at
// random over the whole vector, and once x outgrows the 2 MiB L2 cache nearly every gather goes
// to memory (bench/README.md). Tiles cover `panel` = subs·2^16 rows by 2^block_log2 columns;
// a panel is done block by block, so its gathers stay in one L2-sized piece of x while the
// panel's results accumulate in a thread-local buffer. Entries keep a 16-bit row index (within
// their 2^16-row sub-panel) and a 16-bit column index (within their block) in one word: 12
// bytes an entry, as in CSR. Tile order: panel, then block, then sub-panel. Parallel transitions to
// one target stay separate entries; the product sums them all the same.
struct tiled_pi {
  unsigned block_log2 = 0;
  std::size_t subs = 0, panels = 0, blocks = 0;
  big_vector<std::uint64_t> tile_ptr;
  big_vector<std::uint32_t> row_col;  // row within the sub-panel | column within the block << 16
  big_vector<double> val;

  bool active() const { return panels > 0; }
  std::size_t panel_rows() const { return subs << 16; }
};

// Π in CSR, self-loops included, plus the diagonal (self-loop costs) apart for Gauss–Seidel,
// which divides by 1 − Π[i][i]. Either the CSR or the tiles are built (has_csr).
struct pi_matrix {
  std::size_t n = 0;
  bool has_csr = false;
  tiled_pi tiled;
  big_vector<std::uint64_t> row_ptr;
  big_vector<state_id> col;
  big_vector<double> val;
  big_vector<double> diag;
  std::vector<std::size_t> chunks;  // row ranges for the parallel loops
  bool merged = false;              // parallel transitions were summed into one CSR entry
  double tau = 0.0;                 // max row sum T(q), as summed in floating point
  double tau_up = 0.0;              // τ plus the rounding error of that sum: τ_exact ≤ τ_up

  std::size_t num_chunks() const { return chunks.size() - 1; }

  // (Πx)_i, with two accumulators so the adds do not serialise the gathers.
  double row_dot(std::size_t i, const double* x) const {
    const std::uint64_t end = row_ptr[i + 1];
    std::uint64_t k = row_ptr[i];
    double a = 0.0, b = 0.0;
    for (; k + 1 < end; k += 2) {
      a += val[k] * x[col[k]];
      b += val[k + 1] * x[col[k + 1]];
    }
    if (k < end) a += val[k] * x[col[k]];
    return a + b;
  }
};

// After a parallel pass over the costs: on any invalid cost, validate_costs() throws the first
// error in state order; otherwise τ and its rounding bound are the maxima of the parts'.
void settle_costs(const automaton& g, pi_matrix& m, const std::vector<unsigned char>& bad,
                  const std::vector<double>& tau, const std::vector<double>& tau_up) {
  if (std::find(bad.begin(), bad.end(), 1) != bad.end()) {
    validate_costs(g);
    throw model_error("invalid event costs");  // validate_costs names the first offender
  }
  m.tau = m.tau_up = 0.0;
  for (double t : tau) m.tau = std::max(m.tau, t);
  for (double t : tau_up) m.tau_up = std::max(m.tau_up, t);
}

// Builds Π from the automaton's CSR in one parallel pass, in place of the transitions, summing
// the costs of parallel transitions to one target (a 64-bit filter of the targets seen in the
// row makes the search for an earlier entry rare). Rows shrink only when parallel transitions
// merge; then one sequential pass closes the gaps. Every cost is checked on the way; on any
// violation validate_costs() runs to throw the first error in state order.
pi_matrix build_pi(const automaton& g) {
  if (!g.has_costs() && g.num_transitions() > 0) throw_missing_costs(g);
  pi_matrix m;
  const std::size_t n = g.num_states();
  m.n = n;
  const auto offsets = g.offsets();
  const auto trans = g.transitions();
  const auto costs = g.costs();
  m.chunks = partition_rows(offsets, chunk_count(n, trans.size()));
  const auto num_chunks = static_cast<std::ptrdiff_t>(m.num_chunks());

  m.row_ptr.resize(n + 1);
  m.col.resize(trans.size());
  m.val.resize(trans.size());
  m.diag.resize(n);
  std::vector<double> chunk_tau(m.num_chunks(), 0.0), chunk_tau_up(m.num_chunks(), 0.0);
  std::vector<unsigned char> chunk_bad(m.num_chunks(), 0), chunk_merged(m.num_chunks(), 0);

#pragma omp parallel for schedule(dynamic, 1) if (num_chunks > 1)
  for (std::ptrdiff_t c = 0; c < num_chunks; ++c) {
    double tau = 0.0, tau_up = 0.0;
    bool bad = false, merged = false;
    for (std::size_t s = m.chunks[c]; s < m.chunks[c + 1]; ++s) {
      const std::uint64_t base = offsets[s];
      std::uint64_t filter = 0, count = 0;
      double total = 0.0, self = 0.0;
      for (std::uint64_t i = offsets[s]; i < offsets[s + 1]; ++i) {
        const double cost = costs[i];
        bad |= !(cost >= 0.0 && cost < 1.0);
        total += cost;
        const state_id t = trans[i].target;
        if (t == s) self += cost;
        const std::uint64_t bit = std::uint64_t{1} << (t & 63);
        std::uint64_t at = count;
        if (filter & bit)
          for (std::uint64_t j = 0; j < count; ++j)
            if (m.col[base + j] == t) {
              at = j;
              break;
            }
        filter |= bit;
        if (at == count) {
          m.col[base + count] = t;
          m.val[base + count] = cost;
          ++count;
        } else {
          m.val[base + at] += cost;
        }
      }
      bad |= !(total < 1.0);
      tau = std::max(tau, total);
      // A sum of d non-negative terms is off by at most (d − 1)u of itself.
      const auto d = static_cast<double>(offsets[s + 1] - offsets[s]);
      tau_up = std::max(tau_up, total * (1.0 + d * eps));
      m.diag[s] = self;
      m.row_ptr[s + 1] = count;  // the row's length for now
      merged |= count != offsets[s + 1] - offsets[s];
    }
    chunk_tau[c] = tau;
    chunk_tau_up[c] = tau_up;
    chunk_bad[c] = bad;
    chunk_merged[c] = merged;
  }
  settle_costs(g, m, chunk_bad, chunk_tau, chunk_tau_up);
  if (std::find(chunk_merged.begin(), chunk_merged.end(), 1) == chunk_merged.end()) {
    std::copy(offsets.begin(), offsets.end(), m.row_ptr.begin());
  } else {
    m.row_ptr[0] = 0;
    for (std::size_t s = 0; s < n; ++s) {
      const std::uint64_t len = m.row_ptr[s + 1], to = m.row_ptr[s];
      if (to != offsets[s]) {  // moving left, so in increasing order nothing is overwritten
        std::copy(m.col.begin() + offsets[s], m.col.begin() + offsets[s] + len, m.col.begin() + to);
        std::copy(m.val.begin() + offsets[s], m.val.begin() + offsets[s] + len, m.val.begin() + to);
      }
      m.row_ptr[s + 1] = to + len;
    }
    m.col.resize(m.row_ptr[n]);
    m.val.resize(m.row_ptr[n]);
    m.chunks = partition_rows(m.row_ptr, chunk_count(n, m.row_ptr[n]));
    m.merged = true;
  }
  m.has_csr = true;
  return m;
}

// Rewrites the values of a CSR Π built by build_pi for an automaton of g's structure, exactly as
// build_pi would write them (same chunks, same order of sums, so bitwise the same matrix and τ).
// Only for a Π without merged entries; false, with the values left half written, when g's
// structure is not Π's. Invalid costs throw as in build_pi.
bool refresh_pi(pi_matrix& m, const automaton& g) {
  if (!m.has_csr || m.merged || m.n != g.num_states() || m.col.size() != g.num_transitions())
    return false;
  if (!g.has_costs() && g.num_transitions() > 0) throw_missing_costs(g);
  const auto offsets = g.offsets();
  const auto trans = g.transitions();
  const auto costs = g.costs();
  if (!std::equal(offsets.begin(), offsets.end(), m.row_ptr.begin())) return false;
  const auto num_chunks = static_cast<std::ptrdiff_t>(m.num_chunks());
  std::vector<double> chunk_tau(m.num_chunks(), 0.0), chunk_tau_up(m.num_chunks(), 0.0);
  std::vector<unsigned char> chunk_bad(m.num_chunks(), 0), chunk_other(m.num_chunks(), 0);
#pragma omp parallel for schedule(dynamic, 1) if (num_chunks > 1)
  for (std::ptrdiff_t c = 0; c < num_chunks; ++c) {
    double tau = 0.0, tau_up = 0.0;
    bool bad = false, other = false;
    for (std::size_t s = m.chunks[c]; s < m.chunks[c + 1]; ++s) {
      double total = 0.0, self = 0.0;
      for (std::uint64_t i = offsets[s]; i < offsets[s + 1]; ++i) {
        const double cost = costs[i];
        bad |= !(cost >= 0.0 && cost < 1.0);
        total += cost;
        const state_id t = trans[i].target;
        if (t == s) self += cost;
        other |= m.col[i] != t;
        m.val[i] = cost;
      }
      bad |= !(total < 1.0);
      tau = std::max(tau, total);
      const auto d = static_cast<double>(offsets[s + 1] - offsets[s]);
      tau_up = std::max(tau_up, total * (1.0 + d * eps));
      m.diag[s] = self;
    }
    chunk_tau[c] = tau;
    chunk_tau_up[c] = tau_up;
    chunk_bad[c] = bad;
    chunk_other[c] = other;
  }
  if (std::find(chunk_other.begin(), chunk_other.end(), 1) != chunk_other.end()) return false;
  settle_costs(g, m, chunk_bad, chunk_tau, chunk_tau_up);
  return true;
}

// Whether tiles pay, and their shape. They pay once x no longer fits in L2 (2^18 states), and
// as long as a panel's gathers touch each cache line of a block's piece of x about twice or
// more: 2^16·d̄·8/n ≥ 2 for d̄ entries a row. Measured on random chains with d̄ = 10
// (bench/README.md): one 2^16-row sub-panel a panel and blocks of 2^14 columns (128 KiB of x,
// 512 KiB of accumulators) beat CSR by 1.25–2x at 10^6 states; at 10^7 states no shape does
// (larger panels overflow L2), so CSR stays. Two sub-panels a panel (half the re-reads of x)
// were slower at 10^6 too (whole solve 0.52 s against 0.48 s at best).
std::optional<std::pair<unsigned, std::size_t>> choose_tiling(std::size_t n, std::size_t entries) {
  if (n < (std::size_t{1} << 18) || n >= (std::size_t{1} << 32)) return std::nullopt;
  const double degree = static_cast<double>(entries) / static_cast<double>(n);
  const double reuse = 65536.0 * degree * 8.0 / static_cast<double>(n);
  if (reuse < 2.0) return std::nullopt;
  return std::pair<unsigned, std::size_t>{14u, 1};
}

// The tiled Π, straight from the automaton in two parallel passes over panels (count the
// entries of each tile, then place them), checking the costs on the way as build_pi does.
pi_matrix build_tiled_pi(const automaton& g, unsigned block_log2, std::size_t subs) {
  if (!g.has_costs() && g.num_transitions() > 0) throw_missing_costs(g);
  pi_matrix m;
  const std::size_t n = g.num_states();
  m.n = n;
  const auto offsets = g.offsets();
  const auto trans = g.transitions();
  const auto costs = g.costs();
  m.chunks = partition_rows(offsets, chunk_count(n, trans.size()));
  tiled_pi& t = m.tiled;
  t.block_log2 = block_log2;
  t.subs = subs;
  const std::size_t rows = t.panel_rows();
  t.panels = (n + rows - 1) / rows;
  t.blocks = (n + (std::size_t{1} << block_log2) - 1) >> block_log2;
  const std::size_t per_panel = t.blocks * subs;
  t.tile_ptr.assign(t.panels * per_panel + 1, 0);
  const auto panels = static_cast<std::ptrdiff_t>(t.panels);
  std::vector<double> panel_tau(t.panels, 0.0), panel_tau_up(t.panels, 0.0);
  std::vector<unsigned char> panel_bad(t.panels, 0);

#pragma omp parallel for schedule(dynamic, 1) if (panels > 1)
  for (std::ptrdiff_t p = 0; p < panels; ++p) {
    std::uint64_t* count = t.tile_ptr.data() + static_cast<std::size_t>(p) * per_panel + 1;
    double tau = 0.0, tau_up = 0.0;
    bool bad = false;
    const std::size_t lo = static_cast<std::size_t>(p) * rows, hi = std::min(n, lo + rows);
    for (std::size_t s = lo; s < hi; ++s) {
      double total = 0.0;
      std::uint64_t* sub_count = count + ((s - lo) >> 16);  // tile (block, sub): block·subs + sub
      for (std::uint64_t i = offsets[s]; i < offsets[s + 1]; ++i) {
        const double cost = costs[i];
        bad |= !(cost >= 0.0 && cost < 1.0);
        total += cost;
        ++sub_count[(trans[i].target >> block_log2) * subs];
      }
      bad |= !(total < 1.0);
      tau = std::max(tau, total);
      const auto d = static_cast<double>(offsets[s + 1] - offsets[s]);
      tau_up = std::max(tau_up, total * (1.0 + d * eps));
    }
    panel_tau[p] = tau;
    panel_tau_up[p] = tau_up;
    panel_bad[p] = bad;
  }
  settle_costs(g, m, panel_bad, panel_tau, panel_tau_up);
  for (std::size_t k = 1; k < t.tile_ptr.size(); ++k) t.tile_ptr[k] += t.tile_ptr[k - 1];
  t.row_col.resize(trans.size());
  t.val.resize(trans.size());
  const std::uint32_t block_mask = (std::uint32_t{1} << block_log2) - 1;

#pragma omp parallel for schedule(dynamic, 1) if (panels > 1)
  for (std::ptrdiff_t p = 0; p < panels; ++p) {
    const std::uint64_t* first = t.tile_ptr.data() + static_cast<std::size_t>(p) * per_panel;
    std::vector<std::uint64_t> next(first, first + per_panel);
    const std::size_t lo = static_cast<std::size_t>(p) * rows, hi = std::min(n, lo + rows);
    for (std::size_t s = lo; s < hi; ++s) {
      std::uint64_t* sub_next = next.data() + ((s - lo) >> 16);
      for (std::uint64_t i = offsets[s]; i < offsets[s + 1]; ++i) {
        const state_id target = trans[i].target;
        const std::uint64_t e = sub_next[(target >> block_log2) * subs]++;
        t.row_col[e] = static_cast<std::uint32_t>(s & 0xFFFF) | ((target & block_mask) << 16);
        t.val[e] = costs[i];
      }
    }
  }
  return m;
}

// Rewrites the values of a tiled Π for an automaton of the structure it was built from: the
// placement pass of build_tiled_pi again, writing only the values, with the costs checked and τ
// summed as there (bitwise the same matrix and τ). Each entry is checked to land on a slot that
// holds its row and column, and each tile to fill exactly; otherwise false (values left half
// written, nothing written out of bounds).
bool refresh_tiled_pi(pi_matrix& m, const automaton& g) {
  tiled_pi& t = m.tiled;
  if (!t.active() || m.n != g.num_states() || t.val.size() != g.num_transitions()) return false;
  if (!g.has_costs() && g.num_transitions() > 0) throw_missing_costs(g);
  const std::size_t n = m.n;
  const auto offsets = g.offsets();
  const auto trans = g.transitions();
  const auto costs = g.costs();
  const std::size_t rows = t.panel_rows(), per_panel = t.blocks * t.subs, subs = t.subs;
  const unsigned block_log2 = t.block_log2;
  const std::uint32_t block_mask = (std::uint32_t{1} << block_log2) - 1;
  const auto panels = static_cast<std::ptrdiff_t>(t.panels);
  std::vector<double> panel_tau(t.panels, 0.0), panel_tau_up(t.panels, 0.0);
  std::vector<unsigned char> panel_bad(t.panels, 0), panel_other(t.panels, 0);
#pragma omp parallel for schedule(dynamic, 1) if (panels > 1)
  for (std::ptrdiff_t p = 0; p < panels; ++p) {
    const std::uint64_t* first = t.tile_ptr.data() + static_cast<std::size_t>(p) * per_panel;
    std::vector<std::uint64_t> next(first, first + per_panel);
    const std::size_t lo = static_cast<std::size_t>(p) * rows, hi = std::min(n, lo + rows);
    double tau = 0.0, tau_up = 0.0;
    bool bad = false, other = false;
    for (std::size_t s = lo; s < hi && !other; ++s) {
      const std::size_t sub = (s - lo) >> 16;
      double total = 0.0;
      for (std::uint64_t i = offsets[s]; i < offsets[s + 1]; ++i) {
        const double cost = costs[i];
        bad |= !(cost >= 0.0 && cost < 1.0);
        total += cost;
        const state_id target = trans[i].target;
        const std::size_t tile = (target >> block_log2) * subs + sub;
        if (tile >= per_panel) {
          other = true;
          break;
        }
        const std::uint64_t e = next[tile]++;
        const auto rc = static_cast<std::uint32_t>(s & 0xFFFF) | ((target & block_mask) << 16);
        if (e >= first[tile + 1] || t.row_col[e] != rc) {
          other = true;
          break;
        }
        t.val[e] = cost;
      }
      bad |= !(total < 1.0);
      tau = std::max(tau, total);
      const auto d = static_cast<double>(offsets[s + 1] - offsets[s]);
      tau_up = std::max(tau_up, total * (1.0 + d * eps));
    }
    for (std::size_t k = 0; k < per_panel && !other; ++k) other = next[k] != first[k + 1];
    panel_tau[p] = tau;
    panel_tau_up[p] = tau_up;
    panel_bad[p] = bad;
    panel_other[p] = other;
  }
  if (std::find(panel_other.begin(), panel_other.end(), 1) != panel_other.end()) return false;
  settle_costs(g, m, panel_bad, panel_tau, panel_tau_up);
  return true;
}

// The layout a solve needs: tiles for BiCGSTAB where they pay, CSR otherwise.
pi_matrix build_for(const automaton& g, solver_method method) {
  if (method == solver_method::bicgstab)
    if (auto t = choose_tiling(g.num_states(), g.num_transitions()))
      return build_tiled_pi(g, t->first, t->second);
  return build_pi(g);
}

// What the residual certifies about a vector x: ‖χ − (I − Π)x‖∞, and the bound
// ‖μ − x‖∞ ≤ ‖(I − Π)⁻¹‖∞ (‖r‖∞ + δ) ≤ (‖r‖∞ + δ) / (1 − τ), where δ bounds the rounding
// error of evaluating r itself. `floor` is δ / (1 − τ): no x can be certified below it.
struct certificate {
  double residual = 0.0;
  double bound = std::numeric_limits<double>::infinity();
  double floor = 0.0;
};

// Knuth's TwoSum: s + e == a + b exactly.
inline void two_sum(double& s, double b, double& comp) {
  const double t = s + b;
  const double bp = t - s;
  comp += (s - (t - bp)) + (b - bp);
  s = t;
}

// The parallel loops run over the fixed chunks of the matrix; partial results go to one slot
// per chunk and are combined in chunk order.
class kernels {
 public:
  // acc: the per-thread panel accumulators of the tiled product, kept by the caller so that a
  // workspace reuses them.
  kernels(const automaton& g, const pi_matrix& m, std::vector<big_vector<double>>& acc)
      : g_(g),
        m_(m),
        chi_(g.chi()),
        c_(static_cast<std::ptrdiff_t>(m.num_chunks())),
        p1_(m.num_chunks()),
        p2_(m.num_chunks()),
        p3_(m.num_chunks()),
        q1_(m.tiled.panels),
        q2_(m.tiled.panels),
        acc_(acc) {
    if (m.tiled.active() && acc_.size() < static_cast<std::size_t>(max_threads()))
      acc_.resize(static_cast<std::size_t>(max_threads()));
  }

  // The residual r = χ − (I − Π)x evaluated on the automaton's own costs (no merged, rounded
  // Π entries), with the products summed by compensated summation (Ogita, Rump and Oishi's
  // Sum2), so δ is about u·(|χ| + |x| + Π|x|) per state. r_out, if given, receives r.
  certificate certify(const double* x, double* r_out) { return certify_impl<true>(x, r_out); }

  // The same with plain summation and the a-priori bound γ_{d+2}·(|χ| + |x| + Π|x|) on its
  // rounding: about d times weaker, and cheaper, so it is tried first. `floor` is still the
  // compensated one, the best any certificate of this x can do.
  certificate quick_certify(const double* x, double* r_out) {
    return certify_impl<false>(x, r_out);
  }

  // r = χ − (I − Π)x in plain floating point; returns ‖r‖∞, and through magnitude the largest
  // |χ_i| + |x_i| + (Π|x|)_i, which sets the rounding floor of a certificate. Not a certificate.
  double residual(const double* x, double* r, double* magnitude) {
    if (m_.tiled.active()) {
      apply_tiled<false>(x, r, chi_.data(), nullptr, nullptr);
      for_chunks([&](std::size_t lo, std::size_t hi, std::ptrdiff_t c) {
        double norm = 0.0, mag = 0.0, top = 0.0;
        for (std::size_t i = lo; i < hi; ++i) {
          r[i] = chi_[i] - r[i];
          norm = std::max(norm, std::abs(r[i]));
          mag = std::max(mag, std::abs(chi_[i]) + std::abs(x[i]));
          top = std::max(top, std::abs(x[i]));
        }
        p1_[c] = norm;
        p2_[c] = mag;
        p3_[c] = top;
      });
      *magnitude = max_of(p2_) + m_.tau_up * max_of(p3_);  // bounds |χ| + |x| + Π|x|
      return max_of(p1_);
    }
    const std::uint64_t* row_ptr = m_.row_ptr.data();
    const state_id* col = m_.col.data();
    const double* val = m_.val.data();
    for_chunks([&](std::size_t lo, std::size_t hi, std::ptrdiff_t c) {
      double norm = 0.0, mag = 0.0;
      for (std::size_t i = lo; i < hi; ++i) {
        double s0 = 0.0, a = 0.0;
        for (std::uint64_t k = row_ptr[i]; k < row_ptr[i + 1]; ++k) {
          const double p = val[k] * x[col[k]];
          s0 += p;
          a += std::abs(p);
        }
        r[i] = chi_[i] - x[i] + s0;
        norm = std::max(norm, std::abs(r[i]));
        mag = std::max(mag, std::abs(chi_[i]) + std::abs(x[i]) + a);
      }
      p1_[c] = norm;
      p2_[c] = mag;
    });
    *magnitude = max_of(p2_);
    return max_of(p1_);
  }

  // y = (I − Π)x; returns (w, y).
  double apply(const double* x, double* y, const double* w) {
    return apply_impl<false>(x, y, w, nullptr, nullptr);
  }
  // y = (I − Π)x; returns (w, y), and (z, y) through zy.
  double apply(const double* x, double* y, const double* w, const double* z, double* zy) {
    return apply_impl<true>(x, y, w, z, zy);
  }

  // p = r + β(p − ωv)
  void update_direction(double* p, const double* r, const double* v, double beta, double omega) {
    for_chunks([&](std::size_t lo, std::size_t hi, std::ptrdiff_t) {
      for (std::size_t i = lo; i < hi; ++i) p[i] = r[i] + beta * (p[i] - omega * v[i]);
    });
  }

  // s = r − αv; returns ‖s‖∞.
  double half_step(double* s, const double* r, const double* v, double alpha) {
    for_chunks([&](std::size_t lo, std::size_t hi, std::ptrdiff_t c) {
      double norm = 0.0;
      for (std::size_t i = lo; i < hi; ++i) {
        s[i] = r[i] - alpha * v[i];
        norm = std::max(norm, std::abs(s[i]));
      }
      p1_[c] = norm;
    });
    return max_of(p1_);
  }

  // x += αp + ωs; r = s − ωt; returns ‖r‖∞ and (r̂, r) through rho.
  double full_step(double* x, double* r, const double* p, const double* s, const double* t,
                   const double* rhat, double alpha, double omega, double* rho) {
    for_chunks([&](std::size_t lo, std::size_t hi, std::ptrdiff_t c) {
      double norm = 0.0, dot = 0.0;
      for (std::size_t i = lo; i < hi; ++i) {
        x[i] += alpha * p[i] + omega * s[i];
        const double ri = s[i] - omega * t[i];
        r[i] = ri;
        norm = std::max(norm, std::abs(ri));
        dot += rhat[i] * ri;
      }
      p1_[c] = norm;
      p2_[c] = dot;
    });
    *rho = sum_of(p2_);
    return max_of(p1_);
  }

  double dot(const double* a, const double* b) {
    for_chunks([&](std::size_t lo, std::size_t hi, std::ptrdiff_t c) {
      double d = 0.0;
      for (std::size_t i = lo; i < hi; ++i) d += a[i] * b[i];
      p1_[c] = d;
    });
    return sum_of(p1_);
  }

  void axpy(double* y, double alpha, const double* x) {
    for_chunks([&](std::size_t lo, std::size_t hi, std::ptrdiff_t) {
      for (std::size_t i = lo; i < hi; ++i) y[i] += alpha * x[i];
    });
  }

  void copy(double* dst, const double* src) {
    for_chunks([&](std::size_t lo, std::size_t hi, std::ptrdiff_t) {
      std::copy(src + lo, src + hi, dst + lo);
    });
  }

  bool all_finite(const double* x) {
    for_chunks([&](std::size_t lo, std::size_t hi, std::ptrdiff_t c) {
      double bad = 0.0;
      for (std::size_t i = lo; i < hi; ++i) bad += std::isfinite(x[i]) ? 0.0 : 1.0;
      p1_[c] = bad;
    });
    return sum_of(p1_) == 0.0;
  }

 private:
  template <bool with_z>
  double apply_impl(const double* x, double* y, const double* w, const double* z, double* zy) {
    if (m_.tiled.active()) return apply_tiled<with_z>(x, y, w, z, zy);
    // Raw pointers: the stores to y could otherwise alias the matrix arrays for the compiler.
    const std::uint64_t* row_ptr = m_.row_ptr.data();
    const state_id* col = m_.col.data();
    const double* val = m_.val.data();
    for_chunks([&](std::size_t lo, std::size_t hi, std::ptrdiff_t c) {
      double a = 0.0, b = 0.0;
      for (std::size_t i = lo; i < hi; ++i) {
        const std::uint64_t end = row_ptr[i + 1];
        std::uint64_t k = row_ptr[i];
        double s0 = 0.0, s1 = 0.0;
        for (; k + 1 < end; k += 2) {
          s0 += val[k] * x[col[k]];
          s1 += val[k + 1] * x[col[k + 1]];
        }
        if (k < end) s0 += val[k] * x[col[k]];
        const double yi = x[i] - (s0 + s1);
        y[i] = yi;
        a += w[i] * yi;
        if constexpr (with_z) b += z[i] * yi;
      }
      p1_[c] = a;
      p2_[c] = b;
    });
    if constexpr (with_z) *zy = sum_of(p2_);
    return sum_of(p1_);
  }

  template <bool with_z>
  double apply_tiled(const double* x, double* y, const double* w, const double* z, double* zy) {
    const tiled_pi& t = m_.tiled;
    const std::size_t rows = t.panel_rows(), per_panel = t.blocks * t.subs, n = m_.n;
    const std::uint64_t* tile_ptr = t.tile_ptr.data();
    const std::uint32_t* row_col = t.row_col.data();
    const double* val = t.val.data();
    const auto panels = static_cast<std::ptrdiff_t>(t.panels);
#pragma omp parallel for schedule(dynamic, 1) if (panels > 1)
    for (std::ptrdiff_t p = 0; p < panels; ++p) {
      big_vector<double>& buffer = acc_[static_cast<std::size_t>(thread_index())];
      if (buffer.size() < rows) buffer.resize(rows);
      double* acc = buffer.data();
      const std::size_t lo = static_cast<std::size_t>(p) * rows, hi = std::min(n, lo + rows);
      std::copy(x + lo, x + hi, acc);
      for (std::size_t b = 0; b < t.blocks; ++b) {
        const double* xb = x + (b << t.block_log2);
        for (std::size_t sub = 0; sub < t.subs; ++sub) {
          const std::size_t tile = static_cast<std::size_t>(p) * per_panel + b * t.subs + sub;
          double* base = acc + (sub << 16);
          // Two entries a trip halve the loop overhead (13 instructions an entry before,
          // bench/README.md); the same operations in the same order, so the same sums bitwise.
          std::uint64_t e = tile_ptr[tile];
          const std::uint64_t end = tile_ptr[tile + 1];
          for (; e + 2 <= end; e += 2) {
            const std::uint32_t rc0 = row_col[e], rc1 = row_col[e + 1];
            const double v0 = val[e] * xb[rc0 >> 16];
            const double v1 = val[e + 1] * xb[rc1 >> 16];
            base[rc0 & 0xFFFF] -= v0;
            base[rc1 & 0xFFFF] -= v1;
          }
          if (e < end) base[row_col[e] & 0xFFFF] -= val[e] * xb[row_col[e] >> 16];
        }
      }
      double a = 0.0, c = 0.0;
      for (std::size_t i = lo; i < hi; ++i) {
        const double yi = acc[i - lo];
        y[i] = yi;
        a += w[i] * yi;
        if constexpr (with_z) c += z[i] * yi;
      }
      q1_[static_cast<std::size_t>(p)] = a;
      q2_[static_cast<std::size_t>(p)] = c;
    }
    if constexpr (with_z) *zy = sum_of(q2_);
    return sum_of(q1_);
  }

  template <bool compensated>
  certificate certify_impl(const double* x, double* r_out) {
    const auto offsets = g_.offsets();
    const auto trans = g_.transitions();
    const auto costs = g_.costs();
    constexpr double u = eps / 2;
    for_chunks([&](std::size_t lo, std::size_t hi, std::ptrdiff_t c) {
      double norm = 0.0, bound = 0.0, slack = 0.0;
      for (std::size_t i = lo; i < hi; ++i) {
        double s = chi_[i], comp = 0.0, magnitude = std::abs(chi_[i]) + std::abs(x[i]);
        if constexpr (compensated)
          two_sum(s, -x[i], comp);
        else
          s -= x[i];
        for (std::uint64_t k = offsets[i]; k < offsets[i + 1]; ++k) {
          const double p = costs[k] * x[trans[k].target];
          magnitude += std::abs(p);
          if constexpr (compensated)
            two_sum(s, p, comp);
          else
            s += p;
        }
        const double r = s + comp;
        if (r_out) r_out[i] = r;
        const auto terms = static_cast<double>(offsets[i + 1] - offsets[i] + 2);
        const double gamma = 1.01 * terms * u;  // ≥ γ_n = nu/(1 − nu) for any nu ≤ 0.0099
        // Sum2: |r − exact| ≤ (u|r| + (u + γ²)Σ|p_k|)/(1 − u), u for each rounded product and
        // Sum2's own error; plain: γ_n Σ|p_k|. The factors (1 + 2γ) cover the rounding of
        // the magnitude sum itself.
        const double best = (u + gamma * gamma) * magnitude * (1.0 + 2.0 * gamma) * (1.0 + 2.0 * u);
        const double err =
            compensated ? best + 2.0 * u * std::abs(r) : gamma * magnitude * (1.0 + 2.0 * gamma);
        norm = std::max(norm, std::abs(r));
        bound = std::max(bound, std::abs(r) + err);
        slack = std::max(slack, best);
      }
      p1_[c] = norm;
      p2_[c] = bound;
      p3_[c] = slack;
    });
    certificate out;
    out.residual = max_of(p1_);
    const double scale = m_.tau_up < 1.0 ? (1.0 + 4.0 * u) / (1.0 - m_.tau_up)
                                         : std::numeric_limits<double>::infinity();
    out.bound = max_of(p2_) * scale;
    out.floor = max_of(p3_) * scale;
    if (!std::isfinite(out.residual)) out.bound = std::numeric_limits<double>::infinity();
    return out;
  }

  template <class F>
  void for_chunks(F&& f) {
#pragma omp parallel for schedule(dynamic, 1) if (c_ > 1)
    for (std::ptrdiff_t c = 0; c < c_; ++c) f(m_.chunks[c], m_.chunks[c + 1], c);
  }
  static double sum_of(const std::vector<double>& v) {
    double s = 0.0;
    for (double x : v) s += x;
    return s;
  }
  static double max_of(const std::vector<double>& v) {
    double s = 0.0;
    for (double x : v) s = std::max(s, x);
    return s;
  }

  const automaton& g_;
  const pi_matrix& m_;
  std::span<const double> chi_;
  std::ptrdiff_t c_;
  std::vector<double> p1_, p2_, p3_;
  std::vector<double> q1_, q2_;           // one slot per panel of the tiled product
  std::vector<big_vector<double>>& acc_;  // one panel accumulator per thread
};

// BiCGSTAB's vectors, kept by a workspace between solves.
struct krylov_vectors {
  big_vector<double> r, rhat, p, v, s, t;
  void size_for(std::size_t n) {
    for (auto* x : {&r, &rhat, &p, &v, &s, &t}) x->resize(n);  // not zeroed: all written first
  }
  void release() {
    for (auto* x : {&r, &rhat, &p, &v, &s, &t}) big_vector<double>().swap(*x);
  }
};

void record(solve_report& rep, const certificate& c, double tolerance) {
  rep.residual = c.residual;
  rep.error_bound = c.bound;
  if (rep.status != solve_status::failed)
    rep.status = c.bound <= tolerance ? solve_status::converged : solve_status::not_converged;
}

// μ's vector, which the caller keeps: on huge pages, as the solver's own vectors are (its 4 KiB
// first-touch faults were 0.2–0.3 s of every evaluation of a 10^7-state synthesis).
std::vector<double> initial_guess(std::size_t n, std::span<const double> chi,
                                  const measure_options& o) {
  if (!o.warm_start.empty() && o.warm_start.size() != n)
    throw model_error(
        fmt::format("warm start has {} values for {} states", o.warm_start.size(), n));
  const std::span<const double> from = o.warm_start.empty() ? chi : o.warm_start;
  std::vector<double> x;
  detail::reserve_huge_pages(x, n);
  x.assign(from.begin(), from.end());
  return x;
}

// Gauss–Seidel: x_i ← (χ_i + Σ_{j≠i} Π[i][j] x_j) / (1 − Π[i][i]). Each update contracts the
// error by (T(i) − Π[i][i]) / (1 − Π[i][i]) ≤ τ in the max norm whichever mix of old and new
// x_j it reads, so the a-posteriori bound τ/(1−τ)·‖x_k − x_{k−1}‖∞ (docs/theory.md §2) holds for
// the blocked variant too: with several threads each sweeps its own contiguous block in order,
// reading the other blocks as they were at the start of the sweep (deterministic for a given
// thread count). The sweep bound is the free stopping test; the residual certificate, which
// also covers rounding, confirms it (in exact arithmetic the residual after a sweep is
// U·(x_k − x_{k−1}), so the certificate is never the weaker of the two).
void gauss_seidel(const pi_matrix& m, std::span<const double> chi, kernels& k,
                  std::vector<double>& x, const measure_options& o, std::size_t budget,
                  solve_report& rep) {
  const std::size_t n = m.n;
  const double factor = m.tau / (1.0 - m.tau);
  const int threads = max_threads();
  const std::size_t blocks =
      (threads > 1 && n >= 100000) ? static_cast<std::size_t>(threads) : std::size_t{1};
  const auto bounds = partition_rows(m.row_ptr, blocks);
  std::vector<double> old;
  if (blocks > 1) old.resize(n);
  std::vector<double> block_delta(blocks), block_norm(blocks);

  rep.method = solver_method::gauss_seidel;
  rep.status = solve_status::not_converged;
  // What can be certified at best: the tolerance, or twice the certificate's rounding floor.
  certificate cert = k.certify(x.data(), nullptr);
  auto goal = [&] { return std::max(o.tolerance, 2.0 * cert.floor); };
  bool fresh_certificate = true;
  double best = std::numeric_limits<double>::infinity(), previous = best;
  std::size_t noisy = 0, sweeps = 0;
  while (sweeps < budget && cert.bound > goal()) {
    if (blocks == 1) {
      double d = 0.0, norm = 0.0;
      for (std::size_t i = 0; i < n; ++i) {
        const double xi = (chi[i] + m.row_dot(i, x.data()) - m.diag[i] * x[i]) / (1.0 - m.diag[i]);
        d = std::max(d, std::abs(xi - x[i]));
        norm = std::max(norm, std::abs(xi));
        x[i] = xi;
      }
      block_delta[0] = d;
      block_norm[0] = norm;
    } else {
      k.copy(old.data(), x.data());
      const auto nb = static_cast<std::ptrdiff_t>(blocks);
#pragma omp parallel for schedule(static, 1) num_threads(threads)
      for (std::ptrdiff_t b = 0; b < nb; ++b) {
        const std::size_t lo = bounds[b], hi = bounds[b + 1];
        // Which vector to read is a coin flip per entry on a random plant: index an array of
        // the two instead of branching, or mispredictions cost more than the gathers.
        const double* source[2] = {old.data(), x.data()};
        const std::uint64_t* row_ptr = m.row_ptr.data();
        const state_id* col = m.col.data();
        const double* val = m.val.data();
        double d = 0.0, norm = 0.0;
        for (std::size_t i = lo; i < hi; ++i) {
          double a = chi[i];
          for (std::uint64_t e = row_ptr[i]; e < row_ptr[i + 1]; ++e) {
            const state_id j = col[e];
            a += val[e] * source[j - lo < hi - lo][j];
          }
          const double xi = (a - m.diag[i] * x[i]) / (1.0 - m.diag[i]);
          d = std::max(d, std::abs(xi - x[i]));
          norm = std::max(norm, std::abs(xi));
          x[i] = xi;
        }
        block_delta[b] = d;
        block_norm[b] = norm;
      }
    }
    ++sweeps;
    fresh_certificate = false;
    const double delta = *std::max_element(block_delta.begin(), block_delta.end());
    const double norm = *std::max_element(block_norm.begin(), block_norm.end());
    if (!std::isfinite(delta)) {
      rep.status = solve_status::failed;
      break;
    }
    if (factor * delta <= goal()) {
      cert = k.quick_certify(x.data(), nullptr);
      if (cert.bound > goal()) cert = k.certify(x.data(), nullptr);
      fresh_certificate = true;
      if (cert.bound <= goal()) break;
    }
    // In exact arithmetic ‖Δ_k‖ ≤ τ‖Δ_{k−1}‖, so a sweep that breaks that rule shows rounding
    // noise. Several of them since the last new minimum, at a Δ within 8ε‖x‖, or a sweep that
    // changes nothing, mean the floor: more sweeps cannot help.
    if (delta == 0.0) break;
    if (delta < best) {
      best = delta;
      noisy = 0;
    } else if (delta > m.tau * previous && ++noisy >= 5 && delta <= 8 * eps * norm) {
      break;
    }
    previous = delta;
    if (o.on_iteration) o.on_iteration(rep.iterations + sweeps, factor * delta);
  }
  rep.iterations += sweeps;
  if (!fresh_certificate) cert = k.certify(x.data(), nullptr);
  record(rep, cert, o.tolerance);
}

// BiCGSTAB on (I − Π)x = χ. The recursively updated residual only says when to look; the
// certificate decides, and a look that fails replaces the residual by the accurately evaluated
// one. Breakdowns restart the method; stagnation hands the iterate to Gauss–Seidel. Below
// the certificate's rounding floor no tolerance can be met: the solve then goes as far as
// twice the floor and reports not converged.
void bicgstab(const automaton& g, const pi_matrix& m, std::span<const double> chi, kernels& k,
              krylov_vectors& kv, std::vector<double>& x, const measure_options& o,
              solve_report& rep) {
  const std::size_t n = m.n;
  kv.size_for(n);
  big_vector<double>&r = kv.r, &rhat = kv.rhat, &p = kv.p, &v = kv.v, &s = kv.s, &t = kv.t;
  rep.method = solver_method::bicgstab;
  const double scale = 1.0 - m.tau_up;  // residual ↦ error, up to the rounding floor

  // The starting residual by a plain product (half the cost of a certificate); only a start
  // that already looks good enough is certified at once.
  certificate cert;
  double magnitude = 0.0;
  cert.residual = k.residual(x.data(), r.data(), &magnitude);
  cert.bound = cert.residual / scale;
  cert.floor = eps / 2 * magnitude / scale;  // an estimate until the first certificate
  std::size_t it = 0;
  auto done = [&] {
    rep.iterations = it;
    record(rep, cert, o.tolerance);
  };
  // What can be certified at best: the tolerance, or twice the certificate's rounding floor.
  auto goal = [&] { return std::max(o.tolerance, 2.0 * cert.floor); };
  if (cert.bound <= goal()) {
    cert = k.certify(x.data(), r.data());
    if (cert.bound <= goal()) return done();
  }
  // Look when the recursive residual suggests the certificate would pass with room to spare.
  auto look_at = [&] { return (goal() - cert.floor) * scale * 0.8; };
  double target = look_at();

  std::size_t restarts = 0, since_best = 0;
  double best = cert.residual, rnorm = cert.residual;
  double rho = 0.0, rho_new = 0.0, alpha = 1.0, omega = 1.0, rhat_sq = 0.0;
  bool fresh = true;  // the next step starts a new Krylov sequence (p = r)
  auto restart = [&] {
    k.copy(rhat.data(), r.data());
    rho_new = rhat_sq = k.dot(r.data(), r.data());
    fresh = true;
  };
  // Certifies x; on failure r becomes the accurate residual. True when the solve is over.
  auto look = [&] {
    cert = k.quick_certify(x.data(), r.data());
    if (cert.bound > goal()) cert = k.certify(x.data(), r.data());
    rnorm = cert.residual;
    target = look_at();
    return cert.bound <= goal();
  };
  restart();

  while (true) {
    if (it >= o.max_iterations) {
      cert = k.certify(x.data(), nullptr);
      return done();
    }
    ++it;
    if (fresh) {
      k.copy(p.data(), r.data());
      fresh = false;
    } else {
      const double beta = (rho_new / rho) * (alpha / omega);
      k.update_direction(p.data(), r.data(), v.data(), beta, omega);
    }
    rho = rho_new;
    const double rv = k.apply(p.data(), v.data(), rhat.data());
    alpha = rho / rv;
    if (!std::isfinite(alpha) || rv == 0.0) {
      if (++restarts > 8) {
        break;
      }
      if (look()) return done();
      restart();
      continue;
    }
    const double snorm = k.half_step(s.data(), r.data(), v.data(), alpha);
    if (snorm <= target) {
      k.axpy(x.data(), alpha, p.data());
      if (look()) return done();
      if (++restarts > 8) {
        break;
      }
      restart();
      continue;
    }
    double ts = 0.0;
    const double tt = k.apply(s.data(), t.data(), t.data(), s.data(), &ts);
    omega = ts / tt;
    if (!std::isfinite(omega) || omega == 0.0) {
      k.axpy(x.data(), alpha, p.data());
      if (++restarts > 8) {
        break;
      }
      if (look()) return done();
      restart();
      continue;
    }
    rnorm = k.full_step(x.data(), r.data(), p.data(), s.data(), t.data(), rhat.data(), alpha, omega,
                        &rho_new);
    if (!std::isfinite(rnorm)) {
      break;
    }
    if (o.on_iteration) o.on_iteration(it, rnorm / std::max(1.0 - m.tau, eps));
    if (rnorm <= target) {
      if (look()) return done();
      rho_new = k.dot(rhat.data(), r.data());  // continue from the accurate residual
    }
    if (rnorm < best) {
      best = rnorm;
      since_best = 0;
    } else if (++since_best >= 50) {
      break;
    }
    if (std::abs(rho_new) < eps * eps * rhat_sq) {
      if (++restarts > 8) {
        break;
      }
      restart();
    }
  }
  rep.iterations = it;
  if (!k.all_finite(x.data())) x.assign(chi.begin(), chi.end());
  const std::size_t left = o.max_iterations > it ? o.max_iterations - it : 0;
  // Gauss–Seidel sweeps rows in order, so it needs the CSR; the Krylov vectors go first.
  kv.release();
  if (m.has_csr) return gauss_seidel(m, chi, k, x, o, left, rep);
  const pi_matrix csr = build_pi(g);
  gauss_seidel(csr, chi, k, x, o, left, rep);
}

// Sparse LU of I − Π, then iterative refinement on the accurately evaluated residual (at most
// three steps, each kept only if it improves the certificate).
void direct(const pi_matrix& m, std::span<const double> chi, kernels& k, std::vector<double>& x,
            const measure_options& o, solve_report& rep) {
  using sparse = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;
  const auto n = static_cast<Eigen::Index>(m.n);
  rep.method = solver_method::direct;
  sparse a(n, n);
  {
    std::vector<Eigen::Triplet<double, int>> entries;
    entries.reserve(m.n + m.col.size());
    for (std::size_t i = 0; i < m.n; ++i) {
      const int row = static_cast<int>(i);
      entries.emplace_back(row, row, 1.0);  // setFromTriplets sums: 1 − Π[i][i] on loops
      for (std::uint64_t e = m.row_ptr[i]; e < m.row_ptr[i + 1]; ++e)
        entries.emplace_back(row, static_cast<int>(m.col[e]), -m.val[e]);
    }
    a.setFromTriplets(entries.begin(), entries.end());
  }
  Eigen::SparseLU<sparse, Eigen::COLAMDOrdering<int>> lu;
  lu.analyzePattern(a);
  lu.factorize(a);
  if (lu.info() != Eigen::Success) {
    rep.status = solve_status::failed;
    x.assign(chi.begin(), chi.end());
    record(rep, k.certify(x.data(), nullptr), o.tolerance);
    return;
  }
  Eigen::VectorXd sol = lu.solve(Eigen::Map<const Eigen::VectorXd>(chi.data(), n));
  x.assign(sol.data(), sol.data() + n);
  std::vector<double> r(m.n), y(m.n), ry(m.n);
  certificate cert = k.certify(x.data(), r.data());
  for (int step = 0; step < 3 && cert.residual > 0.0; ++step) {
    Eigen::VectorXd dx = lu.solve(Eigen::Map<const Eigen::VectorXd>(r.data(), n));
    for (std::size_t i = 0; i < m.n; ++i) y[i] = x[i] + dx[static_cast<Eigen::Index>(i)];
    const certificate cy = k.certify(y.data(), ry.data());
    if (!(cy.bound < cert.bound)) break;
    x.swap(y);
    r.swap(ry);
    cert = cy;
  }
  if (!std::isfinite(cert.residual)) rep.status = solve_status::failed;
  // Direct has no tolerance to meet: a successful factorisation is converged, if its error can
  // be bounded at all (a row sum that rounds up to 1 leaves 1/(1 − τ) infinite).
  record(rep, cert, std::numeric_limits<double>::max());
}

}  // namespace

void validate_costs(const automaton& g) {
  if (!g.has_costs()) {
    if (g.num_transitions() > 0) throw_missing_costs(g);
    return;
  }
  const auto offsets = g.offsets();
  const auto trans = g.transitions();
  const auto costs = g.costs();
  for (state_id s = 0; s < g.num_states(); ++s) {
    double total = 0.0;
    for (std::uint64_t i = offsets[s]; i < offsets[s + 1]; ++i) {
      const double c = costs[i];
      auto where = [&] {
        return fmt::format("state '{}', event '{}'", g.state_name(s),
                           g.events().name(trans[i].event));
      };
      if (!std::isfinite(c))
        throw model_error(fmt::format("{}: cost {} is not finite", where(), number(c)));
      if (c < 0.0) throw model_error(fmt::format("{}: cost {} is negative", where(), number(c)));
      if (c >= 1.0)
        throw model_error(fmt::format("{}: cost {} is not below 1", where(), number(c)));
      total += c;
    }
    if (!(total < 1.0))
      throw model_error(fmt::format("state '{}': event costs sum to {}, must be below 1",
                                    g.state_name(s), number(total)));
  }
}

std::vector<double> total_costs(const automaton& g) {
  std::vector<double> out(g.num_states(), 0.0);
  if (!g.has_costs()) {
    if (g.num_transitions() > 0) throw_missing_costs(g);
    return out;
  }
  const auto offsets = g.offsets();
  const auto costs = g.costs();
  // Each row summed in order by one thread: the same totals whatever the threads.
  const auto rows = static_cast<std::int64_t>(g.num_states());
#pragma omp parallel for schedule(static) if (rows > 50000)
  for (std::int64_t s = 0; s < rows; ++s)
    for (std::uint64_t i = offsets[s]; i < offsets[s + 1]; ++i) out[s] += costs[i];
  return out;
}

struct measure_workspace::impl {
  pi_matrix m;
  bool built = false;
  bool tiled = false;  // the layout m has: tiles (for BiCGSTAB) or CSR
  std::size_t refreshes = 0;
  krylov_vectors kv;
  std::vector<big_vector<double>> acc;

  // Π for a solve of g by `method`: the held one with its values rewritten when g has its
  // structure and the method wants its layout, a new one otherwise.
  void prepare(const automaton& g, solver_method method) {
    const bool want_tiled = method == solver_method::bicgstab &&
                            choose_tiling(g.num_states(), g.num_transitions()).has_value();
    if (built && want_tiled == tiled && (tiled ? refresh_tiled_pi(m, g) : refresh_pi(m, g))) {
      ++refreshes;
      return;
    }
    built = false;
    m = pi_matrix();  // free the old Π before building the new one
    m = build_for(g, method);
    tiled = m.tiled.active();
    built = true;
  }
};

measure_workspace::measure_workspace() : impl_(std::make_unique<impl>()) {}
measure_workspace::~measure_workspace() = default;
measure_workspace::measure_workspace(measure_workspace&&) noexcept = default;
measure_workspace& measure_workspace::operator=(measure_workspace&&) noexcept = default;

std::size_t measure_workspace::refreshes() const noexcept {
  return impl_ ? impl_->refreshes : 0;
}

void measure_workspace::release() {
  impl_ = std::make_unique<impl>();
}

measure_result measure(const automaton& g, const measure_options& options) {
  measure_workspace ws;
  return ws.measure(g, options);
}

measure_result measure_workspace::measure(const automaton& g, const measure_options& options) {
  if (!impl_) impl_ = std::make_unique<impl>();
  const auto t0 = clock_type::now();
  if (!(options.tolerance >= 0.0))
    throw model_error(fmt::format("solver tolerance {} must be a non-negative number",
                                  number(options.tolerance)));
  measure_result out;
  solve_report& rep = out.report;
  solver_method method = options.method;
  if (method == solver_method::automatic)
    method =
        g.num_states() <= options.direct_limit ? solver_method::direct : solver_method::bicgstab;
  rep.method = method;
  impl_->prepare(g, method);
  const pi_matrix& m = impl_->m;
  rep.setup_seconds = seconds_since(t0);
  rep.max_row_sum = m.tau;
  rep.ill_conditioned = m.tau > 1.0 - 1e-6;

  const auto chi = g.chi();
  kernels k(g, m, impl_->acc);
  if (m.n > 0) {
    out.mu = initial_guess(m.n, chi, options);
    switch (method) {
      case solver_method::direct:
        direct(m, chi, k, out.mu, options, rep);
        break;
      case solver_method::gauss_seidel:
        gauss_seidel(m, chi, k, out.mu, options, options.max_iterations, rep);
        break;
      case solver_method::automatic:
      case solver_method::bicgstab:
        bicgstab(g, m, chi, k, impl_->kv, out.mu, options, rep);
        break;
    }
  }
  rep.seconds = seconds_since(t0);
  return out;
}

}  // namespace musel
