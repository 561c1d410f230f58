#include "musel/compose/compose.hpp"

#include <fmt/format.h>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <string_view>
#include <thread>
#include <unordered_map>

#include "musel/error.hpp"
#include "util/hash.hpp"
#include "util/memory.hpp"
#include "util/parallel.hpp"

#ifdef __linux__
#include <sys/mman.h>
#endif

namespace musel {

namespace {

std::string part_label(const automaton& g, std::size_t i) {
  return g.name().empty() ? fmt::format("part {}", i + 1) : fmt::format("'{}'", g.name());
}

// One operand, with its transitions numbered in the result's event table and still sorted by
// event within each state (renumbering can change the order, so remapped rows are re-sorted).
struct component {
  const automaton* g = nullptr;
  const std::uint64_t* offsets = nullptr;
  const transition* trans = nullptr;
  const double* chi = nullptr;
  std::vector<transition> remapped;
  std::vector<unsigned char> marked;
};

using detail::fmix64;

// Two 32-bit components per round, so a pair is hashed by one bijective mix (no collisions
// of the full 64-bit hash at all for binary products).
template <std::size_t Fixed>
inline std::uint64_t hash_tuple(const state_id* t, std::size_t n) {
  if constexpr (Fixed != 0) n = Fixed;
  std::uint64_t h = 0x243f6a8885a308d3ULL;
  std::size_t i = 0;
  for (; i + 1 < n; i += 2) h = fmix64(h ^ (t[i] | (std::uint64_t{t[i + 1]} << 32)));
  if (i < n) h = fmix64(h ^ t[i]);
  return h;
}

// Big arrays are touched at random (the hash table, origin) or grown to hundreds of
// megabytes; on Linux they are asked for transparent huge pages, which cuts TLB misses and page
// faults. Growth is by doubling, as std::vector does, but done here so that the advice comes
// before the new block is first touched.
void advise_huge(void* data, std::size_t bytes) {
  detail::advise_huge_pages(data, bytes);
}

template <class T>
void grow(std::vector<T>& v, std::size_t at_least) {
  std::vector<T> bigger;
  detail::reserve_huge_pages(bigger, std::max({at_least, 2 * v.capacity(), std::size_t{1024}}));
  bigger.insert(bigger.end(), v.begin(), v.end());
  v.swap(bigger);
}

template <class T>
inline void append(std::vector<T>& v, const T& x) {
  if (v.size() == v.capacity()) grow(v, v.size() + 1);
  v.push_back(x);
}

// The state of the BFS. Slots of the hash table hold (low 32 bits of the hash) << 32 | state
// id; the tuple itself lives only in `origin`. The slot index comes from the hash's high bits,
// so the tag filters out almost every mismatch without touching `origin`.
//
// Every lookup is a cache miss (often a TLB miss too) at a random place in the table and, on a
// hit, another one in `origin`. Done one after the other they cost ~200 ns each on the
// benchmark machine; so the search is software-pipelined over a ring of states: the successor
// tuples of state s + lookahead are generated and their table slots prefetched, those of
// s + lookahead / 2 are probed far enough to prefetch the `origin` entry of a tag match, and
// state s is then resolved with its data in cache. The result is the same as a plain BFS.
struct explorer {
  static constexpr std::size_t ring = 16;  // power of two
  static constexpr std::size_t lookahead = ring - 1;
  static constexpr std::size_t probe_ahead = lookahead / 2;

  std::size_t n = 0;
  std::size_t max_states = 0;    // compose_options::max_states (0: none)
  std::size_t limit = no_state;  // the states a product may have
  std::size_t explored = 0;      // states whose successors are all known
  std::function<void(std::size_t, std::size_t)> on_progress;
  std::vector<component> comps;
  std::vector<std::uint32_t> need;  // per result event: how many parts have it in their alphabet

  std::vector<state_id> origin;
  std::vector<std::uint64_t> offsets;
  std::vector<transition> trans;
  std::vector<double> chi;
  std::vector<unsigned char> marked;

