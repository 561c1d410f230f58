// The DCM in the loop of a mission environment, as a decision_policy over a dcm_link.
#include "musel/dcm/dcm_policy.hpp"

#include <algorithm>

#include "musel/error.hpp"
#include "musel/policy/environment.hpp"

namespace musel {

dcm_policy::dcm_policy(dcm_link& link, const event_table& events, std::string name,
                       std::uint64_t seed)
    : link_(link), events_(events), name_(std::move(name)), seed_(seed) {}

void dcm_policy::note(const dcm_reply& r) {
  if (r.ok) return;
  ++refused_;
  last_refusal_ = r.error + ": " + r.message;
}

void dcm_policy::start_mission(std::size_t mission) {
  note(link_.reset(stream_seed(seed_, mission, 0)));
}

std::optional<event_id> dcm_policy::choose(const decision& d, std::mt19937_64& /*rng*/) {
  offered_.clear();
  for (event_id e : d.offered) offered_.push_back(events_.name(e));
  const dcm_reply r = link_.decide(offered_);
  note(r);
  if (!r.decision) return std::nullopt;
  const std::optional<event_id> e = events_.find(*r.decision);
  if (!e || std::find(d.offered.begin(), d.offered.end(), *e) == d.offered.end())
    throw model_error("dcm_policy '" + name_ + "': the DCM decided '" + *r.decision +
                      "', which the robot did not offer");
  return e;
}

void dcm_policy::observe(const observed_step& step) {
  note(link_.report(events_.name(step.event)));
}

}  // namespace musel
