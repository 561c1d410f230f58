#include "musel/distributed/petsc.hpp"

#include <fmt/format.h>
#include <mpi.h>
#include <petscksp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <stdexcept>
#include <utility>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include "musel/error.hpp"
#include "util/memory.hpp"

namespace musel::distributed {

namespace {

#ifdef __GLIBC__
// libsuperlu_dist, which Debian's PETSc links, turns glibc's mmap for large blocks off when it
// is loaded (mallopt(M_MMAP_MAX, 0) and M_TRIM_THRESHOLD −1). Every process linking PETSc then
// keeps each freed buffer resident: the CLI's composition of 9.4 M states peaked at 1.92 GB
// against the library's 1.31 GB, the doubling vectors' old halves never given back
// (bench/README.md, "the CLI's compose"). This runs after the shared libraries' constructors
// (it is part of the program), and puts large blocks back on their own mappings.
const bool allocator_restored = [] {
  mallopt(M_MMAP_MAX, 65536);
  mallopt(M_MMAP_THRESHOLD, 4 << 20);
  mallopt(M_TRIM_THRESHOLD, 8 << 20);
  return true;
}();
#endif

// Large arrays on 2 MiB pages where the kernel offers them (THP in "madvise" mode), as the
// single-machine solver's (src/measure/measure.cpp): on this project's VM every fresh 4 KiB page
// costs about 10 µs at its first touch (2.7 s per GiB, against 0.4–1.1 s per GiB on huge pages;
// bench/README.md, "PETSc engine"), and the set-up writes every array it allocates once.
// Elements are default-initialised (resize() leaves trivial ones unwritten: every user writes
// before it reads).
template <class T>
struct huge_allocator {
  using value_type = T;
  huge_allocator() = default;
  template <class U>
  huge_allocator(const huge_allocator<U>&) noexcept {}
  T* allocate(std::size_t n) {
    if (n > std::numeric_limits<std::size_t>::max() / sizeof(T)) throw std::bad_alloc();
    void* p = std::malloc(n * sizeof(T));
    if (!p) throw std::bad_alloc();
    detail::advise_huge_pages(p, n * sizeof(T));
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t) noexcept { std::free(p); }
  template <class U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... A>
  void construct(U* p, A&&... a) {
    ::new (static_cast<void*>(p)) U(std::forward<A>(a)...);
  }
  template <class U>
  bool operator==(const huge_allocator<U>&) const noexcept {
    return true;
  }
};
template <class T>
using big_vector = std::vector<T, huge_allocator<T>>;

// PETSc's own allocations (the vectors, the KSP's work vectors, the matrix's row arrays) the
// same way, when musel starts PETSc (PetscMallocSet must come before PetscInitialize) and no
// -malloc_* option asks for PETSc's debugging allocator. PETSc wants 16-byte alignment
// (PETSC_MEMALIGN), which malloc gives.
PetscErrorCode huge_malloc(size_t n, PetscBool clear, int, const char[], const char[], void** out) {
  if (n == 0) {
    *out = nullptr;
    return 0;
  }
  void* p = clear ? std::calloc(1, n) : std::malloc(n);
  if (!p) return PETSC_ERR_MEM;
  detail::advise_huge_pages(p, n);
  *out = p;
  return 0;
}
PetscErrorCode huge_free(void* p, int, const char[], const char[]) {
  std::free(p);
  return 0;
}
PetscErrorCode huge_realloc(size_t n, int, const char[], const char[], void** io) {
  if (n == 0) {
    std::free(*io);
    *io = nullptr;
    return 0;
  }
  void* p = std::realloc(*io, n);
  if (!p) return PETSC_ERR_MEM;
  detail::advise_huge_pages(p, n);
  *io = p;
  return 0;
}
static_assert(PETSC_MEMALIGN <= alignof(std::max_align_t));

constexpr double eps = std::numeric_limits<double>::epsilon();
constexpr double u = eps / 2;
constexpr double minus_infinity = -std::numeric_limits<double>::infinity();

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// PETSc returns error codes; musel throws. PETSc has already printed its own trace by then
// (its default handler), which names the call.
void check(PetscErrorCode code, const char* what) {
  if (code != 0) throw std::runtime_error(fmt::format("PETSc failed in {} (error {})", what, code));
}
#define MUSEL_PETSC(call) check((call), #call)

MPI_Comm world() {
  return PETSC_COMM_WORLD;
}

int comm_rank() {
  int r = 0;
  MPI_Comm_rank(world(), &r);
  return r;
}
int comm_size() {
  int s = 1;
  MPI_Comm_size(world(), &s);
  return s;
}

// Knuth's TwoSum: s + e == a + b exactly (as in src/measure/measure.cpp).
inline void two_sum(double& s, double b, double& comp) {
  const double t = s + b;
  const double bp = t - s;
  comp += (s - (t - bp)) + (b - bp);
  s = t;
}

// A message known on one rank (the one that found the first invalid row) on every rank.
std::string broadcast_message(const std::string& mine, int root) {
  int len = static_cast<int>(mine.size());
  MPI_Bcast(&len, 1, MPI_INT, root, world());
  std::string out(static_cast<std::size_t>(len), '\0');
  if (comm_rank() == root) out = mine;
  MPI_Bcast(out.data(), len, MPI_CHAR, root, world());
  return out;
}

// The rows' targets as indices into an extended vector [this rank's rows | ghosts], the
// ghosts being the distinct targets owned by other ranks, ascending; and the scatter that
// fills the ghost part from a distributed vector. The far transitions are sorted by target as
// (target, transition) pairs with an LSD radix sort over the bits a state id needs, so that
// the ghost list and every far transition's index come out of one linear pass over the sorted
// pairs (no binary search per transition, no hash table, memory linear in the far transitions
// and independent of the plant's size).
class ghosts {
 public:
  explicit ghosts(const row_block& rows) : nr_(rows.num_rows()) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::uint64_t first = rows.first, last = rows.last;
    const std::size_t m = rows.transitions.size();
    if (m > std::numeric_limits<std::uint32_t>::max())
      throw model_error(
          fmt::format("a rank's rows hold {} transitions, more than 2^32: run on more ranks", m));
    col_.resize(m);
    std::size_t far = 0;
    for (std::size_t k = 0; k < m; ++k) {
      const std::uint64_t t = rows.transitions[k].target;
      if (t >= first && t < last)
        col_[k] = static_cast<std::uint32_t>(t - first);
      else
        ++far;
    }
    big_vector<std::uint64_t> pairs(far), spare(far);
    for (std::size_t k = 0, at = 0; k < m; ++k) {
      const std::uint64_t t = rows.transitions[k].target;
      if (t < first || t >= last) pairs[at++] = t << 32 | k;
    }
    std::size_t bits = 1;
    while (bits < 32 && (std::uint64_t{1} << bits) < rows.num_states) ++bits;
    const std::size_t passes = (bits + 11) / 12, digit = (bits + passes - 1) / passes;
    const std::uint64_t mask = (std::uint64_t{1} << digit) - 1;
    std::vector<std::size_t> count(std::size_t{1} << digit);
    for (std::size_t p = 0; p < passes; ++p) {
      const std::size_t shift = 32 + p * digit;
      std::fill(count.begin(), count.end(), 0);
      for (const std::uint64_t x : pairs) ++count[(x >> shift) & mask];
      std::size_t sum = 0;
      for (auto& c : count) sum += std::exchange(c, sum);
      for (const std::uint64_t x : pairs) spare[count[(x >> shift) & mask]++] = x;
      pairs.swap(spare);
    }
    spare = {};
    std::size_t distinct = 0;
    for (std::size_t j = 0; j < far; ++j)
      distinct += j == 0 || (pairs[j] >> 32) != (pairs[j - 1] >> 32);
    if (nr_ + distinct > std::numeric_limits<std::uint32_t>::max())
      throw model_error("a rank's rows and ghosts exceed 2^32: run on more ranks");
    global_.reserve(distinct);
    for (const std::uint64_t x : pairs) {
      const auto t = static_cast<PetscInt>(x >> 32);
      if (global_.empty() || global_.back() != t) global_.push_back(t);
      col_[x & 0xffffffffu] = static_cast<std::uint32_t>(nr_ + global_.size() - 1);
    }
    seconds_ = seconds_since(t0);
  }
  ~ghosts() {
    if (scatter_) VecScatterDestroy(&scatter_);
    if (local_) VecDestroy(&local_);
    if (is_) ISDestroy(&is_);
  }
  ghosts(const ghosts&) = delete;
  ghosts& operator=(const ghosts&) = delete;

