// The live view's HTTP API without a browser (docs/protocol.md, "HTTP API"): two robots run
// missions over TCP, and every endpoint is checked against the DCM's `stats` reply and
// against what the test itself counted from the replies (states entered, χ, events), an
// independent tally; bad requests, tokens and roles; many concurrent streams without leaks.
#include <gtest/gtest.h>

#include <dirent.h>
#include <fmt/format.h>
#include <httplib.h>
#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "musel/dcm/client.hpp"
#include "musel/dcm/http_view.hpp"
#include "musel/dcm/server.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/measure/measure.hpp"
#include "musel/synth/synthesize.hpp"
#include "support/fixtures.hpp"
#include "support/models.hpp"

namespace {

using namespace musel;
using namespace musel::fixtures;
using nlohmann::json;

constexpr std::string_view robot_token = "robot-token-0123456789abcdef";
constexpr std::string_view operator_token = "operator-token-0123456789abcdef";

const http_asset page[] = {{"/", "text/html; charset=utf-8", "<!doctype html><title>v</title>"},
                           {"/app.js", "text/javascript", "console.log(1)"},
                           {"/app.css", "text/css", "body{}"}};

// The robot plant with costs, and a policy that disables fight_enemy wherever it is defined.
state_feedback no_fight(const automaton& g) {
  state_feedback f = permissive(g);
  const auto fight = *g.events().find("fight_enemy");
  for (std::size_t i = 0; i < g.num_transitions(); ++i)
    if (g.transitions()[i].event == fight) f.enabled[i] = false;
  return f;
}

// What the test saw of one robot's missions, from the replies alone.
struct tally {
  std::vector<std::string> events;                  // accepted, in order
  std::map<std::string, std::uint64_t> outcomes;    // uncontrollable ones
  std::map<std::size_t, std::uint64_t> departures;  // per state
  std::map<std::size_t, std::uint64_t> counts;      // per transition
  double performance = 0.0;                         // Σ χ of the states entered
  std::uint64_t refused = 0;
  dcm_reply last;
};

// `missions` missions of at most 25 events: the DCM's decision when it gives one, else an
// uncontrollable event of the state (seeded), then a reset that ends the mission.
void run_missions(dcm_link& link, const automaton& g, std::uint64_t seed, int missions, tally& t) {
  std::mt19937_64 rng(seed);
  for (int m = 0; m < missions; ++m) {
    dcm_reply r = link.reset(seed * 100 + static_cast<std::uint64_t>(m));
    for (int k = 0; k < 25; ++k) {
      std::string event;
      if (r.decision) {
        event = *r.decision;
      } else {
        std::vector<event_id> unc;
        for (const transition& tr : g.out(static_cast<state_id>(r.plant_state)))
          if (!g.events().controllable(tr.event)) unc.push_back(tr.event);
        if (unc.empty()) break;
        event = g.events().name(unc[rng() % unc.size()]);
      }
      const auto q = static_cast<state_id>(r.plant_state);
      const std::size_t i = g.find_transition(q, *g.events().find(event));
      r = link.report(event);
      if (!r.ok) ++t.refused;
      EXPECT_TRUE(r.ok) << r.message;
      t.events.push_back(event);
      if (!g.events().controllable(*g.events().find(event))) ++t.outcomes[event];
      ++t.departures[q];
      ++t.counts[i];
      t.performance += g.chi(g.transitions()[i].target);
    }
    t.last = r;
  }
  t.last = link.reset(seed * 100 + 99);  // ends the last mission
}

struct get_result {
  int status = 0;
  std::string body;
  std::string content_type;
  json j;
};

get_result call(httplib::Client& c, const std::string& method, const std::string& path,
                const std::string& token = {}, const std::string& body = {}) {
  httplib::Headers h;
  if (!token.empty()) h.emplace("Authorization", "Bearer " + token);
  httplib::Result r = method == "GET"    ? c.Get(path.c_str(), h)
                      : method == "POST" ? c.Post(path.c_str(), h, body, "application/json")
                      : method == "PUT"  ? c.Put(path.c_str(), h, body, "application/json")
                                         : c.Delete(path.c_str(), h);
  get_result out;
  if (!r) {
    ADD_FAILURE() << method << " " << path << ": " << httplib::to_string(r.error());
    return out;
  }
  out.status = r->status;
  out.body = r->body;
  out.content_type = r->get_header_value("Content-Type");
  if (out.content_type.rfind("application/json", 0) == 0)
    out.j = json::parse(out.body, nullptr, false);
  return out;
}

struct rig {
  std::shared_ptr<dcm> d;
  std::unique_ptr<dcm_server> srv;
  std::unique_ptr<http_view> view;
  std::filesystem::path folder;