  std::vector<std::uint64_t> slots;
  unsigned bits = 0;
  // The dense index, used instead of the hash table when the components' state counts
  // multiply to at most dense_limit: dense[code(tuple)] is the state's id + 1 (0: not yet
  // seen), with code the tuple read as a mixed-radix number. One load a lookup and no tuple
  // comparison; calloc'd, so pages the product never reaches stay untouched.
  struct free_deleter {
    void operator()(state_id* p) const noexcept { std::free(p); }
  };
  std::unique_ptr<state_id[], free_deleter> dense;
  std::vector<std::uint64_t> radix;  // radix[i] = Π_{j > i} |Q_j|
  std::size_t grow_at = 0;
  static constexpr std::uint64_t empty = ~std::uint64_t{0};

  // The ring: per expanded state, its candidate successors (event, tuple, hash).
  std::size_t max_out = 0;
  std::vector<event_id> ring_event;
  std::vector<state_id> ring_tuple;
  std::vector<std::uint64_t> ring_hash;
  std::vector<std::size_t> ring_count;
  std::vector<const transition*> head, end;

  void resize_table(unsigned new_bits) {
    bits = new_bits;
    const std::size_t size = std::size_t{1} << bits;
    slots = {};
    detail::reserve_huge_pages(slots, size);
    slots.assign(size, empty);
    grow_at = (size / 4) * 3;
    const std::size_t mask = size - 1;
    const std::size_t count = chi.size();
    // Reinsertion reads origin in order and writes at random: prefetch a few ahead.
    constexpr std::size_t ahead = 16;
    std::uint64_t pending[ahead];
    for (std::size_t s = 0; s < count + ahead; ++s) {
      if (s >= ahead) {
        const std::uint64_t h = pending[s % ahead];
        std::size_t i = static_cast<std::size_t>(h >> (64 - bits));
        while (slots[i] != empty) i = (i + 1) & mask;
        slots[i] = (h << 32) | (s - ahead);
      }
      if (s < count) {
        const std::uint64_t h = hash_tuple<0>(origin.data() + s * n, n);
        __builtin_prefetch(&slots[static_cast<std::size_t>(h >> (64 - bits))], 1);
        pending[s % ahead] = h;
      }
    }
  }

  template <std::size_t Fixed>
  std::size_t arity() const {
    if constexpr (Fixed != 0) return Fixed;
    return n;
  }

  template <std::size_t Fixed>
  state_id add_state(const state_id* t) {
    const std::size_t nn = arity<Fixed>();
    const std::size_t count = chi.size();
    if (count >= limit) {
      if (max_states) throw compose_limit_error(max_states, explored, count);
      throw model_error("composition: more than 2^32 - 2 states");
    }
    if (origin.size() + nn > origin.capacity()) grow(origin, origin.size() + nn);
    for (std::size_t i = 0; i < nn; ++i) origin.push_back(t[i]);
    double x = 0.0;
    bool m = true;
    for (std::size_t i = 0; i < nn; ++i) {
      x += comps[i].chi[t[i]];
      m = m && comps[i].marked[t[i]] != 0;
    }
    append(chi, std::clamp(x, -1.0, 1.0));
    append(marked, static_cast<unsigned char>(m ? 1 : 0));
    return static_cast<state_id>(count);
  }

  template <std::size_t Fixed>
  std::uint64_t code(const state_id* t) const {
    const std::size_t nn = arity<Fixed>();
    std::uint64_t c = 0;
    for (std::size_t i = 0; i < nn; ++i) c += t[i] * radix[i];
    return c;
  }

  // The key of a tuple: its hash, or its code for the dense index.
  template <std::size_t Fixed, bool Dense>
  std::uint64_t key(const state_id* t) const {
    if constexpr (Dense) return code<Fixed>(t);
    return hash_tuple<Fixed>(t, arity<Fixed>());
  }
  template <bool Dense>
  void prefetch_key(std::uint64_t k) const {
    if constexpr (Dense)
      __builtin_prefetch(dense.get() + k, 1);
    else
      __builtin_prefetch(&slots[static_cast<std::size_t>(k >> (64 - bits))]);
  }