  // Creates the scatter from vectors laid out like x. Collective.
  void attach(Vec x) {
    MUSEL_PETSC(ISCreateGeneral(PETSC_COMM_SELF, static_cast<PetscInt>(global_.size()),
                                global_.data(), PETSC_USE_POINTER, &is_));
    MUSEL_PETSC(VecCreateSeq(PETSC_COMM_SELF, static_cast<PetscInt>(global_.size()), &local_));
    MUSEL_PETSC(VecScatterCreate(x, is_, local_, nullptr, &scatter_));
  }

  // ext = [x's local part | x at the ghosts]. Collective.
  void fetch(Vec x, std::vector<double>& ext) {
    ext.resize(nr_ + global_.size());
    const PetscScalar* a = nullptr;
    MUSEL_PETSC(VecGetArrayRead(x, &a));
    std::copy(a, a + nr_, ext.begin());
    MUSEL_PETSC(VecRestoreArrayRead(x, &a));
    MUSEL_PETSC(VecScatterBegin(scatter_, x, local_, INSERT_VALUES, SCATTER_FORWARD));
    MUSEL_PETSC(VecScatterEnd(scatter_, x, local_, INSERT_VALUES, SCATTER_FORWARD));
    MUSEL_PETSC(VecGetArrayRead(local_, &a));
    std::copy(a, a + global_.size(), ext.begin() + static_cast<std::ptrdiff_t>(nr_));
    MUSEL_PETSC(VecRestoreArrayRead(local_, &a));
  }

  std::size_t rows() const { return nr_; }
  std::size_t count() const { return global_.size(); }
  double seconds() const { return seconds_; }
  std::span<const PetscInt> global() const { return global_; }
  std::span<const std::uint32_t> col() const { return col_; }
  // The global id of an extended index.
  PetscInt global_of(std::uint32_t j, std::size_t first) const {
    return j < nr_ ? static_cast<PetscInt>(first + j) : global_[j - nr_];
  }