  explicit rig(http_view_options vo = {}, std::shared_ptr<const dcm_auth> auth = nullptr) {
    folder = scratch_dir("supervisors");
    dcm_server_config c;
    c.plant = costed_robot_plant();
    c.supervisor_name = "nofight";
    c.initial_supervisor = no_fight(c.plant);
    c.live = true;
    write_file_atomically(folder / "open.json", state_feedback_json(c.plant, permissive(c.plant)));
    write_file_atomically(folder / "broken.json", "{\"enabled\": 3}");
    d = std::make_shared<dcm>(std::move(c));
    dcm_server_options so;
    so.auth = auth;
    so.load.folder = folder;
    srv = std::make_unique<dcm_server>(d, so);
    srv->start();
    vo.auth = auth;
    vo.load.folder = folder;
    vo.assets = page;
    view = std::make_unique<http_view>(*d, vo);
    view->start();
  }
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", view->port());
    c.set_read_timeout(10, 0);
    return c;
  }
};

std::shared_ptr<const dcm_auth> tokens() {
  return std::make_shared<const dcm_auth>(dcm_auth::parse(
      fmt::format("musel-auth: 1\ntokens:\n  - {{name: robot-1, role: robot, token: {}}}\n  - "
                  "{{name: alice, role: operator, token: {}}}\n",
                  robot_token, operator_token),
      "auth.yaml"));
}