  template <std::size_t Fixed, bool Dense>
  state_id find_or_add(const state_id* t, std::uint64_t h) {
    if constexpr (Dense) {
      state_id& slot = dense[h];
      if (slot == 0) slot = add_state<Fixed>(t) + 1;
      return slot - 1;
    }
    const std::size_t nn = arity<Fixed>();
    const std::uint64_t tag = h << 32;
    const std::size_t mask = slots.size() - 1;
    std::size_t i = static_cast<std::size_t>(h >> (64 - bits));
    for (;;) {
      const std::uint64_t slot = slots[i];
      if (slot == empty) break;
      if ((slot & 0xffffffff00000000ULL) == tag) {
        const auto s = static_cast<state_id>(slot);
        if (std::memcmp(origin.data() + std::size_t{s} * nn, t, nn * sizeof(state_id)) == 0)
          return s;
      }
      i = (i + 1) & mask;
    }
    const state_id s = add_state<Fixed>(t);
    slots[i] = tag | s;
    if (chi.size() > grow_at) resize_table(bits + 1);
    return s;
  }

  // Generates the successors of state s into its ring entry and prefetches their slots:
  // a k-way merge of the components' rows by event, where an event fires when every part
  // that has it in its alphabet offers it here.
  template <std::size_t Fixed, bool Dense>
  void expand(std::size_t s) {
    const std::size_t nn = arity<Fixed>();
    const std::size_t r = s % ring;
    const state_id* cur = origin.data() + s * nn;
    for (std::size_t i = 0; i < nn; ++i) {
      const component& c = comps[i];
      head[i] = c.trans + c.offsets[cur[i]];
      end[i] = c.trans + c.offsets[cur[i] + 1];
    }
    event_id* events = ring_event.data() + r * max_out;
    state_id* tuples = ring_tuple.data() + r * max_out * nn;
    std::uint64_t* hashes = ring_hash.data() + r * max_out;
    std::size_t k = 0;
    for (;;) {
      event_id e = std::numeric_limits<event_id>::max();
      for (std::size_t i = 0; i < nn; ++i)
        if (head[i] != end[i] && head[i]->event < e) e = head[i]->event;
      if (e == std::numeric_limits<event_id>::max()) break;
      std::uint32_t offered = 0;
      state_id* next = tuples + k * nn;
      for (std::size_t i = 0; i < nn; ++i) {
        if (head[i] != end[i] && head[i]->event == e) {
          next[i] = head[i]->target;
          ++head[i];
          ++offered;
        } else {
          next[i] = cur[i];
        }
      }
      if (offered == need[e]) {
        const std::uint64_t h = key<Fixed, Dense>(next);
        prefetch_key<Dense>(h);
        events[k] = e;
        hashes[k] = h;
        ++k;
      }
    }
    ring_count[r] = k;
  }

  // Walks the probe sequences of state s's successors (their slots should be in cache by now)
  // and prefetches the origin entry of the first tag match.
  template <std::size_t Fixed>
  void prefetch_origin(std::size_t s) const {
    const std::size_t nn = arity<Fixed>();
    const std::size_t r = s % ring;
    const std::size_t mask = slots.size() - 1;
    for (std::size_t k = 0; k < ring_count[r]; ++k) {
      const std::uint64_t h = ring_hash[r * max_out + k];
      const std::uint64_t tag = h << 32;
      for (std::size_t i = static_cast<std::size_t>(h >> (64 - bits)); slots[i] != empty;
           i = (i + 1) & mask) {
        if ((slots[i] & 0xffffffff00000000ULL) == tag) {
          __builtin_prefetch(origin.data() +
                             static_cast<std::size_t>(static_cast<state_id>(slots[i])) * nn);
          break;
        }
      }
    }
  }