 private:
  std::size_t nr_;
  big_vector<PetscInt> global_;
  big_vector<std::uint32_t> col_;
  IS is_ = nullptr;
  Vec local_ = nullptr;
  VecScatter scatter_ = nullptr;
  double seconds_ = 0.0;
};

// One linear system (I − Π)x = χ on the rows' pattern: Π's entry per transition is
// cost[k] (zero allowed, so that every policy of synthesis has the same pattern), plus an
// extra self-loop mass per row (the disabled mass of the self-loop convention).
struct system_values {
  std::span<const double> cost;   // per transition
  std::span<const double> extra;  // per row, or empty
  std::span<const double> chi;    // per row
};

struct certificate {
  double residual = 0.0;
  double bound = std::numeric_limits<double>::infinity();
  double floor = 0.0;
};

// The KSP's stopping test: the recursive residual only says when to look; the true residual's
// ∞-norm decides (as the single-machine BiCGSTAB looks before it certifies).
struct stop_test {
  double target = 0.0;      // on ‖b − Ax‖∞
  double look_below = 0.0;  // on the KSP's 2-norm
  Vec work1 = nullptr, work2 = nullptr, residual = nullptr;
};

PetscErrorCode converged_inf(KSP ksp, PetscInt it, PetscReal rnorm, KSPConvergedReason* reason,
                             void* ctx) {
  auto* s = static_cast<stop_test*>(ctx);
  *reason = KSP_CONVERGED_ITERATING;
  if (!std::isfinite(rnorm)) {
    *reason = KSP_DIVERGED_NANORINF;
    return 0;
  }
  if (it == 0 && rnorm > s->look_below) return 0;
  if (rnorm > s->look_below) return 0;
  Vec r = nullptr;
  PetscErrorCode e = KSPBuildResidual(ksp, s->work1, s->work2, &r);
  if (e) return e;
  PetscReal inf = 0.0;
  e = VecNorm(r, NORM_INFINITY, &inf);
  if (e) return e;
  if (inf <= s->target) *reason = KSP_CONVERGED_ATOL;
  return 0;
}

class petsc_system {
 public:
  // With `once`, the system is built for that one solve: its values go into the blocks in
  // the same pass as the pattern, and no entry's place is kept (solve() must then be called
  // once, with the same values). Without it, solve() writes the values of each call.
  petsc_system(const row_block& rows, const petsc_options& po, const system_values* once = nullptr)
      : rows_(rows), g_(rows) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::size_t nr = rows.num_rows();
    std::size_t total = nr;
    MPI_Allreduce(&nr, &total, 1, MPI_UNSIGNED_LONG, MPI_SUM, world());
    if (total != rows.num_states)
      throw model_error(fmt::format("the ranks' row blocks cover {} rows of a {}-state plant",
                                    total, rows.num_states));
    // The rank's rows of I − Π as PETSc's two CSR blocks, built here in one pass over the
    // transitions and handed over as they are (MatCreateMPIAIJWithSplitArrays: no copy, no
    // MatSetValues): the diagonal block (columns of this rank's rows, numbered from `first`)
    // and the off-diagonal block (the other columns, given as global ids; PETSc renumbers them
    // in place to its ghost list, which is this rank's ghost list, ascending). Each row's
    // distinct columns are sorted, the parallel transitions of a row merged and the diagonal
    // always present; every transition remembers its entry's place in its row (the diagonal
    // block's entries first), so that solve() writes the values of any policy straight into the
    // two value arrays (or, for a single solve, writes them in the same pass).
    if (once) validate(*once);
    const auto col = g_.col();
    const auto global = g_.global();
    std::size_t near = 0;
    for (const std::uint32_t c : col) near += c < nr;
    const std::size_t far = col.size() - near;
    constexpr auto index_max = static_cast<std::size_t>(std::numeric_limits<PetscInt>::max());
    if (nr + near > index_max || far > index_max)
      throw model_error(fmt::format(
          "a rank's rows hold {} matrix entries, more than PETSc's {}-bit indices address: run "
          "on more ranks",
          nr + near + far, 8 * sizeof(PetscInt)));
    di_.resize(nr + 1);
    oi_.resize(nr + 1);
    di_[0] = oi_[0] = 0;
    dj_.reserve(std::max<std::size_t>(1, nr + near));
    oj_.reserve(std::max<std::size_t>(1, far));
    da_.reserve(dj_.capacity());
    oa_.reserve(oj_.capacity());
    places_ = !once;
    if (!once) {
      slot_.resize(col.size());
      diag_.resize(nr);
    }
    double tau = 0.0, tau_up = 0.0;
    constexpr std::uint32_t no_transition = std::numeric_limits<std::uint32_t>::max();
    // A row's entries as keys (column << 32 | transition), the diagonal's transition field
    // no_transition: distinct keys, whose order is the columns' (ties: any order).
    std::vector<std::uint64_t> row, sorted;
    row.reserve(64);
    sorted.reserve(64);
    for (std::size_t i = 0; i < nr; ++i) {
      row.clear();
      row.push_back(std::uint64_t{i} << 32 | no_transition);
      for (auto k = rows.offsets[i]; k < rows.offsets[i + 1]; ++k)
        row.push_back(std::uint64_t{col[k]} << 32 | k);
      const std::size_t d = row.size();
      if (d <= 32) {
        // Rank sort: a key's place is the count of smaller keys. Branch-free, where an
        // insertion sort of random columns mispredicts nearly every comparison.
        sorted.resize(d);
        for (std::size_t a = 0; a < d; ++a) {
          std::size_t place = 0;
          for (std::size_t b = 0; b < d; ++b) place += row[b] < row[a];
          sorted[place] = row[a];
        }
        row.swap(sorted);
      } else {
        std::sort(row.begin(), row.end());
      }
      // Sorted by extended index: this rank's columns first (ascending), then the ghosts
      // (ascending in global id, as the ghost list is).
      std::uint32_t at = 0, previous = no_transition;
      for (const std::uint64_t key : row) {
        const auto c = static_cast<std::uint32_t>(key >> 32);
        const auto k = static_cast<std::uint32_t>(key);
        if (c != previous) {
          if (previous != no_transition) ++at;
          previous = c;
          // An entry starts at 1 − (the disabled mass) on the diagonal, 0 elsewhere, and every
          // transition into its column subtracts its cost, in transition order: as solve().
          const double start =
              c != i ? 0.0 : 1.0 - (!once || once->extra.empty() ? 0.0 : once->extra[i]);
          if (c < nr) {
            dj_.push_back(static_cast<PetscInt>(c));
            da_.push_back(start);
          } else {
            oj_.push_back(global[c - nr]);
            oa_.push_back(start);
          }
        }
        if (!once)
          (k == no_transition ? diag_[i] : slot_[k]) = at;
        else if (k != no_transition)
          (c < nr ? da_.back() : oa_.back()) -= once->cost[k];
      }
      di_[i + 1] = static_cast<PetscInt>(dj_.size());
      oi_[i + 1] = static_cast<PetscInt>(oj_.size());
      if (once) {
        double total = once->extra.empty() ? 0.0 : once->extra[i];
        for (auto k = rows.offsets[i]; k < rows.offsets[i + 1]; ++k) total += once->cost[k];
        tau = std::max(tau, total);
        const auto n_terms = static_cast<double>(rows.offsets[i + 1] - rows.offsets[i] +
                                                 (once->extra.empty() ? 0 : 1));
        tau_up = std::max(tau_up, total * (1.0 + n_terms * eps));
      }
    }
    if (once) {
      written_ = true;
      tau_ = tau;
      tau_up_ = tau_up;
    }
    pattern_seconds_ = seconds_since(t0);
    const auto n_local = static_cast<PetscInt>(nr);
    const auto n_global = static_cast<PetscInt>(rows.num_states);
    // Assembles (the off-diagonal block's columns compacted, the product's scatter built).
    MUSEL_PETSC(MatCreateMPIAIJWithSplitArrays(world(), n_local, n_local, n_global, n_global,
                                               di_.data(), dj_.data(), da_.data(), oi_.data(),
                                               oj_.data(), oa_.data(), &a_));
    // solve() changes values only: no stash to exchange at its assemblies.
    MUSEL_PETSC(MatSetOption(a_, MAT_NO_OFF_PROC_ENTRIES, PETSC_TRUE));
    MUSEL_PETSC(MatCreateVecs(a_, &x_, &b_));
    MUSEL_PETSC(VecDuplicate(x_, &stop_.work1));
    MUSEL_PETSC(VecDuplicate(x_, &stop_.work2));
    g_.attach(x_);
    MUSEL_PETSC(KSPCreate(world(), &ksp_));
    MUSEL_PETSC(KSPSetType(ksp_, po.ksp == "gmres" ? KSPGMRES : KSPBCGS));
    PC pc = nullptr;
    MUSEL_PETSC(KSPGetPC(ksp_, &pc));
    MUSEL_PETSC(PCSetType(pc, PCJACOBI));
    MUSEL_PETSC(KSPSetPCSide(ksp_, PC_RIGHT));
    MUSEL_PETSC(KSPSetNormType(ksp_, KSP_NORM_UNPRECONDITIONED));
    MUSEL_PETSC(KSPSetInitialGuessNonzero(ksp_, PETSC_TRUE));
    MUSEL_PETSC(KSPSetConvergenceTest(ksp_, converged_inf, &stop_, nullptr));
    MUSEL_PETSC(KSPSetFromOptions(ksp_));
    max_restarts_ = po.max_restarts;
    build_seconds_ = g_.seconds() + seconds_since(t0);
  }
  ~petsc_system() {
    if (ksp_) KSPDestroy(&ksp_);
    if (stop_.work1) VecDestroy(&stop_.work1);
    if (stop_.work2) VecDestroy(&stop_.work2);
    if (x_) VecDestroy(&x_);
    if (b_) VecDestroy(&b_);
    if (a_) MatDestroy(&a_);
  }
  petsc_system(const petsc_system&) = delete;
  petsc_system& operator=(const petsc_system&) = delete;

