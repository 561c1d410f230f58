#include "musel/distributed/compose.hpp"

#include <fmt/format.h>
#include <mpi.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <limits>
#include <string_view>
#include <unordered_map>

#include "musel/compose/compose.hpp"
#include "musel/error.hpp"
#include "util/hash.hpp"

namespace musel::distributed {

namespace {

using detail::fmix64;

int rank_in_world() {
  int r = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &r);
  return r;
}
int size_of_world() {
  int s = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &s);
  return s;
}

std::uint64_t hash_tuple(const state_id* t, std::size_t n) {
  std::uint64_t h = 0x243f6a8885a308d3ULL;
  for (std::size_t i = 0; i < n; ++i) h = fmix64(h ^ t[i]);
  return h;
}

// The owner of a tuple: from other bits of the hash than the table's slot (the high ones).
int owner_of(std::uint64_t h, int size) {
  return static_cast<int>(fmix64(h ^ 0x9e3779b97f4a7c15ULL) % static_cast<std::uint64_t>(size));
}

struct part {
  std::span<const std::uint64_t> offsets;
  std::vector<transition> trans;  // events in the product's table, sorted within each row
  std::span<const double> chi;
  std::vector<unsigned char> marked;
};

// This rank's states: tuples, an open-addressing table over them, χ and marking.
class state_store {
 public:
  explicit state_store(std::size_t arity) : n_(arity) { rehash(10); }

  std::size_t size() const { return chi.size(); }
  const state_id* tuple(std::size_t s) const { return tuples.data() + s * n_; }

  // The local number of tuple t, adding it (with χ and marking from the parts) if new.
  state_id find_or_add(const state_id* t, std::uint64_t h, const std::vector<part>& parts) {
    std::size_t i = slot_of(h);
    const std::size_t mask = slots_.size() - 1;
    for (; slots_[i] != 0; i = (i + 1) & mask) {
      const std::size_t s = slots_[i] - 1;
      if (std::memcmp(tuple(s), t, n_ * sizeof(state_id)) == 0) return static_cast<state_id>(s);
    }
    const std::size_t s = size();
    if (s >= no_state - 1) throw model_error("composition: more than 2^32 - 2 states on one rank");
    tuples.insert(tuples.end(), t, t + n_);
    double x = 0.0;
    bool m = true;
    for (std::size_t k = 0; k < n_; ++k) {
      x += parts[k].chi[t[k]];
      m = m && parts[k].marked[t[k]] != 0;
    }
    chi.push_back(std::clamp(x, -1.0, 1.0));
    marked.push_back(m ? 1 : 0);
    slots_[i] = s + 1;
    if (size() * 4 > slots_.size() * 3) rehash(bits_ + 1);
    return static_cast<state_id>(s);
  }

  std::vector<state_id> tuples;
  std::vector<double> chi;
  std::vector<unsigned char> marked;

 private:
  std::size_t slot_of(std::uint64_t h) const { return static_cast<std::size_t>(h >> (64 - bits_)); }
  void rehash(unsigned bits) {
    bits_ = bits;
    slots_.assign(std::size_t{1} << bits, 0);
    const std::size_t mask = slots_.size() - 1;
    for (std::size_t s = 0; s < size(); ++s) {
      std::size_t i = slot_of(hash_tuple(tuple(s), n_));
      while (slots_[i] != 0) i = (i + 1) & mask;
      slots_[i] = s + 1;
    }
  }
  std::size_t n_;
  unsigned bits_ = 0;
  std::vector<std::size_t> slots_;  // local number + 1; 0 empty
};