TEST(HttpView, EveryEndpointAgreesWithTheDcmAndWithTheRobotsOwnTally) {
  rig r({.open_operator = true});
  const automaton& g = r.d->plant();
  tcp_link a("127.0.0.1", r.srv->port()), b("127.0.0.1", r.srv->port());
  tally ta, tb;
  run_missions(a, g, 1, 5, ta);
  run_missions(b, g, 2, 4, tb);
  // n(q,σ) and N(q) when the ninth (last) mission ended.
  std::map<std::size_t, std::uint64_t> departures9 = ta.departures, counts9 = ta.counts;
  for (const auto& [q, n] : tb.departures) departures9[q] += n;
  for (const auto& [i, n] : tb.counts) counts9[i] += n;
  // A few events into a new mission for robot a: the fleet shows it mid-mission.
  ta.last = a.report("start_mission");
  ASSERT_TRUE(ta.last.ok);
  ta.events.push_back("start_mission");
  ++ta.outcomes["start_mission"];
  {
    const std::size_t i = g.find_transition(g.initial(), *g.events().find("start_mission"));
    ++ta.departures[g.initial()];
    ++ta.counts[i];
  }
  // One event the model does not know: an unmodelled event, and an error in stats.
  EXPECT_FALSE(b.report("teleport").ok);
  const json stats = json::parse(a.request(R"({"type":"stats"})"))["server"];

  httplib::Client c = r.client();
  // Fleet: one row per open session, as the replies said.
  const get_result fleet = call(c, "GET", "/api/fleet");
  ASSERT_EQ(fleet.status, 200) << fleet.body;
  ASSERT_EQ(fleet.j["sessions"].size(), stats["sessions_open"].get<std::size_t>());
  ASSERT_EQ(fleet.j["sessions"].size(), 2u);
  for (const auto& [link, t] : {std::pair{&a, &ta}, std::pair{&b, &tb}}) {
    const json* row = nullptr;
    for (const json& s : fleet.j["sessions"])
      if (s["id"] == link->session()) row = &s;
    ASSERT_NE(row, nullptr) << "session " << link->session();
    EXPECT_EQ((*row)["state"], t->last.state_name);
    EXPECT_EQ((*row)["state_index"], t->last.plant_state);
    EXPECT_EQ((*row)["enabled"], json(t->last.enabled));
    EXPECT_EQ((*row)["decision"], t->last.decision ? json(*t->last.decision) : json(nullptr));
    EXPECT_EQ((*row)["robot"].get<std::string>().rfind("127.0.0.1:", 0), 0u);
    EXPECT_EQ((*row)["generation"], 1);
    // The last ten events, newest last, with times that do not go back.
    const json& last = (*row)["last_events"];
    const std::size_t n = std::min<std::size_t>(10, t->events.size());
    ASSERT_EQ(last.size(), n);
    for (std::size_t k = 0; k < n; ++k)
      EXPECT_EQ(last[k]["event"], t->events[t->events.size() - n + k]);
    for (std::size_t k = 1; k < n; ++k)
      EXPECT_LE(last[k - 1]["time"].get<double>(), last[k]["time"].get<double>());
    EXPECT_EQ((*row)["outcomes"], json(t->outcomes));
    // Disabled: the commands the plant defines at the state that the supervisor does not
    // enable; under this policy only fight_enemy can be one.
    for (const json& e : (*row)["disabled"]) EXPECT_EQ(e, "fight_enemy");
  }
  const auto row_of = [&](const tcp_link& l) {
    for (const json& s : fleet.j["sessions"])
      if (s["id"] == l.session()) return s;
    return json();
  };
  EXPECT_EQ(row_of(a)["missions"], 5);
  EXPECT_EQ(row_of(b)["missions"], 4);

  // Identification: N(q) and n(q,σ) as the robots' replies gave them, summing to stats.
  const get_result id = call(c, "GET", "/api/identification");
  ASSERT_EQ(id.status, 200) << id.body;
  std::map<std::size_t, std::uint64_t> departures = ta.departures, counts = ta.counts;
  for (const auto& [q, n] : tb.departures) departures[q] += n;
  for (const auto& [i, n] : tb.counts) counts[i] += n;
  ++departures[tb.last.plant_state];  // the unmodelled "teleport"
  std::uint64_t visits = 0;
  for (const json& s : id.j["states"]) {
    const std::size_t q = s["state_index"];
    EXPECT_EQ(s["visits"], departures[q]) << s["state"];
    EXPECT_NEAR(s["accuracy"].get<double>(),
                std::sqrt(std::log(2 / 0.05) / (2.0 * static_cast<double>(departures[q]))), 1e-12);
    visits += s["visits"].get<std::uint64_t>();
  }
  EXPECT_EQ(id.j["states"].size(), departures.size());
  EXPECT_EQ(visits, stats["events"].get<std::uint64_t>() + 1);
  ASSERT_EQ(id.j["unmodelled"].size(), 1u);
  EXPECT_EQ(id.j["unmodelled"][0]["event"], "teleport");
  EXPECT_EQ(id.j["unmodelled"][0]["state"], tb.last.state_name);
  EXPECT_EQ(id.j["missions"], 9);
  ASSERT_FALSE(id.j["series"].empty());
  int checked = 0;
  for (const json& s : id.j["series"]) {
    const auto q = *g.find_state(s["state"].get<std::string>());
    const std::size_t i = g.find_transition(q, *g.events().find(s["event"].get<std::string>()));
    if (s["points"].empty()) continue;
    // The last point: after the ninth mission, n/N then (robot a's unfinished mission and
    // the unmodelled event came after it, so only the missions' own counts).
    const json& p = s["points"].back();
    EXPECT_EQ(p[0], 9);
    EXPECT_NEAR(p[1].get<double>(),
                static_cast<double>(counts9[i]) / static_cast<double>(departures9[q]), 1e-12)
        << s["state"] << " " << s["event"];
    ++checked;
  }
  EXPECT_GE(checked, 2);

  // Performance: one generation, the missions' Σ χ as the test added it up.
  const get_result perf = call(c, "GET", "/api/performance");
  ASSERT_EQ(perf.status, 200) << perf.body;
  ASSERT_EQ(perf.j["generations"].size(), 1u);
  const json& gen = perf.j["generations"][0];
  EXPECT_EQ(gen["generation"], 1);
  EXPECT_EQ(gen["name"], "nofight");
  EXPECT_EQ(gen["missions"], 9);
  ASSERT_EQ(gen["points"].size(), 9u);
  // Robot a's open mission added "start_mission" (χ of the state it enters) after its
  // missions: not yet in the performance.
  const double open_part = g.chi(
      g.transitions()[g.find_transition(g.initial(), *g.events().find("start_mission"))].target);
  EXPECT_NEAR(gen["points"].back()[1].get<double>(), ta.performance - open_part + tb.performance,
              1e-9);
  EXPECT_EQ(gen["points"].back()[0], 9);

  // Supervisor: the disabled pairs are exactly the fight_enemy transitions; μ(initial) as
  // the measure of the closed loop gives it.
  const get_result sup = call(c, "GET", "/api/supervisor");
  ASSERT_EQ(sup.status, 200) << sup.body;
  EXPECT_EQ(sup.j["generation"], stats["generation"]);
  EXPECT_EQ(sup.j["name"], stats["supervisor"]);
  std::set<std::pair<std::string, std::string>> expected, served;
  for (std::size_t i = 0; i < g.num_transitions(); ++i)
    if (g.events().name(g.transitions()[i].event) == "fight_enemy")
      for (state_id q = 0; q < g.num_states(); ++q)
        if (g.offsets()[q] <= i && i < g.offsets()[q + 1])
          expected.emplace(g.state_name(q), "fight_enemy");
  for (const json& p : sup.j["disabled"]) served.emplace(p[0], p[1]);
  EXPECT_EQ(served, expected);
  EXPECT_FALSE(expected.empty());
  const closed_loop cl = apply(g, no_fight(g), convention::redistribute);
  EXPECT_NEAR(sup.j["mu_initial"].get<double>(), measure(cl.loop).mu[cl.loop.initial()], 1e-9);
  EXPECT_EQ(perf.j["mu_initial"], sup.j["mu_initial"]);

  // Plant and its drawing.
  const get_result plant = call(c, "GET", "/api/plant");
  ASSERT_EQ(plant.status, 200);
  EXPECT_EQ(plant.j["states"].size(), g.num_states());
  EXPECT_EQ(plant.j["transitions"].size(), g.num_transitions());
  EXPECT_EQ(plant.j["initial"], g.state_name(g.initial()));
  const get_result svg = call(c, "GET", "/api/plant.svg");
  ASSERT_EQ(svg.status, 200) << svg.body;
  EXPECT_EQ(svg.content_type, "image/svg+xml");
  EXPECT_NE(svg.body.find("id=\"s-0\""), std::string::npos);
  const transition& t0 = g.out(g.initial()).front();
  EXPECT_NE(svg.body.find(fmt::format("id=\"t-{}-{}\"", g.initial(), t0.event)), std::string::npos);

  // No adaptation, no arena.
  const get_result ad = call(c, "GET", "/api/adaptation");
  ASSERT_EQ(ad.status, 200);
  EXPECT_EQ(ad.j["enabled"], false);
  const get_result arena = call(c, "GET", "/api/arena");
  EXPECT_EQ(arena.status, 404);
  EXPECT_TRUE(arena.j.contains("error"));

  // The operator's downloads: the costs and the policy in force, readable back.
  const get_result csv = call(c, "GET", "/api/operator/costs.csv");
  ASSERT_EQ(csv.status, 200);
  EXPECT_EQ(csv.body, to_costs_csv(g));
  const get_result pol = call(c, "GET", "/api/operator/policy.json");
  ASSERT_EQ(pol.status, 200);
  EXPECT_EQ(parse_state_feedback_json(g, pol.body, "policy.json"), no_fight(g));
  const get_result list = call(c, "GET", "/api/operator/supervisors");
  ASSERT_EQ(list.status, 200);
  EXPECT_EQ(list.j["supervisors"].size(), 2u);
  // Load: generation 2, in force for the sessions at their next reset.
  const get_result load = call(c, "POST", "/api/operator/load", {}, R"({"name":"open.json"})");
  ASSERT_EQ(load.status, 200) << load.body;
  EXPECT_EQ(load.j["generation"], 2);
  EXPECT_EQ(call(c, "GET", "/api/supervisor").j["disabled"].size(), 0u);
  EXPECT_EQ(r.d->generation(), 2u);
  a.close();
  b.close();
}