  double build_seconds() const { return build_seconds_; }
  double ghost_seconds() const { return g_.seconds(); }
  double pattern_seconds() const { return pattern_seconds_; }

  // ext = [local | the values of `local` (every rank's) at this rank's ghosts]. Collective.
  void with_ghosts(std::span<const double> local, std::vector<double>& ext) {
    PetscScalar* p = nullptr;
    MUSEL_PETSC(VecGetArray(stop_.work1, &p));
    std::copy(local.begin(), local.end(), p);
    MUSEL_PETSC(VecRestoreArray(stop_.work1, &p));
    g_.fetch(stop_.work1, ext);
  }
  ghosts& ghost() { return g_; }
  std::string ksp_type() const {
    KSPType t = nullptr;
    KSPGetType(ksp_, &t);
    return t ? std::string(t) : std::string();
  }

  // Checks the values as validate_costs does (every cost in [0, 1), every row's total below
  // 1), on every rank; throws the first invalid row's message on all of them.
  void validate(const system_values& v) const {
    std::uint64_t bad = std::numeric_limits<std::uint64_t>::max();
    std::string why;
    for (std::size_t i = 0; i < rows_.num_rows() && why.empty(); ++i) {
      double total = v.extra.empty() ? 0.0 : v.extra[i];
      for (auto k = rows_.offsets[i]; k < rows_.offsets[i + 1]; ++k) {
        const double c = v.cost[k];
        if (!(c >= 0.0 && c < 1.0)) {
          why = fmt::format("state {}: the cost of event '{}' is {} (costs lie in [0, 1))",
                            rows_.first + i, rows_.events->name(rows_.transitions[k].event), c);
          break;
        }
        total += c;
      }
      if (why.empty() && !(total < 1.0))
        why = fmt::format("state {}: the event costs sum to {} (they must sum below 1)",
                          rows_.first + i, total);
      if (!why.empty()) bad = rows_.first + i;
    }
    std::uint64_t first_bad = bad;
    MPI_Allreduce(&bad, &first_bad, 1, MPI_UINT64_T, MPI_MIN, world());
    if (first_bad == std::numeric_limits<std::uint64_t>::max()) return;
    int owner = bad == first_bad ? comm_rank() : comm_size();
    int root = owner;
    MPI_Allreduce(&owner, &root, 1, MPI_INT, MPI_MIN, world());
    throw model_error(broadcast_message(why, root));
  }