// MPI_Alltoallv of u32 buffers, one per destination; returns what each source sent, in
// source order, and the per-source counts.
std::vector<std::uint32_t> exchange(const std::vector<std::vector<std::uint32_t>>& out,
                                    std::vector<int>& recv_counts, std::vector<int>& recv_displs) {
  const int size = static_cast<int>(out.size());
  std::vector<int> send_counts(out.size()), send_displs(out.size());
  std::vector<std::uint32_t> flat;
  std::size_t total = 0;
  for (std::size_t r = 0; r < out.size(); ++r) total += out[r].size();
  flat.reserve(total);
  for (std::size_t r = 0; r < out.size(); ++r) {
    send_displs[r] = static_cast<int>(flat.size());
    send_counts[r] = static_cast<int>(out[r].size());
    flat.insert(flat.end(), out[r].begin(), out[r].end());
  }
  recv_counts.assign(out.size(), 0);
  recv_displs.assign(out.size(), 0);
  MPI_Alltoall(send_counts.data(), 1, MPI_INT, recv_counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
  std::size_t in = 0;
  for (int r = 0; r < size; ++r) {
    recv_displs[static_cast<std::size_t>(r)] = static_cast<int>(in);
    in += static_cast<std::size_t>(recv_counts[static_cast<std::size_t>(r)]);
  }
  std::vector<std::uint32_t> got(in);
  MPI_Alltoallv(flat.data(), send_counts.data(), send_displs.data(), MPI_UINT32_T, got.data(),
                recv_counts.data(), recv_displs.data(), MPI_UINT32_T, MPI_COMM_WORLD);
  return got;
}

}  // namespace

distributed_composition compose_distributed(std::initializer_list<const automaton*> parts,
                                            const distributed_compose_options& options) {
  return compose_distributed(std::span<const automaton* const>(parts.begin(), parts.size()),
                             options);
}