  template <std::size_t Fixed, bool Dense>
  void resolve(std::size_t s) {
    const std::size_t nn = arity<Fixed>();
    const std::size_t r = s % ring;
    const std::size_t count = ring_count[r];
    if (trans.size() + count > trans.capacity()) grow(trans, trans.size() + count);
    for (std::size_t k = 0; k < count; ++k) {
      const std::size_t j = r * max_out + k;
      trans.push_back(
          {ring_event[j], find_or_add<Fixed, Dense>(ring_tuple.data() + j * nn, ring_hash[j])});
    }
    append(offsets, static_cast<std::uint64_t>(trans.size()));
  }

  // Whether the dense index fits: Π|Q_i| at most dense_limit (then the codes fit 64 bits).
  static constexpr std::uint64_t dense_limit = std::uint64_t{1} << 27;  // 512 MiB of ids at most
  bool choose_dense() {
    std::uint64_t product = 1;
    for (const component& c : comps) {
      const std::uint64_t size = std::max<std::uint64_t>(c.g->num_states(), 1);
      if (product > dense_limit / size) return false;
      product *= size;
    }
    radix.assign(n, 1);
    for (std::size_t i = n; i-- > 1;)
      radix[i - 1] = radix[i] * std::max<std::uint64_t>(comps[i].g->num_states(), 1);
    dense.reset(static_cast<state_id*>(std::calloc(product, sizeof(state_id))));
    if (!dense) throw std::bad_alloc();
    advise_huge(dense.get(), product * sizeof(state_id));
    return true;
  }

  bool used_dense = false;
  template <std::size_t Fixed>
  void run(const state_id* initial, bool use_dense) {
    used_dense = use_dense && choose_dense();
    if (used_dense)
      run_with<Fixed, true>(initial);
    else
      run_with<Fixed, false>(initial);
    dense.reset();
  }

  template <std::size_t Fixed, bool Dense>
  void run_with(const state_id* initial) {
    const std::size_t nn = arity<Fixed>();
    max_out = 0;
    for (const component& c : comps) {
      std::size_t widest = 0;
      for (state_id s = 0; s < c.g->num_states(); ++s)
        widest = std::max<std::size_t>(widest, c.offsets[s + 1] - c.offsets[s]);
      max_out += widest;
    }
    max_out = std::max<std::size_t>(max_out, 1);
    ring_event.resize(ring * max_out);
    ring_tuple.resize(ring * max_out * nn);
    ring_hash.resize(ring * max_out);
    ring_count.assign(ring, 0);
    head.resize(nn);
    end.resize(nn);

    if constexpr (!Dense) resize_table(10);
    find_or_add<Fixed, Dense>(initial, key<Fixed, Dense>(initial));
    offsets.push_back(0);
    std::size_t expanded = 0;
    for (std::size_t s = 0; s < chi.size(); ++s) {
      while (expanded < chi.size() && expanded <= s + lookahead) expand<Fixed, Dense>(expanded++);
      if constexpr (!Dense)
        if (s + probe_ahead < expanded) prefetch_origin<Fixed>(s + probe_ahead);
      explored = s;
      resolve<Fixed, Dense>(s);
      if ((s & 0xffff) == 0xffff && on_progress) on_progress(s + 1, chi.size());
    }
    explored = chi.size();
  }
};

}  // namespace

event_merge merge_events(std::span<const automaton* const> parts) {
  event_merge m;
  const bool shared = std::all_of(parts.begin(), parts.end(), [&](const automaton* g) {
    return g->events_ptr() == parts.front()->events_ptr();
  });
  if (shared) {
    m.table = parts.front()->events_ptr();
    return m;
  }
  std::unordered_map<std::string_view, event_id> index;
  std::vector<std::string_view> names;
  std::vector<unsigned char> in_table_controllable;
  // First part (1-based, 0 = none) that uses the event controllable / uncontrollable.
  std::vector<std::size_t> used_controllable, used_uncontrollable;
  m.to_result.resize(parts.size());
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const automaton& g = *parts[i];
    const event_table& t = g.events();
    auto& map = m.to_result[i];
    map.resize(t.size());
    for (event_id e = 0; e < t.size(); ++e) {
      auto [it, fresh] = index.try_emplace(t.name(e), static_cast<event_id>(names.size()));
      if (fresh) {
        names.push_back(t.name(e));
        in_table_controllable.push_back(0);
        used_controllable.push_back(0);
        used_uncontrollable.push_back(0);
      }
      const event_id r = it->second;
      map[e] = r;
      if (t.controllable(e)) in_table_controllable[r] = 1;
      if (g.in_alphabet(e)) {
        auto& first = t.controllable(e) ? used_controllable[r] : used_uncontrollable[r];
        if (first == 0) first = i + 1;
      }
    }
  }
  auto table = std::make_shared<event_table>();
  for (event_id r = 0; r < names.size(); ++r) {
    const std::size_t c = used_controllable[r], u = used_uncontrollable[r];
    if (c != 0 && u != 0) {
      throw model_error(fmt::format(
          "event '{}' is controllable in {} and uncontrollable in {}; composed parts must agree",
          names[r], part_label(*parts[c - 1], c - 1), part_label(*parts[u - 1], u - 1)));
    }
    // The parts that synchronise on an event decide its flag; a table that merely lists the
    // event without using it only counts when no part uses it.
    const bool controllable = c != 0 || (u == 0 && in_table_controllable[r] != 0);
    table->add(names[r], controllable);
  }
  m.table = std::move(table);
  return m;
}