  // The values of v into the two blocks at the entries' places, τ and its bound over this
  // rank's rows.
  void write_values(const system_values& v, double& tau, double& tau_up) {
    validate(v);
    tau = tau_up = 0.0;
    const std::size_t nr = rows_.num_rows();
    Mat diagonal = nullptr, off = nullptr;
    MUSEL_PETSC(MatMPIAIJGetSeqAIJ(a_, &diagonal, &off, nullptr));
    PetscScalar *da = nullptr, *oa = nullptr;
    MUSEL_PETSC(MatSeqAIJGetArrayWrite(diagonal, &da));
    MUSEL_PETSC(MatSeqAIJGetArrayWrite(off, &oa));
    for (std::size_t i = 0; i < nr; ++i) {
      PetscScalar* const d = da + di_[i];
      const auto d_len = static_cast<std::uint32_t>(di_[i + 1] - di_[i]);
      PetscScalar* const o = oa + oi_[i];
      std::fill(d, d + d_len, 0.0);
      std::fill(o, o + (oi_[i + 1] - oi_[i]), 0.0);
      double total = v.extra.empty() ? 0.0 : v.extra[i];
      d[diag_[i]] = 1.0 - total;
      for (auto k = rows_.offsets[i]; k < rows_.offsets[i + 1]; ++k) {
        const double c = v.cost[k];
        total += c;
        const std::uint32_t at = slot_[k];
        (at < d_len ? d[at] : o[at - d_len]) -= c;
      }
      tau = std::max(tau, total);
      const auto n_terms =
          static_cast<double>(rows_.offsets[i + 1] - rows_.offsets[i] + (v.extra.empty() ? 0 : 1));
      tau_up = std::max(tau_up, total * (1.0 + n_terms * eps));
    }
    MUSEL_PETSC(MatSeqAIJRestoreArrayWrite(diagonal, &da));
    MUSEL_PETSC(MatSeqAIJRestoreArrayWrite(off, &oa));
  }

  // Solves and certifies; x starts from `warm` (this rank's rows) or χ. Collective.
  petsc_measure_result solve(const system_values& v, std::span<const double> warm,
                             const measure_options& o) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::size_t nr = rows_.num_rows();
    // τ and its rounding bound, as build_pi computes them; the values of I − Π written into
    // PETSc's two value arrays at the places the constructor found (as PETSc's own
    // MatUpdateMPIAIJWithArray does), row by row in one pass over the transitions; or, for
    // the solve a system was built for, both found by the constructor already.
    if (!written_ && !places_)
      throw std::logic_error("petsc_system: a system built for one solve was solved again");
    double tau = tau_, tau_up = tau_up_;
    if (!written_) write_values(v, tau, tau_up);
    double reduced[2] = {tau, tau_up}, global[2] = {0.0, 0.0};
    MPI_Allreduce(reduced, global, 2, MPI_DOUBLE, MPI_MAX, world());
    tau = global[0];
    tau_up = global[1];
    if (!written_) {
      // The new values' assembly (no stash, no new entries): the matrix's state moves on, so
      // that the Jacobi preconditioner takes the new diagonal. (Values written by the
      // constructor were assembled with the pattern.)
      MUSEL_PETSC(MatAssemblyBegin(a_, MAT_FINAL_ASSEMBLY));
      MUSEL_PETSC(MatAssemblyEnd(a_, MAT_FINAL_ASSEMBLY));
    }
    written_ = false;
    MUSEL_PETSC(KSPSetOperators(ksp_, a_, a_));
    assembled_ = true;

    PetscScalar* p = nullptr;
    MUSEL_PETSC(VecGetArray(b_, &p));
    std::copy(v.chi.begin(), v.chi.end(), p);
    MUSEL_PETSC(VecRestoreArray(b_, &p));
    MUSEL_PETSC(VecGetArray(x_, &p));
    if (warm.empty())
      std::copy(v.chi.begin(), v.chi.end(), p);
    else
      std::copy(warm.begin(), warm.end(), p);
    MUSEL_PETSC(VecRestoreArray(x_, &p));