distributed_composition compose_distributed(std::span<const automaton* const> parts_in,
                                            const distributed_compose_options& options) {
  const auto t0 = std::chrono::steady_clock::now();
  if (parts_in.empty()) throw model_error("compose: no automata given");
  for (std::size_t i = 0; i < parts_in.size(); ++i)
    if (parts_in[i] == nullptr) throw model_error(fmt::format("compose: part {} is null", i + 1));
  const int rank = rank_in_world(), size = size_of_world();
  const std::size_t n = parts_in.size();
  event_merge me = merge_events(parts_in);
  const std::size_t num_events = me.table->size();
  std::vector<std::uint32_t> need(num_events, 0);
  distributed_composition out;
  out.alphabet.assign(num_events, 0);
  out.arity = n;
  std::vector<part> parts(n);
  for (std::size_t i = 0; i < n; ++i) {
    const automaton& g = *parts_in[i];
    part& p = parts[i];
    p.offsets = g.offsets();
    p.chi = g.chi();
    p.marked.resize(g.num_states());
    for (state_id s = 0; s < g.num_states(); ++s) p.marked[s] = g.marked(s) ? 1 : 0;
    for (event_id e = 0; e < g.events().size(); ++e)
      if (g.in_alphabet(e)) {
        const event_id r = me.to_result.empty() ? e : me.to_result[i][e];
        ++need[r];
        out.alphabet[r] = 1;
      }
    p.trans.assign(g.transitions().begin(), g.transitions().end());
    if (!me.to_result.empty()) {
      for (auto& t : p.trans) t.event = me.to_result[i][t.event];
      for (state_id s = 0; s < g.num_states(); ++s)
        std::sort(p.trans.begin() + static_cast<std::ptrdiff_t>(g.offsets()[s]),
                  p.trans.begin() + static_cast<std::ptrdiff_t>(g.offsets()[s + 1]),
                  [](const transition& a, const transition& b) { return a.event < b.event; });
    }
  }
  if (std::all_of(parts_in.begin(), parts_in.end(),
                  [](const automaton* g) { return !g->name().empty(); }))
    for (std::size_t i = 0; i < n; ++i) out.name += (i ? "||" : "") + parts_in[i]->name();

  state_store store(n);
  // This rank's rows, in local numbering order: transitions with targets as (owner, local id)
  // once the round's answers are back.
  std::vector<std::uint64_t> offsets{0};
  std::vector<event_id> events;
  std::vector<std::uint64_t> targets;  // owner << 32 | owner's local id
  const bool all_initial = std::all_of(parts_in.begin(), parts_in.end(),
                                       [](const automaton* g) { return g->initial() != no_state; });
  int initial_owner = -1;
  if (all_initial) {
    std::vector<state_id> q0(n);
    for (std::size_t i = 0; i < n; ++i) q0[i] = parts_in[i]->initial();
    const std::uint64_t h = hash_tuple(q0.data(), n);
    initial_owner = owner_of(h, size);
    if (initial_owner == rank) store.find_or_add(q0.data(), h, parts);
  }

  std::size_t expanded = 0;
  std::vector<std::vector<std::uint32_t>> to_owner(static_cast<std::size_t>(size));
  std::vector<std::uint32_t> pending_owner;  // per transition of this round: its owner
  std::vector<std::uint32_t> pending_index;  // its tuple's index in to_owner[owner]
  std::vector<const transition*> head(n), end(n);
  std::vector<state_id> next(n);
  std::vector<int> counts, displs, back_counts, back_displs;
  const std::size_t batch = std::max<std::size_t>(options.batch, 1);
  for (;;) {
    // Expand a batch of this rank's unexpanded states.
    for (auto& b : to_owner) b.clear();
    pending_owner.clear();
    pending_index.clear();
    const std::size_t round_first = events.size();
    const std::size_t stop = std::min(store.size(), expanded + batch);
    for (; expanded < stop; ++expanded) {
      const state_id* cur = store.tuple(expanded);
      for (std::size_t i = 0; i < n; ++i) {
        head[i] = parts[i].trans.data() + parts[i].offsets[cur[i]];
        end[i] = parts[i].trans.data() + parts[i].offsets[cur[i] + 1];
      }
      for (;;) {
        event_id e = std::numeric_limits<event_id>::max();
        for (std::size_t i = 0; i < n; ++i)
          if (head[i] != end[i] && head[i]->event < e) e = head[i]->event;
        if (e == std::numeric_limits<event_id>::max()) break;
        std::uint32_t offered = 0;
        for (std::size_t i = 0; i < n; ++i) {
          if (head[i] != end[i] && head[i]->event == e) {
            next[i] = head[i]->target;
            ++head[i];
            ++offered;
          } else {
            next[i] = cur[i];
          }
        }
        if (offered != need[e]) continue;
        const int owner = owner_of(hash_tuple(next.data(), n), size);
        auto& buf = to_owner[static_cast<std::size_t>(owner)];
        pending_owner.push_back(static_cast<std::uint32_t>(owner));
        pending_index.push_back(static_cast<std::uint32_t>(buf.size() / n));
        buf.insert(buf.end(), next.begin(), next.end());
        events.push_back(e);
        targets.push_back(0);
      }
      offsets.push_back(events.size());
    }
    for (const auto& b : to_owner) out.sent_tuples += b.size() / n;
    // To the owners; they number the tuples and answer with the numbers.
    std::vector<std::uint32_t> got = exchange(to_owner, counts, displs);
    std::vector<std::vector<std::uint32_t>> answers(static_cast<std::size_t>(size));
    for (int r = 0; r < size; ++r) {
      const auto ru = static_cast<std::size_t>(r);
      const std::size_t from = static_cast<std::size_t>(displs[ru]);
      const std::size_t len = static_cast<std::size_t>(counts[ru]);
      answers[ru].reserve(len / n);
      for (std::size_t k = from; k < from + len; k += n) {
        const state_id* t = got.data() + k;
        answers[ru].push_back(store.find_or_add(t, hash_tuple(t, n), parts));
      }
    }
    std::vector<std::uint32_t> ids = exchange(answers, back_counts, back_displs);
    for (std::size_t j = round_first; j < events.size(); ++j) {
      const std::size_t k = j - round_first;
      const std::uint32_t owner = pending_owner[k];
      targets[j] = (std::uint64_t{owner} << 32) |
                   ids[static_cast<std::size_t>(back_displs[owner]) + pending_index[k]];
    }
    ++out.rounds;
    // Termination: every tuple of the round has been answered, so no message is in flight;
    // the product is complete when no rank has an unexpanded state.
    std::uint64_t mine[2] = {store.size() - expanded, store.size()}, all[2] = {0, 0};
    MPI_Allreduce(mine, all, 2, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);
    if (options.max_states && all[1] > options.max_states) {
      std::uint64_t done = expanded, done_all = 0;
      MPI_Allreduce(&done, &done_all, 1, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);
      throw compose_limit_error(options.max_states, done_all, all[1]);
    }
    if (all[1] >= no_state) throw model_error("composition: more than 2^32 - 2 states");
    if (all[0] == 0) break;
  }

  // The global numbering: rank r's states follow those of ranks 0 .. r − 1.
  std::vector<std::uint64_t> per_rank(static_cast<std::size_t>(size));
  const std::uint64_t here = store.size();
  MPI_Allgather(&here, 1, MPI_UINT64_T, per_rank.data(), 1, MPI_UINT64_T, MPI_COMM_WORLD);
  std::vector<std::uint64_t> base(static_cast<std::size_t>(size) + 1, 0);
  for (int r = 0; r < size; ++r)
    base[static_cast<std::size_t>(r) + 1] =
        base[static_cast<std::size_t>(r)] + per_rank[static_cast<std::size_t>(r)];
  std::uint64_t m_here = events.size(), m_all = 0;
  MPI_Allreduce(&m_here, &m_all, 1, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);

  row_block& b = out.rows;
  b.num_states = base.back();
  b.first = base[static_cast<std::size_t>(rank)];
  b.last = base[static_cast<std::size_t>(rank) + 1];
  b.initial = initial_owner < 0
                  ? no_state
                  : static_cast<state_id>(base[static_cast<std::size_t>(initial_owner)]);
  b.events = me.table;
  b.offsets = std::move(offsets);
  b.transitions.resize(events.size());
  for (std::size_t j = 0; j < events.size(); ++j)
    b.transitions[j] = {
        events[j], static_cast<state_id>(base[targets[j] >> 32] + (targets[j] & 0xffffffffULL))};
  b.chi = std::move(store.chi);
  b.marked = std::move(store.marked);
  out.origin = std::move(store.tuples);
  out.num_transitions = m_all;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

automaton gather_plant(const distributed_composition& c) {
  const int rank = rank_in_world(), size = size_of_world();
  const row_block& b = c.rows;
  // Row lengths, transitions (as u32 pairs), χ and marking, gathered in rank order.
  auto gather_bytes = [&](const void* data, std::size_t bytes) {
    int len = static_cast<int>(bytes);
    std::vector<int> lens(static_cast<std::size_t>(size)), at(static_cast<std::size_t>(size));
    MPI_Gather(&len, 1, MPI_INT, lens.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
    std::vector<unsigned char> all;
    if (rank == 0) {
      std::size_t total = 0;
      for (int r = 0; r < size; ++r) {
        at[static_cast<std::size_t>(r)] = static_cast<int>(total);
        total += static_cast<std::size_t>(lens[static_cast<std::size_t>(r)]);
      }
      all.resize(total);
    }
    MPI_Gatherv(data, len, MPI_BYTE, all.data(), lens.data(), at.data(), MPI_BYTE, 0,
                MPI_COMM_WORLD);
    return all;
  };
  std::vector<std::uint64_t> lengths(b.num_rows());
  for (std::size_t i = 0; i < b.num_rows(); ++i) lengths[i] = b.offsets[i + 1] - b.offsets[i];
  const auto len_bytes = gather_bytes(lengths.data(), lengths.size() * sizeof(std::uint64_t));
  const auto tr_bytes =
      gather_bytes(b.transitions.data(), b.transitions.size() * sizeof(transition));
  const auto chi_bytes = gather_bytes(b.chi.data(), b.chi.size() * sizeof(double));
  const auto mark_bytes = gather_bytes(b.marked.data(), b.marked.size());
  if (rank != 0) return automaton();
  automaton::parts p;
  p.name = c.name;
  p.events = b.events;
  p.alphabet = c.alphabet;
  const std::size_t n = b.num_states;
  p.offsets.assign(n + 1, 0);
  for (std::size_t s = 0; s < n; ++s) {
    std::uint64_t len = 0;
    std::memcpy(&len, len_bytes.data() + s * sizeof(std::uint64_t), sizeof(len));
    p.offsets[s + 1] = p.offsets[s] + len;
  }
  p.transitions.resize(tr_bytes.size() / sizeof(transition));
  std::memcpy(p.transitions.data(), tr_bytes.data(), tr_bytes.size());
  p.chi.resize(n);
  std::memcpy(p.chi.data(), chi_bytes.data(), chi_bytes.size());
  p.marked.assign(mark_bytes.begin(), mark_bytes.end());
  p.initial = b.initial;
  return automaton::from_parts(std::move(p));
}

}  // namespace musel::distributed