composition compose(std::span<const automaton* const> parts, const compose_options& options) {
  if (parts.empty()) throw model_error("compose: no automata given");
  for (std::size_t i = 0; i < parts.size(); ++i)
    if (parts[i] == nullptr) throw model_error(fmt::format("compose: part {} is null", i + 1));

  event_merge merge = merge_events(parts);
  const std::size_t n = parts.size();
  const std::size_t num_events = merge.table->size();

  explorer x;
  x.n = n;
  x.max_states = options.max_states;
  x.limit = options.max_states ? std::min<std::size_t>(options.max_states, no_state) : no_state;
  x.on_progress = options.on_progress;
  x.comps.resize(n);
  x.need.assign(num_events, 0);
  std::vector<unsigned char> alphabet(num_events, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const automaton& g = *parts[i];
    component& c = x.comps[i];
    c.g = &g;
    c.offsets = g.offsets().data();
    c.chi = g.chi().data();
    c.marked.resize(g.num_states());
    for (state_id s = 0; s < g.num_states(); ++s) c.marked[s] = g.marked(s) ? 1 : 0;
    for (event_id e = 0; e < g.events().size(); ++e) {
      if (!g.in_alphabet(e)) continue;
      const event_id r = merge.to_result.empty() ? e : merge.to_result[i][e];
      ++x.need[r];
      alphabet[r] = 1;
    }
    if (merge.to_result.empty()) {
      c.trans = g.transitions().data();
    } else {
      const auto& map = merge.to_result[i];
      c.remapped.reserve(g.num_transitions());
      for (const transition& t : g.transitions()) c.remapped.push_back({map[t.event], t.target});
      for (state_id s = 0; s < g.num_states(); ++s) {
        std::sort(c.remapped.begin() + static_cast<std::ptrdiff_t>(g.offsets()[s]),
                  c.remapped.begin() + static_cast<std::ptrdiff_t>(g.offsets()[s + 1]),
                  [](const transition& a, const transition& b) { return a.event < b.event; });
      }
      c.trans = c.remapped.data();
    }
  }

  automaton::parts out;
  if (std::all_of(parts.begin(), parts.end(),
                  [](const automaton* g) { return !g->name().empty(); })) {
    for (std::size_t i = 0; i < n; ++i) out.name += (i ? "||" : "") + parts[i]->name();
  }
  out.events = merge.table;
  out.alphabet = std::move(alphabet);

  const bool all_initial = std::all_of(parts.begin(), parts.end(),
                                       [](const automaton* g) { return g->initial() != no_state; });
  if (all_initial) {
    std::vector<state_id> initial(n);
    for (std::size_t i = 0; i < n; ++i) initial[i] = parts[i]->initial();
    switch (n) {
      case 1:
        x.run<1>(initial.data(), options.index != compose_index::hash);
        break;
      case 2:
        x.run<2>(initial.data(), options.index != compose_index::hash);
        break;
      case 3:
        x.run<3>(initial.data(), options.index != compose_index::hash);
        break;
      case 4:
        x.run<4>(initial.data(), options.index != compose_index::hash);
        break;
      default:
        x.run<0>(initial.data(), options.index != compose_index::hash);
        break;
    }
    out.initial = 0;
  } else {
    x.offsets.push_back(0);
  }
  x.slots = {};

  const std::size_t count = x.chi.size();
  if (count > 0 && options.name_states &&
      std::all_of(parts.begin(), parts.end(),
                  [](const automaton* g) { return g->has_state_names(); })) {
    std::vector<std::vector<std::string>> part_names(n);
    for (std::size_t i = 0; i < n; ++i) part_names[i] = parts[i]->state_names();
    out.names.resize(count);
    // Each name is independent of the others: contiguous ranges of states on the machine's
    // cores (10^7 names were about a tenth of the composition's instructions on one core).
    auto name_range = [&](std::size_t lo, std::size_t hi) {
      for (std::size_t s = lo; s < hi; ++s) {
        std::size_t length = (n - 1) * options.separator.size();
        for (std::size_t i = 0; i < n; ++i) length += part_names[i][x.origin[s * n + i]].size();
        std::string& name = out.names[s];
        name.reserve(length);
        for (std::size_t i = 0; i < n; ++i) {
          if (i) name += options.separator;
          name += part_names[i][x.origin[s * n + i]];
        }
      }
    };
    const std::size_t threads =
        count < 100000 ? 1 : std::clamp<std::size_t>(std::thread::hardware_concurrency(), 1, 8);
    std::vector<std::function<void()>> tasks;
    for (std::size_t k = 0; k < threads; ++k)
      tasks.emplace_back([&, k] { name_range(count * k / threads, count * (k + 1) / threads); });
    detail::run_parallel(std::move(tasks), threads);
  }

  out.offsets = std::move(x.offsets);
  out.transitions = std::move(x.trans);
  out.chi = std::move(x.chi);
  out.marked = std::move(x.marked);

  composition result;
  result.dense_index = x.used_dense;
  result.arity = n;
  result.origin = std::move(x.origin);
  result.plant = automaton::from_parts(std::move(out));
  return result;
}

compose_limit_error::compose_limit_error(std::size_t limit_, std::size_t explored_,
                                         std::size_t found_)
    : model_error(fmt::format(
          "the composition has more than {} states (the limit, --max-states): it stopped "
          "after exploring {} of the {} states found so far; compose fewer or smaller parts, "
          "or raise --max-states if the memory allows",
          limit_, explored_, found_)),
      limit(limit_),
      explored(explored_),
      found(found_) {}

std::size_t bytes_per_state(std::size_t arity, double mean_out_degree, bool named) {
  // tuple, χ, mark, offset, ~2 hash slots (the table is kept at most half full), transitions
  const double bytes = 4.0 * static_cast<double>(arity) + 8 + 1 + 8 + 16 +
                       sizeof(transition) * std::max(mean_out_degree, 1.0) +
                       (named ? 32.0 + 8.0 * static_cast<double>(arity) : 0.0);
  return static_cast<std::size_t>(std::ceil(bytes));
}

composition compose(std::initializer_list<const automaton*> parts, const compose_options& options) {
  return compose(std::span<const automaton* const>(parts.begin(), parts.size()), options);
}

}  // namespace musel