    petsc_measure_result r;
    r.ranks = comm_size();
    r.report.method = solver_method::bicgstab;
    r.report.max_row_sum = tau;
    r.report.ill_conditioned = tau > 1.0 - 1e-6;
    r.report.setup_seconds = seconds_since(t0);
    const double scale = tau_up < 1.0 ? 1.0 - tau_up : 0.0;
    certificate cert = certify(v, tau_up);
    // At best: the tolerance, or twice the certificate's rounding floor.
    std::size_t iterations = 0;
    bool failed = false;
    for (int attempt = 0; attempt <= max_restarts_ && cert.bound > o.tolerance && scale > 0.0;
         ++attempt) {
      const double goal = std::max(o.tolerance, 2.0 * cert.floor);
      if (cert.bound <= goal) break;
      // Half the budget for the residual, half for its rounding; tighter on each restart.
      stop_.target = 0.5 * goal * scale / static_cast<double>(1 << (2 * attempt));
      stop_.look_below = stop_.target * std::sqrt(static_cast<double>(rows_.num_states));
      const auto left = static_cast<PetscInt>(std::max<std::size_t>(
          1, o.max_iterations > iterations ? o.max_iterations - iterations : 1));
      MUSEL_PETSC(KSPSetTolerances(ksp_, 0.0, 0.0, PETSC_DEFAULT, left));
      MUSEL_PETSC(KSPSolve(ksp_, b_, x_));
      PetscInt its = 0;
      MUSEL_PETSC(KSPGetIterationNumber(ksp_, &its));
      iterations += static_cast<std::size_t>(its);
      KSPConvergedReason reason;
      MUSEL_PETSC(KSPGetConvergedReason(ksp_, &reason));
      cert = certify(v, tau_up);
      if (reason == KSP_DIVERGED_NANORINF || !std::isfinite(cert.residual)) {
        failed = true;
        break;
      }
      if (iterations >= o.max_iterations) break;
    }
    r.report.iterations = iterations;
    r.report.residual = cert.residual;
    r.report.error_bound = cert.bound;
    r.report.status = failed                      ? solve_status::failed
                      : cert.bound <= o.tolerance ? solve_status::converged
                                                  : solve_status::not_converged;
    const PetscScalar* xa = nullptr;
    MUSEL_PETSC(VecGetArrayRead(x_, &xa));
    r.mu.assign(xa, xa + nr);
    MUSEL_PETSC(VecRestoreArrayRead(x_, &xa));
    r.ksp = ksp_type();
    r.build_seconds = build_seconds_;
    r.ghost_seconds = g_.seconds();
    r.pattern_seconds = pattern_seconds_;
    r.report.seconds = seconds_since(t0);
    return r;
  }

  // ‖χ − (I − Π)x‖∞ in compensated arithmetic on the given costs (not the merged matrix
  // entries) with its rounding bound, each rank over its rows, reduced: the single-machine
  // certificate of src/measure/measure.cpp (certify_impl<true>) over ranks. Collective.
  certificate certify(const system_values& v, double tau_up) {
    g_.fetch(x_, ext_);
    const auto col = g_.col();
    double norm = 0.0, bound = 0.0, slack = 0.0;
    for (std::size_t i = 0; i < rows_.num_rows(); ++i) {
      const double xi = ext_[i];
      double s = v.chi[i], comp = 0.0, magnitude = std::abs(v.chi[i]) + std::abs(xi);
      two_sum(s, -xi, comp);
      std::size_t terms = rows_.offsets[i + 1] - rows_.offsets[i] + 2;
      if (!v.extra.empty() && v.extra[i] != 0.0) {
        const double q = v.extra[i] * xi;
        magnitude += std::abs(q);
        two_sum(s, q, comp);
        ++terms;
      }
      for (auto k = rows_.offsets[i]; k < rows_.offsets[i + 1]; ++k) {
        const double q = v.cost[k] * ext_[col[k]];
        magnitude += std::abs(q);
        two_sum(s, q, comp);
      }
      const double r = s + comp;
      const double gamma = 1.01 * static_cast<double>(terms) * u;
      const double best = (u + gamma * gamma) * magnitude * (1.0 + 2.0 * gamma) * (1.0 + 2.0 * u);
      const double err = best + 2.0 * u * std::abs(r);
      norm = std::max(norm, std::abs(r));
      bound = std::max(bound, std::abs(r) + err);
      slack = std::max(slack, best);
      if (!std::isfinite(r)) norm = std::numeric_limits<double>::infinity();
    }
    double local[3] = {norm, bound, slack}, global[3] = {0.0, 0.0, 0.0};
    MPI_Allreduce(local, global, 3, MPI_DOUBLE, MPI_MAX, world());
    certificate c;
    const double scale =
        tau_up < 1.0 ? (1.0 + 4.0 * u) / (1.0 - tau_up) : std::numeric_limits<double>::infinity();
    c.residual = global[0];
    c.bound = global[1] * scale;
    c.floor = global[2] * scale;
    if (!std::isfinite(c.residual)) c.bound = std::numeric_limits<double>::infinity();
    return c;
  }

 private:
  const row_block& rows_;
  ghosts g_;
  // The two CSR blocks PETSc's matrix is made of (it borrows them: they outlive a_).
  big_vector<PetscInt> di_, dj_, oi_, oj_;
  big_vector<PetscScalar> da_, oa_;
  // Per transition: its entry's place in its row, the diagonal block's entries first, then
  // the off-diagonal block's; per row: the diagonal's place.
  big_vector<std::uint32_t> slot_, diag_;
  std::vector<double> ext_;
  Mat a_ = nullptr;
  Vec x_ = nullptr, b_ = nullptr;
  KSP ksp_ = nullptr;
  stop_test stop_;
  int max_restarts_ = 6;
  double build_seconds_ = 0.0;
  double pattern_seconds_ = 0.0;
  bool assembled_ = false;
  bool written_ = false;  // the constructor wrote the values of the first solve
  bool places_ = false;   // the entries' places are kept: solve() takes any values
  double tau_ = 0.0, tau_up_ = 0.0;
};

// The rows as a small automaton of their own: states [0, rows) are the block's rows, states
// [rows, rows + ghosts) the targets other ranks own (no transitions, χ 0), so that the
// single-machine improvement step runs on it unchanged.
automaton local_automaton(const row_block& rows, const ghosts& g) {
  automaton::parts p;
  p.events = rows.events;
  p.alphabet.assign(rows.events->size(), 1);
  p.offsets.assign(rows.offsets.begin(), rows.offsets.end());
  p.offsets.resize(rows.num_rows() + g.count() + 1, rows.offsets.back());
  p.transitions.resize(rows.transitions.size());
  const auto col = g.col();
  for (std::size_t k = 0; k < rows.transitions.size(); ++k)
    p.transitions[k] = {rows.transitions[k].event, col[k]};
  p.costs = rows.costs;
  p.chi.assign(rows.num_rows() + g.count(), 0.0);
  std::copy(rows.chi.begin(), rows.chi.end(), p.chi.begin());
  p.marked.assign(p.chi.size(), 0);
  std::copy(rows.marked.begin(), rows.marked.end(), p.marked.begin());
  p.initial = 0;
  return automaton::from_parts(std::move(p));
}

// Every rank's rows carry costs, or every rank throws.
void require_costs(const row_block& rows) {
  int missing = rows.costs.size() != rows.transitions.size() ? 1 : 0, any = 0;
  MPI_Allreduce(&missing, &any, 1, MPI_INT, MPI_MAX, world());
  if (any) throw model_error("no event costs: the measure needs a cost on every transition");
}

}  // namespace

