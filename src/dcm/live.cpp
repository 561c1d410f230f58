// The live view's picture of a DCM (musel/dcm/live.hpp): per-session slots, each with its own
// mutex, relaxed counters for the identification, and one mutex for what changes at a
// mission's end (the series and the performance), so a request costs a few uncontended locks.
#include "musel/dcm/live.hpp"

#include <algorithm>
#include <array>
#include <deque>

#include "util/timer.hpp"

namespace musel {

namespace detail {
class live_slot {
 public:
  std::mutex m;
  std::uint64_t id = 0;
  std::string robot;
  state_id state = 0;
  std::optional<state_id> sup_state;
  std::vector<event_id> enabled;
  std::optional<event_id> decision;
  std::array<live_event, live_last_events> ring{};  // the last events, oldest at `head`
  std::size_t head = 0, size = 0;
  std::uint64_t missions = 0;
  std::vector<std::uint64_t> outcomes;  // per event of the table
  std::uint64_t generation = 0;
  std::optional<dcm_pose> pose;
};
}  // namespace detail

void dcm_live::sampler::add(std::uint64_t k, live_point p) {
  if (tail) {
    points.pop_back();
    tail = false;
  }
  points.push_back(p);
  if (k % stride != 0) {
    tail = true;
    return;
  }
  if (points.size() < live_max_points) return;
  // Full: every other point goes (the first and this latest one stay), the stride doubles.
  std::size_t n = 0;
  for (std::size_t i = 0; i + 1 < points.size(); i += 2) points[n++] = points[i];
  points[n++] = points.back();
  points.resize(n);
  stride *= 2;
}

dcm_live::dcm_live(const automaton& plant, std::chrono::steady_clock::time_point started)
    : plant_(plant), started_(started) {
  const event_table& events = plant.events();
  controllable_.assign(events.size(), 0);
  for (event_id e = 0; e < events.size(); ++e) controllable_[e] = events.controllable(e);
  source_.resize(plant.num_transitions());
  for (state_id q = 0; q < plant.num_states(); ++q)
    for (auto i = plant.offsets()[q]; i < plant.offsets()[q + 1]; ++i) source_[i] = q;
  departures_ = std::make_unique<std::atomic<std::uint64_t>[]>(plant.num_states());
  counts_ = std::make_unique<std::atomic<std::uint64_t>[]>(plant.num_transitions());
  // The tracked entries: breadth first from the initial state, the transitions of the first
  // states with a choice of two events or more.
  if (plant.initial() != no_state) {
    std::vector<unsigned char> seen(plant.num_states(), 0);
    std::deque<state_id> queue{plant.initial()};
    seen[plant.initial()] = 1;
    const auto off = plant.offsets();
    while (!queue.empty() && tracked_.size() < live_tracked_entries) {
      const state_id q = queue.front();
      queue.pop_front();
      if (off[q + 1] - off[q] >= 2 && off[q + 1] - off[q] + tracked_.size() <= live_tracked_entries)
        for (auto i = off[q]; i < off[q + 1]; ++i) tracked_.push_back(i);
      for (const transition& t : plant.out(q))
        if (!seen[t.target]) {
          seen[t.target] = 1;
          queue.push_back(t.target);
        }
    }
  }
  series_.resize(tracked_.size());
}

dcm_live::~dcm_live() = default;

double dcm_live::seconds() const {
  return detail::seconds_since(started_);
}

std::shared_ptr<detail::live_slot> dcm_live::open(std::uint64_t id) {
  auto slot = std::make_shared<detail::live_slot>();
  slot->id = id;
  slot->enabled.reserve(16);
  slot->outcomes.assign(plant_.events().size(), 0);
  std::lock_guard lock(slots_mutex_);
  slots_.emplace(id, slot);
  fleet_changes_.fetch_add(1, std::memory_order_relaxed);
  return slot;
}

void dcm_live::close(const std::shared_ptr<detail::live_slot>& slot) {
  std::lock_guard lock(slots_mutex_);
  slots_.erase(slot->id);
  fleet_changes_.fetch_add(1, std::memory_order_relaxed);
}

void dcm_live::set_robot(detail::live_slot& slot, std::string name) {
  std::lock_guard lock(slot.m);
  slot.robot = std::move(name);
  fleet_changes_.fetch_add(1, std::memory_order_relaxed);
}

void dcm_live::set_pose(detail::live_slot& slot, const dcm_pose& where) {
  std::lock_guard lock(slot.m);
  slot.pose = where;
}

void dcm_live::update(detail::live_slot& slot, state_id state, std::optional<state_id> sup_state,
                      std::span<const event_id> enabled, std::optional<event_id> decision,
                      std::uint64_t generation, std::optional<std::size_t> transition) {
  if (transition) {
    departures_[source_[*transition]].fetch_add(1, std::memory_order_relaxed);
    counts_[*transition].fetch_add(1, std::memory_order_relaxed);
  }
  {
    std::lock_guard lock(slot.m);
    slot.state = state;
    slot.sup_state = sup_state;
    slot.enabled.assign(enabled.begin(), enabled.end());
    slot.decision = decision;
    slot.generation = generation;
    if (transition) {
      const event_id e = plant_.transitions()[*transition].event;
      slot.ring[(slot.head + slot.size) % live_last_events] = {e, seconds()};
      if (slot.size < live_last_events)
        ++slot.size;
      else
        slot.head = (slot.head + 1) % live_last_events;
      if (!controllable_[e]) ++slot.outcomes[e];
    }
  }
  fleet_changes_.fetch_add(1, std::memory_order_relaxed);
}

void dcm_live::unmodelled(state_id state, std::string_view event) {
  departures_[state].fetch_add(1, std::memory_order_relaxed);
  std::lock_guard lock(m_);
  // Bounded: a robot that sends ten thousand invented names does not grow this further.
  auto it = unmodelled_.find({state, std::string(event)});
  if (it != unmodelled_.end())
    ++it->second;
  else if (unmodelled_.size() < 10'000)
    unmodelled_.emplace(std::pair{state, std::string(event)}, 1);
}

void dcm_live::mission_ended(detail::live_slot& slot, std::uint64_t generation,
                             const std::string& name, double performance) {
  {
    std::lock_guard lock(slot.m);
    ++slot.missions;
  }
  std::lock_guard lock(m_);
  const std::uint64_t n = missions_.fetch_add(1, std::memory_order_relaxed) + 1;
  auto g =
      std::lower_bound(generations_.begin(), generations_.end(), generation,
                       [](const generation_state& s, std::uint64_t v) { return s.generation < v; });
  if (g == generations_.end() || g->generation != generation)
    g = generations_.insert(g, generation_state{generation, name, 0, 0.0, {}});
  ++g->missions;
  g->cumulative += performance;
  g->points.add(g->missions, {n, g->cumulative});
  for (std::size_t k = 0; k < tracked_.size(); ++k) {
    const std::size_t t = tracked_[k];
    const std::uint64_t visits = departures_[source_[t]].load(std::memory_order_relaxed);
    if (visits == 0) continue;
    series_[k].add(n, {n, static_cast<double>(counts_[t].load(std::memory_order_relaxed)) /
                              static_cast<double>(visits)});
  }
  fleet_changes_.fetch_add(1, std::memory_order_relaxed);
}

live_fleet dcm_live::fleet() const {
  live_fleet f;
  f.time = seconds();
  std::vector<std::shared_ptr<detail::live_slot>> open;
  {
    std::lock_guard lock(slots_mutex_);
    open.reserve(slots_.size());
    for (const auto& [id, s] : slots_) open.push_back(s);
  }
  f.sessions.reserve(open.size());
  for (const auto& slot : open) {
    live_session s;
    {
      std::lock_guard lock(slot->m);
      s.id = slot->id;
      s.robot = slot->robot;
      s.state = slot->state;
      s.supervisor_state = slot->sup_state;
      s.enabled = slot->enabled;
      s.decision = slot->decision;
      s.last_events.reserve(slot->size);
      for (std::size_t k = 0; k < slot->size; ++k)
        s.last_events.push_back(slot->ring[(slot->head + k) % live_last_events]);
      s.missions = slot->missions;
      for (event_id e = 0; e < slot->outcomes.size(); ++e)
        if (slot->outcomes[e]) s.outcomes.emplace_back(e, slot->outcomes[e]);
      s.generation = slot->generation;
      s.pose = slot->pose;
    }
    for (const transition& t : plant_.out(s.state))
      if (controllable_[t.event] &&
          std::find(s.enabled.begin(), s.enabled.end(), t.event) == s.enabled.end())
        s.disabled.push_back(t.event);
    std::sort(s.disabled.begin(), s.disabled.end());
    f.sessions.push_back(std::move(s));
  }
  return f;
}

live_identification dcm_live::identification() const {
  live_identification r;
  r.departures.resize(plant_.num_states());
  for (state_id q = 0; q < plant_.num_states(); ++q)
    r.departures[q] = departures_[q].load(std::memory_order_relaxed);
  r.counts.resize(plant_.num_transitions());
  for (std::size_t t = 0; t < plant_.num_transitions(); ++t)
    r.counts[t] = counts_[t].load(std::memory_order_relaxed);
  std::lock_guard lock(m_);
  for (std::size_t k = 0; k < tracked_.size(); ++k)
    r.tracked.push_back({tracked_[k], series_[k].points});
  for (const auto& [key, n] : unmodelled_) r.unmodelled.push_back({key.first, key.second, n});
  r.missions = missions_.load(std::memory_order_relaxed);
  return r;
}

live_performance dcm_live::performance() const {
  live_performance r;
  std::lock_guard lock(m_);
  r.missions = missions_.load(std::memory_order_relaxed);
  for (const generation_state& g : generations_)
    r.generations.push_back({g.generation, g.name, g.points.points, g.missions, g.cumulative});
  return r;
}

}  // namespace musel