TEST(HttpView, TheStreamSendsTheFleetAndAnUpdateWhenARobotMoves) {
  rig r;
  tcp_link a("127.0.0.1", r.srv->port());
  a.reset(1);
  httplib::Client c = r.client();
  std::mutex m;
  std::vector<json> updates;
  std::atomic<bool> done{false};
  std::thread reader([&] {
    std::string buffer;
    c.Get("/api/stream", [&](const char* data, std::size_t n) {
      buffer.append(data, n);
      for (std::size_t end; (end = buffer.find("\n\n")) != std::string::npos;) {
        const std::string block = buffer.substr(0, end);
        buffer.erase(0, end + 2);
        const auto at = block.find("data: ");
        if (block.rfind("event: update\n", 0) == 0 && at != std::string::npos) {
          std::lock_guard lock(m);
          updates.push_back(json::parse(block.substr(at + 6)));
        }
      }
      return !done.load();
    });
  });
  auto wait_for = [&](std::size_t n) {
    for (int k = 0; k < 300; ++k) {
      {
        std::lock_guard lock(m);
        if (updates.size() >= n) return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  };
  ASSERT_TRUE(wait_for(1));
  {
    std::lock_guard lock(m);
    EXPECT_EQ(updates[0]["fleet"]["sessions"].size(), 1u);
    EXPECT_EQ(updates[0]["fleet"]["sessions"][0]["state"], "base|full|ok");
  }
  std::size_t before = 0;
  {
    std::lock_guard lock(m);
    before = updates.size();
  }
  const dcm_reply moved = a.report("start_mission");
  // The update that carries the move: other updates (the figures' announcements) may come
  // first, so wait for it rather than for the next one (up to 3 s: a liveness bound, not a
  // timing target, which bench_http_view measures).
  bool seen = false;
  for (int k = 0; k < 300 && !seen; ++k) {
    {
      std::lock_guard lock(m);
      for (std::size_t i = before; i < updates.size() && !seen; ++i) {
        const json& u = updates[i];
        seen = u["fleet"]["sessions"][0]["state"] == moved.state_name;
        if (seen) {
          EXPECT_GT(u["seq"].get<std::uint64_t>(), updates[0]["seq"].get<std::uint64_t>());
          EXPECT_NE(std::find(u["changed"].begin(), u["changed"].end(), "fleet"),
                    u["changed"].end());
        }
      }
    }
    if (!seen) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(seen) << "no update with the state '" << moved.state_name << "' within 3 s";
  done = true;
  a.reset(2);  // one more update, so the reader's callback returns false
  reader.join();
  a.close();
}

TEST(HttpView, BadRequestsGetTheirStatusAndAJsonError) {
  rig closed;  // no --auth, no --http-operator: the operator endpoints are refused
  httplib::Client c0 = closed.client();
  for (const char* path :
       {"/api/operator/supervisors", "/api/operator/costs.csv", "/api/operator/policy.json"}) {
    const get_result g = call(c0, "GET", path);
    EXPECT_EQ(g.status, 403) << path;
    EXPECT_NE(g.j["error"].get<std::string>().find("--http-operator"), std::string::npos);
  }
  EXPECT_EQ(call(c0, "POST", "/api/operator/load", {}, R"({"name":"open.json"})").status, 403);
  EXPECT_EQ(closed.d->generation(), 1u);

  rig r({.open_operator = true, .max_body = 1024});
  httplib::Client c = r.client();
  const auto expect = [&](const std::string& method, const std::string& path, int status,
                          const std::string& body = {}, const std::string& says = {}) {
    const get_result g = call(c, method, path, {}, body);
    EXPECT_EQ(g.status, status) << method << " " << path << ": " << g.body;
    ASSERT_TRUE(g.j.is_object()) << method << " " << path << ": " << g.body;
    ASSERT_TRUE(g.j.contains("error"));
    if (!says.empty()) {
      EXPECT_NE(g.j["error"].get<std::string>().find(says), std::string::npos) << g.j["error"];
    }
  };
  expect("GET", "/api/nothing", 404, {}, "/api/nothing");
  expect("GET", "/favicon.ico", 404);
  expect("POST", "/api/fleet", 405, "{}", "GET only");
  expect("DELETE", "/api/plant", 405);
  expect("GET", "/api/operator/load", 405, {}, "POST only");
  expect("PUT", "/api/operator/adaptation", 405);
  expect("POST", "/api/operator/load", 400, "{\"name\":", "not JSON");
  expect("POST", "/api/operator/load", 400, "[1,2]", "object");
  expect("POST", "/api/operator/load", 400, "{}", "missing \"name\"");
  expect("POST", "/api/operator/load", 400, R"({"name":7})", "string");
  expect("POST", "/api/operator/load", 404, R"({"name":"S9.yaml"})", "no supervisor 'S9.yaml'");
  expect("POST", "/api/operator/load", 400, R"({"name":"../etc/passwd"})", "plain file name");
  expect("POST", "/api/operator/load", 409, R"({"name":"broken.json"})");
  expect("POST", "/api/operator/load", 413, std::string(4096, ' '), "too large");
  expect("POST", "/api/operator/adaptation", 400, R"({"paused":"yes"})", "true or false");
  expect("POST", "/api/operator/adaptation", 409, R"({"paused":true})", "--adapt");
  EXPECT_EQ(r.d->generation(), 1u);  // nothing was loaded
  // The page's files need no token and are served as given.
  const get_result index = call(c, "GET", "/");
  EXPECT_EQ(index.status, 200);
  EXPECT_EQ(index.body, page[0].bytes);
  EXPECT_EQ(call(c, "GET", "/app.js").content_type, "text/javascript");
}

TEST(HttpView, WithAuthEveryApiRequestNeedsATokenAndTheOperatorEndpointsAnOperatorToken) {
  rig r({}, tokens());
  httplib::Client c = r.client();
  const std::string robot(robot_token), op(operator_token);
  for (const char* path :
       {"/api/fleet", "/api/plant", "/api/stream", "/api/operator/supervisors"}) {
    const get_result none = call(c, "GET", path);
    EXPECT_EQ(none.status, 401) << path;
    EXPECT_TRUE(none.j.contains("error"));
    EXPECT_EQ(call(c, "GET", path, "not-a-token-of-this-server").status, 401) << path;
  }
  httplib::Headers basic{{"Authorization", "Basic dXNlcjpwdw=="}};
  EXPECT_EQ(c.Get("/api/fleet", basic)->status, 401);
  EXPECT_EQ(c.Get("/api/fleet")->get_header_value("WWW-Authenticate"), "Bearer");
  EXPECT_EQ(call(c, "GET", "/api/fleet", robot).status, 200);
  EXPECT_EQ(call(c, "GET", "/api/supervisor", robot).status, 200);
  for (const char* path :
       {"/api/operator/supervisors", "/api/operator/costs.csv", "/api/operator/policy.json"}) {
    const get_result g = call(c, "GET", path, robot);
    EXPECT_EQ(g.status, 403) << path;
    EXPECT_NE(g.j["error"].get<std::string>().find("operator token"), std::string::npos);
    EXPECT_EQ(call(c, "GET", path, op).status, 200) << path;
  }
  EXPECT_EQ(call(c, "POST", "/api/operator/load", robot, R"({"name":"open.json"})").status, 403);
  EXPECT_EQ(r.d->generation(), 1u);
  EXPECT_EQ(call(c, "POST", "/api/operator/load", op, R"({"name":"open.json"})").status, 200);
  EXPECT_EQ(r.d->generation(), 2u);
  // The page itself holds no data: no token needed.
  EXPECT_EQ(call(c, "GET", "/").status, 200);
  EXPECT_EQ(call(c, "GET", "/app.css").status, 200);
  // A robot with a token is named by it in the fleet.
  tcp_link_options lo;
  lo.token = robot;
  tcp_link a("127.0.0.1", r.srv->port(), lo);
  a.reset(3);
  const get_result fleet = call(c, "GET", "/api/fleet", robot);
  ASSERT_EQ(fleet.j["sessions"].size(), 1u);
  EXPECT_EQ(fleet.j["sessions"][0]["robot"], "robot-1");
  a.close();
}

// The gamble world of test_adapt.cpp: home --go_risky/go_safe--> risky (win +1 / lose -1) or
// safe (calm +0.3), back home. Designed for a win 72 % of the time; the world wins 27 %.
automaton gamble(double win_cost) {
  auto events = std::make_shared<event_table>();
  const event_id risky_e = events->add("go_risky", true), safe_e = events->add("go_safe", true);
  const event_id win = events->add("win", false), lose = events->add("lose", false);
  const event_id calm = events->add("calm", false), back = events->add("back", false);
  automaton_builder b(events, "gamble");
  const state_id home = b.add_state("home"), risky = b.add_state("risky"),
                 safe = b.add_state("safe"), good = b.add_state("good", 1.0),
                 bad = b.add_state("bad", -1.0), fine = b.add_state("fine", 0.3);
  b.set_initial(home);
  b.add_transition(home, risky_e, risky, 0.45);
  b.add_transition(home, safe_e, safe, 0.45);
  b.add_transition(risky, win, good, win_cost);
  b.add_transition(risky, lose, bad, 0.9 - win_cost);
  b.add_transition(safe, calm, fine, 0.9);
  for (state_id q : {good, bad, fine}) b.add_transition(q, back, home, 0.9);
  return std::move(b).build();
}

TEST(HttpView, AdaptationShowsTheRedesignWithItsReasonAndTheOperatorHoldsRedesigns) {
  dcm_server_config c;
  c.plant = gamble(0.72);
  c.initial_supervisor = synthesize(c.plant).policy;
  c.supervisor_name = "S*";
  adaptation_options o;
  o.window = 200;
  o.theta = 0.1;
  o.drift = {.epsilon = 0.05, .delta = 0.05, .min_visits = 100, .tests_per_window = 10};
  o.synchronous = true;
  c.adapt = o;
  c.live = true;
  dcm d(std::move(c));
  http_view view(d, {.open_operator = true});
  view.start();
  httplib::Client client("127.0.0.1", view.port());
  std::mt19937_64 world(5);
  std::bernoulli_distribution win(0.27);
  {
    session_link link(d);
    for (std::uint64_t m = 0; m < 600 && d.generation() == 1; ++m) {
      dcm_reply r = link.reset(m);
      r = link.report(*r.decision);
      r = link.report(r.state_name == "risky" ? (win(world) ? "win" : "lose") : "calm");
      r = link.report("back");
    }
    link.reset(1000);  // ends the last mission
  }
  ASSERT_EQ(d.generation(), 2u) << "no redesign in 600 missions";
  const get_result a = call(client, "GET", "/api/adaptation");
  ASSERT_EQ(a.status, 200) << a.body;
  EXPECT_EQ(a.j["enabled"], true);
  EXPECT_EQ(a.j["paused"], false);
  ASSERT_EQ(a.j["redesigns"].size(), 1u);
  const json& r = a.j["redesigns"][0];
  const adaptation_status status = d.adaptation();
  const redesign_record& rec = status.redesigns[0];
  EXPECT_EQ(r["generation"], 2);
  EXPECT_EQ(r["mission"], rec.mission);
  EXPECT_EQ(r["ok"], true);
  ASSERT_FALSE(rec.moved.empty());
  EXPECT_NE(r["reason"].get<std::string>().find(
                fmt::format("'{}' moved", d.plant().state_name(rec.moved[0].state))),
            std::string::npos)
      << r["reason"];
  EXPECT_GE(r["time"].get<double>(), -1.0);  // within the run, to the second of its UTC stamp
  EXPECT_LE(r["time"].get<double>(), d.live()->seconds() + 1.0);
  // The tested states under the supervisor in force (none may have been tested yet since the
  // redesign): each with its statistic against its threshold.
  for (const json& st : a.j["states"]) {
    EXPECT_TRUE(st["test"] == "design" || st["test"] == "drift");
    EXPECT_EQ(st["drifted"], st["statistic"].get<double>() > st["threshold"].get<double>());
  }
  // Two generations of performance, the missions split between them.
  const get_result p = call(client, "GET", "/api/performance");
  ASSERT_EQ(p.j["generations"].size(), 2u);
  EXPECT_EQ(p.j["generations"][0]["missions"].get<std::uint64_t>() +
                p.j["generations"][1]["missions"].get<std::uint64_t>(),
            p.j["missions"].get<std::uint64_t>());
  EXPECT_EQ(p.j["generations"][0]["missions"], rec.mission);
  // Held: a requested redesign waits; resumed, it runs.
  ASSERT_EQ(call(client, "POST", "/api/operator/adaptation", {}, R"({"paused":true})").status, 200);
  EXPECT_EQ(call(client, "GET", "/api/adaptation").j["paused"], true);
  d.redesign();
  EXPECT_EQ(d.adaptation().redesigns.size(), 1u);
  ASSERT_EQ(call(client, "POST", "/api/operator/adaptation", {}, R"({"paused":false})").status,
            200);
  EXPECT_EQ(d.adaptation().redesigns.size(), 2u);
  const get_result b = call(client, "GET", "/api/adaptation");
  EXPECT_EQ(b.j["paused"], false);
  EXPECT_EQ(b.j["redesigns"][1]["reason"], "requested");
  // An adaptive DCM loads nothing.
  EXPECT_EQ(call(client, "POST", "/api/operator/load", {}, R"({"name":"x.json"})").status, 409);
  view.stop();
}

std::string refusal(const http_view_options& o) {
  try {
    http_view::check(o);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(HttpView, AnAddressBeyondLoopbackNeedsAuth) {
  const std::string why = refusal({.host = "0.0.0.0", .port = 8080});
  EXPECT_NE(why.find("without --auth"), std::string::npos) << why;
  EXPECT_EQ(refusal({.host = "0.0.0.0", .port = 8080, .auth = tokens()}), "(no error)");
  EXPECT_NE(refusal({.host = "127.0.0.1", .auth = tokens(), .open_operator = true})
                .find("--http-operator"),
            std::string::npos);
}

// The view's threads (named musel-view) run in the scheduling class and at the nice asked
// for: SCHED_BATCH is policy 3 in /proc/self/task/TID/stat (field 41), SCHED_IDLE 5, the nice
// field 19.
TEST(HttpView, TheViewsThreadsRunInTheSchedulingClassAndAtTheNiceAsked) {
  const auto view_threads = [] {
    std::vector<std::pair<int, int>> out;  // (policy, nice) of each musel-view thread
    DIR* d = opendir("/proc/self/task");
    while (dirent* e = d ? readdir(d) : nullptr) {
      if (e->d_name[0] == '.') continue;
      const std::string task = std::string("/proc/self/task/") + e->d_name;
      std::string comm, stat;
      std::getline(std::ifstream(task + "/comm"), comm);
      std::getline(std::ifstream(task + "/stat"), stat);
      if (comm != "musel-view") continue;
      // The fields after the command's closing parenthesis, from field 3 (the state).
      std::istringstream in(stat.substr(stat.rfind(')') + 2));
      std::vector<std::string> f{"", "", ""};
      for (std::string w; in >> w;) f.push_back(w);
      if (f.size() > 41) out.emplace_back(std::stoi(f[41]), std::stoi(f[19]));
    }
    if (d) closedir(d);
    return out;
  };
  // The nice is added to the starting thread's, once (not again in a request thread that
  // inherited its listener's).
  const int base = getpriority(PRIO_PROCESS, static_cast<id_t>(gettid()));
  using enum view_scheduling;
  for (const auto& [scheduling, nice] :
       {std::pair{batch, 0}, std::pair{batch, 5}, std::pair{normal, 3}, std::pair{idle, 0}}) {
    rig r({.nice = nice, .scheduling = scheduling});
    httplib::Client c = r.client();
    EXPECT_EQ(call(c, "GET", "/api/fleet").status, 200);
    int n = 0;
    c.Get("/api/stream", [&](const char*, std::size_t) { return ++n < 2; });
    const auto threads = view_threads();
    EXPECT_GE(threads.size(), 3u);  // the listener, the broadcaster, the pool
    const int expected = scheduling == batch  ? SCHED_BATCH
                         : scheduling == idle ? SCHED_IDLE
                                              : SCHED_OTHER;
    for (const auto& [policy, its_nice] : threads) {
      EXPECT_EQ(policy, expected) << "scheduling " << static_cast<int>(scheduling);
      EXPECT_EQ(its_nice, std::min(19, base + nice))
          << "scheduling " << static_cast<int>(scheduling);
    }
  }
}

std::size_t count_entries(const char* dir) {
  std::size_t n = 0;
  if (DIR* d = opendir(dir)) {
    while (readdir(d)) ++n;
    closedir(d);
  }
  return n;
}

std::size_t resident_kib() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stoul(line.substr(6));
  return 0;
}

// 100 pages follow the stream for a few seconds while four robots run missions; then the
// streams close, and the server is back to its threads, descriptors and (within a margin)
// memory, the robots never refused. bench_http_view runs it for a minute.
TEST(HttpView, AHundredStreamsComeAndGoWithoutLeaksAndTheRobotsCarryOn) {
  rig r({.max_streams = 128});
  const automaton& g = r.d->plant();
  std::atomic<bool> stop_robots{false};
  std::atomic<std::uint64_t> robot_errors{0}, robot_events{0};
  std::vector<std::thread> robots;
  for (int i = 0; i < 4; ++i)
    robots.emplace_back([&, i] {
      tcp_link link("127.0.0.1", r.srv->port());
      for (int m = 0; !stop_robots; ++m) {
        tally t;
        run_missions(link, g, static_cast<std::uint64_t>(i * 1000 + m), 1, t);
        robot_events += t.events.size();
        robot_errors += t.refused;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
      link.close();
    });
  // Warm up: one stream, so that lazily made things (the pool's threads) exist before.
  {
    httplib::Client c = r.client();
    int n = 0;
    c.Get("/api/stream", [&](const char*, std::size_t) { return ++n < 2; });
  }
  for (int k = 0; k < 200 && r.view->streams() > 0; ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const std::size_t threads0 = count_entries("/proc/self/task");
  const std::size_t fds0 = count_entries("/proc/self/fd");
  const std::size_t rss0 = resident_kib();

  std::atomic<bool> stop{false};
  std::atomic<std::size_t> opened{0}, updates{0};
  std::vector<std::thread> pages;
  for (int i = 0; i < 100; ++i)
    pages.emplace_back([&] {
      httplib::Client c = r.client();
      bool counted = false;
      c.Get("/api/stream", [&](const char* data, std::size_t n) {
        if (!counted) {
          counted = true;
          ++opened;
        }
        if (std::string_view(data, n).find("event: update") != std::string_view::npos) ++updates;
        return !stop.load();
      });
    });
  for (int k = 0; k < 500 && opened < 100; ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(opened.load(), 100u);
  EXPECT_EQ(r.view->streams(), 100u);
  const std::size_t before = updates;
  std::this_thread::sleep_for(std::chrono::seconds(3));
  const double per_page = static_cast<double>(updates - before) / 100.0 / 3.0;
  stop = true;
  for (std::thread& t : pages) t.join();
  for (int k = 0; k < 500 && r.view->streams() > 0; ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  stop_robots = true;
  for (std::thread& t : robots) t.join();
  EXPECT_EQ(r.view->streams(), 0u);
  std::cout << "[ streams ] 100 pages: " << per_page << " updates a second each; threads "
            << threads0 << " -> " << count_entries("/proc/self/task") << ", descriptors " << fds0
            << " -> " << count_entries("/proc/self/fd") << ", RSS " << rss0 << " -> "
            << resident_kib() << " KiB; robots: " << robot_events << " events, " << robot_errors
            << " refused\n";
  // Every page keeps getting updates (robots move all the time); the rate itself (at least 5
  // a second at 50 robots and 10 pages) is bench_http_view's, not a test's.
  EXPECT_GE(per_page, 1.0);
  // The robots' threads are gone too; the pool's threads stay, so the count is the same.
  EXPECT_LE(count_entries("/proc/self/task"), threads0);
  EXPECT_LE(count_entries("/proc/self/fd"), fds0);
  EXPECT_LT(resident_kib(), rss0 + 16 * 1024);  // within 16 MiB (the clients' own stacks)
  EXPECT_EQ(robot_errors.load(), 0u);
  EXPECT_GT(robot_events.load(), 100u);
}

}  // namespace