petsc_session::petsc_session() {
  PetscBool up = PETSC_FALSE;
  PetscInitialized(&up);
  if (!up) {
    const char* options = std::getenv("PETSC_OPTIONS");
    if (!options || !std::strstr(options, "-malloc"))
      PetscMallocSet(huge_malloc, huge_free, huge_realloc);
    if (PetscInitializeNoArguments() != 0) throw std::runtime_error("PETSc failed to start");
    owner_ = true;
  }
  MPI_Comm_rank(PETSC_COMM_WORLD, &rank_);
  MPI_Comm_size(PETSC_COMM_WORLD, &size_);
}

petsc_session::~petsc_session() {
  if (owner_) PetscFinalize();
}

std::pair<std::size_t, std::size_t> rank_rows(std::size_t n, int rank, int size) {
  const auto r = static_cast<std::size_t>(rank), p = static_cast<std::size_t>(size);
  const std::size_t base = n / p, extra = n % p;
  const std::size_t first = r * base + std::min(r, extra);
  return {first, first + base + (r < extra ? 1 : 0)};
}

row_block slice_rows(const automaton& g, std::size_t first, std::size_t last) {
  if (first > last || last > g.num_states())
    throw model_error(
        fmt::format("rows [{}, {}) outside a {}-state plant", first, last, g.num_states()));
  row_block b;
  b.num_states = g.num_states();
  b.first = first;
  b.last = last;
  b.initial = g.initial();
  b.events = g.events_ptr();
  const auto off = g.offsets();
  const auto lo = off[first], hi = off[last];
  b.offsets.resize(last - first + 1);
  for (std::size_t i = first; i <= last; ++i) b.offsets[i - first] = off[i] - lo;
  b.transitions.assign(g.transitions().begin() + static_cast<std::ptrdiff_t>(lo),
                       g.transitions().begin() + static_cast<std::ptrdiff_t>(hi));
  if (g.has_costs())
    b.costs.assign(g.costs().begin() + static_cast<std::ptrdiff_t>(lo),
                   g.costs().begin() + static_cast<std::ptrdiff_t>(hi));
  b.chi.assign(g.chi().begin() + static_cast<std::ptrdiff_t>(first),
               g.chi().begin() + static_cast<std::ptrdiff_t>(last));
  b.marked.resize(last - first);
  for (std::size_t i = first; i < last; ++i)
    b.marked[i - first] = g.marked(static_cast<state_id>(i)) ? 1 : 0;
  return b;
}

petsc_measure_result petsc_measure(const row_block& rows, const measure_options& options,
                                   const petsc_options& petsc) {
  const auto t0 = std::chrono::steady_clock::now();
  require_costs(rows);
  const system_values values{rows.costs, {}, rows.chi};
  petsc_system sys(rows, petsc, &values);
  petsc_measure_result r = sys.solve(values, options.warm_start, options);
  r.report.setup_seconds += sys.build_seconds();
  r.report.seconds = seconds_since(t0);
  return r;
}

petsc_synthesis_result petsc_synthesize(const row_block& rows, const synthesis_options& options,
                                        const petsc_options& petsc) {
  if (!(options.tolerance >= 0.0))
    throw model_error("synthesis tolerance must be a non-negative number");
  require_costs(rows);
  petsc_synthesis_result out;
  out.ranks = comm_size();
  const double tol = options.tolerance;
  petsc_system sys(rows, petsc);
  const automaton local = local_automaton(rows, sys.ghost());
  const std::size_t nr = rows.num_rows();
  const std::size_t m = rows.transitions.size();
  measure_options eval = options.measure;
  eval.tolerance = std::min(eval.tolerance, std::max(tol / 10, 1e-15));
  // T(q) and the controllable flags, for the closed loop's costs (as apply() gives them).
  std::vector<double> total(nr, 0.0);
  std::vector<unsigned char> controllable(m, 0);
  for (std::size_t i = 0; i < nr; ++i)
    for (auto k = rows.offsets[i]; k < rows.offsets[i + 1]; ++k) {
      total[i] += rows.costs[k];
      controllable[k] = rows.events->controllable(rows.transitions[k].event) ? 1 : 0;
    }
  std::vector<double> cost(m), extra(options.conv == convention::selfloop ? nr : 0);
  auto closed_loop = [&](const std::vector<unsigned char>& en) {
    for (std::size_t i = 0; i < nr; ++i) {
      double enabled = 0.0, disabled = 0.0;
      for (auto k = rows.offsets[i]; k < rows.offsets[i + 1]; ++k)
        (en[k] ? enabled : disabled) += rows.costs[k];
      const bool scaled =
          disabled > 0.0 && options.conv == convention::redistribute && enabled > 0.0;
      const double s = scaled ? total[i] / enabled : 1.0;
      for (auto k = rows.offsets[i]; k < rows.offsets[i + 1]; ++k)
        cost[k] = en[k] ? (scaled ? rows.costs[k] * s : rows.costs[k]) : 0.0;
      if (!extra.empty()) extra[i] = disabled;
    }
    return system_values{cost, extra, rows.chi};
  };

  std::vector<unsigned char> policy(m, 1), next;
  const bool q0_here =
      rows.initial != no_state && rows.initial >= rows.first && rows.initial < rows.last;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto mu_initial = [&](const std::vector<double>& mu) {
    double v = q0_here ? mu[rows.initial - rows.first] : minus_infinity;
    return rows.initial == no_state ? nan : max_over_ranks(v);
  };
  auto check_solve = [&](const petsc_measure_result& x, std::size_t k) {
    if (x.report.status != solve_status::converged)
      out.warnings.push_back(fmt::format(
          "policy evaluation {}: PETSc {} {} after {} iterations (error bound {:.3g})", k, x.ksp,
          to_string(x.report.status), x.report.iterations, x.report.error_bound));
  };
  auto t0 = std::chrono::steady_clock::now();
  petsc_measure_result cur = sys.solve(closed_loop(policy), {}, eval);
  synthesis_iteration row0;
  row0.mu_initial = mu_initial(cur.mu);
  row0.solver_iterations = cur.report.iterations;
  row0.solve_seconds = seconds_since(t0);
  out.iterations.push_back(row0);
  check_solve(cur, 0);
  std::vector<double> ext;
  for (;;) {
    auto t1 = std::chrono::steady_clock::now();
    // Ghost values of μ, then the single-machine improvement step on this rank's rows.
    sys.with_ghosts(cur.mu, ext);
    unsigned long changed_here = improve_policy(local, ext, policy, next, options, nr);
    unsigned long changed = 0;
    MPI_Allreduce(&changed_here, &changed, 1, MPI_UNSIGNED_LONG, MPI_SUM, world());
    const double improve_seconds = seconds_since(t1);
    if (changed == 0) {
      out.converged = true;
      break;
    }
    const std::size_t k = out.iterations.size();
    if (k >= options.max_iterations) {
      out.warnings.push_back(fmt::format(
          "stopped after {} policy evaluations (--max-iterations) while the policy still changed",
          k));
      break;
    }
    auto t2 = std::chrono::steady_clock::now();
    petsc_measure_result nxt = sys.solve(closed_loop(next), cur.mu, eval);
    synthesis_iteration row;
    row.k = k;
    row.mu_initial = mu_initial(nxt.mu);
    row.changed = changed;
    double change = 0.0, decrease = 0.0;
    for (std::size_t i = 0; i < nr; ++i) {
      change = std::max(change, std::abs(nxt.mu[i] - cur.mu[i]));
      decrease = std::max(decrease, cur.mu[i] - nxt.mu[i]);
    }
    row.largest_change = max_over_ranks(change);
    row.largest_decrease = max_over_ranks(decrease);
    row.solver_iterations = nxt.report.iterations;
    row.solve_seconds = seconds_since(t2);
    row.improve_seconds = improve_seconds;
    out.iterations.push_back(row);
    check_solve(nxt, k);
    policy.swap(next);
    cur = std::move(nxt);
  }
  double worst = 0.0;
  std::size_t worst_at = 0;
  for (const auto& row : out.iterations)
    if (row.k >= 1 && row.largest_decrease > worst) {
      worst = row.largest_decrease;
      worst_at = row.k;
    }
  if (worst > std::max(tol, 1e-12))
    out.warnings.push_back(fmt::format(
        "mu decreased by up to {:.3g} at iteration {}: the {} rule is not monotone here", worst,
        worst_at, to_string(options.rule)));
  // The certificate of optimality over every rank's rows.
  sys.with_ghosts(cur.mu, ext);
  const improvement_bound b = largest_improvement(local, ext, options, nr);
  struct {
    double value;
    int rank;
  } mine{b.state == no_state ? minus_infinity : b.value, comm_rank()}, best{0.0, 0};
  MPI_Allreduce(&mine, &best, 1, MPI_DOUBLE_INT, MPI_MAXLOC, world());
  std::uint64_t where = b.state == no_state ? no_state : rows.first + b.state;
  MPI_Bcast(&where, 1, MPI_UINT64_T, best.rank, world());
  out.certificate = std::isfinite(best.value) ? best.value : 0.0;
  out.certificate_state = static_cast<state_id>(where);
  if (out.certificate > tol)
    out.warnings.push_back(
        fmt::format("not optimal: state {} can still improve its one-step value by {:.6g}", where,
                    out.certificate));
  out.mu = std::move(cur.mu);
  out.last_solve = cur.report;
  out.enabled = std::move(policy);
  return out;
}

std::vector<double> gather_on_root(std::span<const double> local) {
  const int size = comm_size(), rank = comm_rank();
  int n = static_cast<int>(local.size());
  std::vector<int> counts(static_cast<std::size_t>(size)), displs(static_cast<std::size_t>(size));
  MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, world());
  std::vector<double> all;
  if (rank == 0) {
    std::size_t total = 0;
    for (int r = 0; r < size; ++r) {
      displs[static_cast<std::size_t>(r)] = static_cast<int>(total);
      total += static_cast<std::size_t>(counts[static_cast<std::size_t>(r)]);
    }
    all.resize(total);
  }
  MPI_Gatherv(local.data(), n, MPI_DOUBLE, all.data(), counts.data(), displs.data(), MPI_DOUBLE, 0,
              world());
  return all;
}

std::vector<unsigned char> gather_on_root(std::span<const unsigned char> local) {
  const int size = comm_size(), rank = comm_rank();
  int n = static_cast<int>(local.size());
  std::vector<int> counts(static_cast<std::size_t>(size)), displs(static_cast<std::size_t>(size));
  MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, world());
  std::vector<unsigned char> all;
  if (rank == 0) {
    std::size_t total = 0;
    for (int r = 0; r < size; ++r) {
      displs[static_cast<std::size_t>(r)] = static_cast<int>(total);
      total += static_cast<std::size_t>(counts[static_cast<std::size_t>(r)]);
    }
    all.resize(total);
  }
  MPI_Gatherv(local.data(), n, MPI_UNSIGNED_CHAR, all.data(), counts.data(), displs.data(),
              MPI_UNSIGNED_CHAR, 0, world());
  return all;
}

double max_over_ranks(double x) {
  double out = x;
  MPI_Allreduce(&x, &out, 1, MPI_DOUBLE, MPI_MAX, world());
  return out;
}

}  // namespace musel::distributed
