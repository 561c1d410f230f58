// The DCM's live view over HTTP (musel/dcm/http_view.hpp): cpp-httplib's server on a thread
// pool of its own, JSON built from snapshots of dcm::live(), one broadcaster thread that
// builds each stream update once for every open page.
#include "musel/dcm/http_view.hpp"

#include <fmt/format.h>

#include <pthread.h>
#include <sched.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <httplib.h>
#include <algorithm>
#include <asio.hpp>
#include <atomic>
#include <cerrno>
#include <condition_variable>
#include <ctime>
#include <fstream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <utility>

#include "musel/error.hpp"
#include "musel/identify/identify.hpp"
#include "musel/io/dot.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/measure/measure.hpp"

extern char** environ;

namespace musel {

namespace {
using json = nlohmann::ordered_json;
using clock_type = std::chrono::steady_clock;

// Plants larger than this are not drawn (Graphviz would take minutes; the page says so).
constexpr std::size_t max_drawn_states = 2000;

const std::set<std::string> get_paths{"/api/fleet",
                                      "/api/plant",
                                      "/api/plant.svg",
                                      "/api/supervisor",
                                      "/api/identification",
                                      "/api/performance",
                                      "/api/adaptation",
                                      "/api/arena",
                                      "/api/stream",
                                      "/api/operator/supervisors",
                                      "/api/operator/costs.csv",
                                      "/api/operator/policy.json"};
const std::set<std::string> post_paths{"/api/operator/load", "/api/operator/adaptation"};

void send_error(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  res.set_content(json{{"error", message}}.dump(), "application/json");
}

void send_json(httplib::Response& res, const json& j) {
  res.set_content(j.dump(-1, ' ', false, json::error_handler_t::replace), "application/json");
}

json name_or_null(const automaton& g, std::optional<event_id> e) {
  return e ? json(g.events().name(*e)) : json(nullptr);
}

// How the view's threads yield to the robots (http_view_options::nice, ::scheduling): the nice
// value they take, absolute (the starting thread's plus the option's, at most 19; an
// increment would add up in a request thread that inherited its listener's), or none.
struct view_priority {
  std::optional<int> nice;
  view_scheduling scheduling = view_scheduling::normal;
};

view_priority priority_for(const http_view_options& o) {
  view_priority p;
  p.scheduling = o.scheduling;
  if (o.nice > 0) {
    errno = 0;
    const int now = getpriority(PRIO_PROCESS, static_cast<id_t>(gettid()));
    if (errno == 0) p.nice = std::min(19, now + o.nice);
  }
  return p;
}

// Once per thread: names the calling thread musel-view, puts it in the scheduling class and at
// the nice of `p`, so that the view's threads yield to the robots' I/O thread. Neither needs a
// privilege (both only lower the thread); a failure leaves the thread as it was.
void yield_to_robots(const view_priority& p) {
  thread_local bool done = false;
  if (done) return;
  done = true;
  // Named, so that top -H and perf show the view's threads apart from the robots'.
  pthread_setname_np(pthread_self(), "musel-view");
  // SCHED_BATCH: a fair share, but its wake-ups do not preempt the running thread. SCHED_IDLE:
  // a robot thread that wakes on its core preempts it at once, whatever its virtual time.
  if (p.scheduling != view_scheduling::normal) {
    sched_param param{};
    param.sched_priority = 0;
    pthread_setschedparam(
        pthread_self(), p.scheduling == view_scheduling::batch ? SCHED_BATCH : SCHED_IDLE, &param);
  }
  if (p.nice) setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), *p.nice);
}

std::string listen_text(const std::string& host, std::uint16_t port) {
  return host.find(':') != std::string::npos ? fmt::format("[{}]:{}", host, port)
                                             : fmt::format("{}:{}", host, port);
}

// The address resolves and is loopback, or there are tokens.
void check_address(const http_view_options& o) {
  const std::string where = listen_text(o.host, o.port);
  asio::io_context io;
  std::error_code ec;
  asio::ip::address address = asio::ip::make_address(o.host, ec);
  if (ec) {
    asio::ip::tcp::resolver resolver(io);
    auto results = resolver.resolve(
        o.host, std::to_string(o.port),
        asio::ip::tcp::resolver::passive | asio::ip::tcp::resolver::numeric_service, ec);
    if (ec || results.empty())
      throw std::runtime_error(fmt::format("--http {}: cannot resolve '{}': {}", where, o.host,
                                           ec ? ec.message() : "no address"));
    address = results.begin()->endpoint().address();
  }
  if (!o.auth && !address.is_loopback())
    throw std::runtime_error(fmt::format(
        "refusing to serve the live view on {} without --auth: anyone who can reach it would "
        "see the fleet; give --auth FILE (docs/deployment.md) or --http 127.0.0.1:PORT",
        where));
  if (o.open_operator && o.auth)
    throw std::runtime_error(
        "--http-operator opens the operator endpoints without a token; with --auth they need "
        "an operator token instead: leave out one of the two");
  if (o.tls.enabled()) {
    for (const auto& f : {o.tls.cert_file, o.tls.key_file})
      if (!std::ifstream(f)) throw std::runtime_error(fmt::format("cannot read {}", f.string()));
  }
}

// Seconds since 1970 of an ISO 8601 UTC time ("2026-12-17T08:48:27Z"); NaN if it is not one.
double utc_seconds(const std::string& iso) {
  std::tm tm{};
  if (!strptime(iso.c_str(), "%Y-%m-%dT%H:%M:%S", &tm)) return std::nan("");
  return static_cast<double>(timegm(&tm));
}

// Runs Graphviz's dot on `dot_text`; the SVG, or throws std::runtime_error.
std::string render_svg(const std::string& dot_text) {
  char in_name[] = "/tmp/musel-view-XXXXXX";
  const int fd = mkstemp(in_name);
  if (fd < 0) throw std::runtime_error("cannot create a temporary file for Graphviz");
  close(fd);
  const std::string in = in_name, out = in + ".svg";
  struct cleanup {
    std::string a, b;
    ~cleanup() {
      std::remove(a.c_str());
      std::remove(b.c_str());
    }
  } files{in, out};
  std::ofstream(in, std::ios::binary) << dot_text;
  std::string arg0 = "dot", arg1 = "-Tsvg", arg2 = in, arg3 = "-o" + out;
  char* argv[] = {arg0.data(), arg1.data(), arg2.data(), arg3.data(), nullptr};
  pid_t pid = 0;
  if (posix_spawnp(&pid, "dot", nullptr, nullptr, argv, environ) != 0)
    throw std::runtime_error(
        "Graphviz's dot is not installed (Debian: apt-get install graphviz), so the plant "
        "cannot be drawn");
  int status = 0;
  waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error("Graphviz's dot failed on the plant");
  std::ifstream svg(out, std::ios::binary);
  std::stringstream ss;
  ss << svg.rdbuf();
  // Graphviz writes the '-' of an id as "&#45;"; plain ids are what a page selects by.
  std::string text = ss.str();
  for (std::size_t at = 0; (at = text.find("<g id=\"", at)) != std::string::npos;) {
    at += 7;
    const std::size_t end = text.find('"', at);
    if (end == std::string::npos) break;
    std::string id = text.substr(at, end - at);
    for (std::size_t k; (k = id.find("&#45;")) != std::string::npos;) id.replace(k, 5, "-");
    text.replace(at, end - at, id);
  }
  return text;
}
}  // namespace

struct http_view::impl {
  impl(dcm& model, http_view_options options) : d(model), o(std::move(options)) {
    if (!d.live())
      throw std::invalid_argument(
          "http_view: the dcm keeps no live state (dcm_server_config::live)");
    started_wall = static_cast<double>(std::chrono::duration_cast<std::chrono::milliseconds>(
                                           std::chrono::system_clock::now().time_since_epoch())
                                           .count()) /
                       1000.0 -
                   d.live()->seconds();
    if (o.arena) {
      json a = json::parse(*o.arena, nullptr, false);
      if (!a.is_object()) throw std::invalid_argument("http_view: the arena is not a JSON object");
      arena = std::move(a);
    }
  }

  dcm& d;
  http_view_options o;
  std::optional<json> arena;  // the static geometry
  std::unique_ptr<httplib::Server> svr;
  std::thread listener;
  std::thread broadcaster;
  std::thread drawer;  // renders the plant's SVG once at start (see start())
  std::uint16_t port = 0;
  double started_wall = 0.0;  // the DCM's start, seconds since 1970

  // The stream: the latest update and its number, for every stream client.
  std::mutex sm;
  std::condition_variable scv;
  // Shared by the streams that write it (not copied); the broadcaster reuses a buffer that no
  // stream holds any more.
  std::shared_ptr<const std::string> latest;
  std::shared_ptr<std::string> spare;
  std::uint64_t seq = 0;
  bool stopping = false;
  std::atomic<std::size_t> streams{0};
  std::mutex stop_mutex;
  bool started = false;

  // Rendered once.
  std::once_flag plant_once;
  std::string plant_text;
  std::mutex svg_mutex;
  std::optional<std::string> svg;
  std::string svg_error;
  // The figures' JSON, shared by the pages that fetch it after one update: performance while
  // no mission ended, identification while nothing changed or for 250 ms.
  struct cached {
    std::mutex m;
    std::uint64_t key = ~std::uint64_t{0};
    clock_type::time_point made{};
    std::string text;
  };
  cached identification_cache, performance_cache;
  template <class F>
  std::string from_cache(cached& c, std::uint64_t key, clock_type::duration fresh, F&& make) {
    std::lock_guard lock(c.m);
    const auto now = clock_type::now();
    if (c.key != key && !(c.key != ~std::uint64_t{0} && now - c.made < fresh)) {
      c.text = make().dump(-1, ' ', false, json::error_handler_t::replace);
      c.key = key;
      c.made = now;
    }
    return c.text;
  }
  // Per generation: μ(initial) of the supervisor in force and its disabled pairs.
  std::mutex sup_mutex;
  std::uint64_t sup_generation = 0;
  json sup_json;

  void log(const std::string& line) const {
    if (o.log) o.log(line);
  }

  // --- authentication -------------------------------------------------------------------
  // The role of the request's token; sends 401 and returns none when it has no valid one.
  std::optional<dcm_role> authorise(const httplib::Request& req, httplib::Response& res) const {
    if (!o.auth) return o.open_operator ? dcm_role::operator_ : dcm_role::robot;
    const std::string header = req.get_header_value("Authorization");
    const std::string_view h(header);
    if (h.size() > 7 && (h.substr(0, 7) == "Bearer " || h.substr(0, 7) == "bearer ")) {
      if (auto who = o.auth->check(h.substr(7))) return who->role;
      res.set_header("WWW-Authenticate", "Bearer error=\"invalid_token\"");
      send_error(res, 401, "unknown token");
      return std::nullopt;
    }
    res.set_header("WWW-Authenticate", "Bearer");
    send_error(res, 401,
               header.empty() ? "this DCM needs a token: send Authorization: Bearer <token>"
                              : "the Authorization header is not 'Bearer <token>'");
    return std::nullopt;
  }

  bool operator_only(dcm_role role, httplib::Response& res) const {
    if (role == dcm_role::operator_) return true;
    send_error(res, 403,
               o.auth ? "this token's role is robot: the operator endpoints need an operator "
                        "token"
                      : "the operator endpoints are closed: this DCM runs without --auth (start "
                        "it with --auth FILE and use an operator token, or on loopback with "
                        "--http-operator)");
    return false;
  }

  // --- the JSON ---------------------------------------------------------------------------
  json fleet_json(const live_fleet& f) const {
    const automaton& g = d.plant();
    json sessions = json::array();
    for (const live_session& s : f.sessions) {
      json enabled = json::array(), disabled = json::array(), last = json::array();
      for (event_id e : s.enabled) enabled.push_back(g.events().name(e));
      for (event_id e : s.disabled) disabled.push_back(g.events().name(e));
      for (const live_event& e : s.last_events)
        last.push_back({{"event", g.events().name(e.event)}, {"time", e.time}});
      json outcomes = json::object();
      for (const auto& [e, n] : s.outcomes) outcomes[g.events().name(e)] = n;
      sessions.push_back(
          {{"id", s.id},
           {"robot", s.robot},
           {"state", g.state_name(s.state)},
           {"state_index", s.state},
           {"supervisor_state", s.supervisor_state ? json(*s.supervisor_state) : json(nullptr)},
           {"enabled", std::move(enabled)},
           {"disabled", std::move(disabled)},
           {"decision", name_or_null(g, s.decision)},
           {"last_events", std::move(last)},
           {"missions", s.missions},
           {"outcomes", std::move(outcomes)},
           {"generation", s.generation}});
    }
    return json{{"time", f.time}, {"sessions", std::move(sessions)}};
  }

  // The arena's geometry with the robots that reported a pose, by session.
  json arena_json(const live_fleet& f) const {
    json j = *arena;
    json robots = json::array();
    for (const live_session& s : f.sessions)
      if (s.pose)
        robots.push_back({{"session", s.id},
                          {"name", s.robot},
                          {"x", s.pose->x},
                          {"y", s.pose->y},
                          {"angle", s.pose->angle},
                          {"state", d.plant().state_name(s.state)}});
    j["time"] = f.time;
    j["robots"] = std::move(robots);
    return j;
  }

  const std::string& plant_json() {
    std::call_once(plant_once, [&] {
      const automaton& g = d.plant();
      json states = json::array(), events = json::array(), transitions = json::array();
      for (state_id q = 0; q < g.num_states(); ++q) states.push_back(g.state_name(q));
      for (event_id e = 0; e < g.events().size(); ++e)
        events.push_back(
            {{"name", g.events().name(e)}, {"controllable", g.events().controllable(e)}});
      for (state_id q = 0; q < g.num_states(); ++q)
        for (const transition& t : g.out(q))
          transitions.push_back(
              {g.state_name(q), g.events().name(t.event), g.state_name(t.target)});
      plant_text = json{{"name", d.model_name()},
                        {"initial", g.state_name(g.initial())},
                        {"states", std::move(states)},
                        {"events", std::move(events)},
                        {"transitions", std::move(transitions)}}
                       .dump(-1, ' ', false, json::error_handler_t::replace);
    });
    return plant_text;
  }

  // The SVG, or the reason there is none (returns false).
  bool plant_svg(std::string& out) {
    std::lock_guard lock(svg_mutex);
    if (!svg && svg_error.empty()) {
      const automaton& g = d.plant();
      if (g.num_states() > max_drawn_states) {
        svg_error = fmt::format("the plant has {} states, more than the {} the view draws",
                                g.num_states(), max_drawn_states);
      } else {
        try {
          dot_options opt;
          opt.element_ids = true;
          opt.show_costs = false;
          svg = render_svg(to_dot(g, opt));
        } catch (const std::exception& e) {
          svg_error = e.what();
        }
      }
    }
    if (!svg) {
      out = svg_error;
      return false;
    }
    out = *svg;
    return true;
  }

  // The supervisor in force: its name, generation, μ(initial) and disabled (state, event)
  // pairs, worked out once per generation.
  json supervisor_json() {
    const dcm_supervisor_info info = d.supervisor_in_force();
    std::lock_guard lock(sup_mutex);
    if (sup_generation == info.generation) return sup_json;
    const automaton& g = d.plant();
    json disabled = json::array();
    std::optional<double> mu;
    try {
      closed_loop cl;
      const bool costs = g.has_costs();
      automaton free;
      const automaton* plant = &g;
      if (!costs) {
        free = g;
        free.set_costs(std::vector<double>(g.num_transitions(), 0.0));
        plant = &free;
      }
      if (!info.sup)
        cl = apply(*plant, permissive(g), d.conv());
      else if (const auto* f = std::get_if<state_feedback>(&*info.sup))
        cl = apply(*plant, *f, d.conv());
      else
        cl = apply(*plant, std::get<automaton>(*info.sup), d.conv());
      std::set<std::pair<state_id, event_id>> pairs;
      for (const disabled_transition& t : cl.disabled) {
        const transition& pt = g.transitions()[t.plant_transition];
        const state_id q = cl.on_plant_states ? t.state : cl.plant_state[t.state];
        pairs.emplace(q, pt.event);
      }
      for (const auto& [q, e] : pairs) disabled.push_back({g.state_name(q), g.events().name(e)});
      if (costs) {
        const measure_result m = measure(cl.loop);
        if (m.report.status == solve_status::converged) mu = m.mu[cl.loop.initial()];
      }
    } catch (const std::exception&) {
      // The supervisor was checked when it was loaded; a solver failure leaves μ null.
    }
    sup_json = json{{"generation", info.generation},
                    {"name", info.name.empty() ? json(nullptr) : json(info.name)},
                    {"kind", !info.sup                                           ? "open"
                             : std::holds_alternative<state_feedback>(*info.sup) ? "feedback"
                                                                                 : "automaton"},
                    {"mu_initial", mu ? json(*mu) : json(nullptr)},
                    {"disabled", std::move(disabled)}};
    sup_generation = info.generation;
    return sup_json;
  }

  double confidence_delta() const {
    if (d.adaptive()) return d.adaptation().options.drift.delta;
    return 0.05;
  }

  json identification_json() const {
    const automaton& g = d.plant();
    const live_identification id = d.live()->identification();
    const double delta = confidence_delta();
    json states = json::array();
    for (state_id q = 0; q < g.num_states(); ++q) {
      if (id.departures[q] == 0) continue;
      states.push_back({{"state", g.state_name(q)},
                        {"state_index", q},
                        {"visits", id.departures[q]},
                        {"accuracy", hoeffding_epsilon(id.departures[q], delta)}});
    }
    json series = json::array();
    for (const live_identification::series& s : id.tracked) {
      state_id q = 0;
      while (g.offsets()[q + 1] <= s.transition) ++q;
      json points = json::array();
      for (const auto& [n, v] : s.points) points.push_back({n, v});
      series.push_back({{"state", g.state_name(q)},
                        {"event", g.events().name(g.transitions()[s.transition].event)},
                        {"cost", g.has_costs() ? json(g.costs()[s.transition]) : json(nullptr)},
                        {"points", std::move(points)}});
    }
    json unmodelled = json::array();
    for (const auto& u : id.unmodelled)
      unmodelled.push_back(
          {{"state", g.state_name(u.state)}, {"event", u.event}, {"count", u.count}});
    return json{{"missions", id.missions},
                {"delta", delta},
                {"states", std::move(states)},
                {"series", std::move(series)},
                {"unmodelled", std::move(unmodelled)}};
  }

  json performance_json() {
    const live_performance p = d.live()->performance();
    json gens = json::array();
    for (const auto& s : p.generations) {
      json points = json::array();
      for (const auto& [n, v] : s.points) points.push_back({n, v});
      gens.push_back({{"generation", s.generation},
                      {"name", s.name.empty() ? json(nullptr) : json(s.name)},
                      {"missions", s.missions},
                      {"points", std::move(points)}});
    }
    return json{{"mu_initial", supervisor_json()["mu_initial"]},
                {"missions", p.missions},
                {"generations", std::move(gens)}};
  }

  json adaptation_json() const {
    if (!d.adaptive())
      return json{{"enabled", false},
                  {"paused", false},
                  {"states", json::array()},
                  {"redesigns", json::array()}};
    const automaton& g = d.plant();
    const adaptation_status s = d.adaptation();
    json states = json::array();
    for (state_id q = 0; q < s.last_test.size(); ++q) {
      const state_drift& t = s.last_test[q];
      if (!t.tested) continue;
      states.push_back({{"state", g.state_name(q)},
                        {"state_index", q},
                        {"test", s.learned[q] ? "drift" : "design"},
                        {"statistic", t.statistic},
                        {"threshold", t.threshold},
                        {"drifted", t.drifted}});
    }
    json redesigns = json::array();
    for (const redesign_record& r : s.redesigns) {
      std::string reason;
      if (!r.ok) {
        reason = "failed: " + r.error;
      } else if (r.moved.empty()) {
        reason = "requested";
      } else {
        for (const moved_state& m : r.moved) {
          if (!reason.empty()) reason += "; ";
          reason += fmt::format("'{}' moved: {:.4g} > {:.4g} ({} test, {} visits)",
                                g.state_name(m.state), m.statistic, m.threshold,
                                m.against_reference ? "drift" : "design", m.visits);
        }
      }
      const double wall = utc_seconds(r.time);
      redesigns.push_back({{"mission", r.mission},
                           {"time", std::isnan(wall) ? json(nullptr) : json(wall - started_wall)},
                           {"utc", r.time},
                           {"generation", r.ok ? json(r.generation) : json(nullptr)},
                           {"ok", r.ok},
                           {"reason", reason},
                           {"mu_initial_before", r.mu_initial_before},
                           {"mu_initial_after", r.mu_initial_after}});
    }
    return json{{"enabled", true},
                {"paused", s.held || !s.paused.empty()},
                {"held", s.held},
                {"paused_reason", s.paused.empty() ? json(nullptr) : json(s.paused)},
                {"missions", s.missions},
                {"generation", d.generation()},
                {"states", std::move(states)},
                {"redesigns", std::move(redesigns)}};
  }

  // --- the stream -------------------------------------------------------------------------
  // The update numbered `n` (an SSE event), appended to `out`.
  void update_text(std::uint64_t n, const std::vector<std::string>& changed,
                   std::string& out) const {
    const json j{{"seq", n},
                 {"time", d.live()->seconds()},
                 {"changed", changed},
                 {"fleet", fleet_json(d.live()->fleet())}};
    out += "event: update\ndata: ";
    out += j.dump(-1, ' ', false, json::error_handler_t::replace);
    out += "\n\n";
  }

  void broadcast() {
    // What each name stands for, and when it was last announced: the fleet and the supervisor
    // at every change (at most every period), the figures at most once a second (in a busy
    // fleet missions end all the time, and every page would fetch them again).
    struct topic {
      std::uint64_t seen = 0;
      clock_type::time_point last{};
    };
    topic fleet, supervisor, identification, performance, adaptation, arena_topic;
    const auto every = std::chrono::seconds(1);
    std::unique_lock lock(sm);
    while (!stopping) {
      scv.wait_for(lock, o.stream_period, [&] { return stopping; });
      if (stopping) break;
      if (streams.load() == 0) continue;
      const std::uint64_t f = d.live()->fleet_changes(), m = d.live()->missions(),
                          gen = d.generation();
      const auto now = clock_type::now();
      std::vector<std::string> changed;
      auto announce = [&](topic& t, std::uint64_t value, const char* name,
                          clock_type::duration throttle) {
        if (value == t.seen || now - t.last < throttle) return;
        t.seen = value;
        t.last = now;
        changed.push_back(name);
      };
      announce(fleet, f, "fleet", {});
      announce(identification, f, "identification", every);
      announce(performance, m, "performance", every);
      announce(supervisor, gen, "supervisor", {});
      if (d.adaptive()) announce(adaptation, m * 1'000'003 + gen, "adaptation", every);
      // The robots' poses arrive with their events: the arena changes with the fleet.
      if (arena) announce(arena_topic, f, "arena", {});
      if (changed.empty()) continue;
      lock.unlock();
      // Into the buffer of an update no stream holds any more (its capacity kept), else a new
      // one; seq changes on this thread only.
      std::shared_ptr<std::string> text =
          spare ? std::move(spare) : std::make_shared<std::string>();
      text->clear();
      update_text(seq + 1, changed, *text);
      lock.lock();
      std::shared_ptr<const std::string> old = std::exchange(latest, std::move(text));
      ++seq;
      // The streams copy `latest` under this lock: the old one, no longer latest, can only
      // lose holders; the broadcaster's is the last one left when no stream still writes it.
      if (old && old.use_count() == 1) spare = std::const_pointer_cast<std::string>(old);
      scv.notify_all();
    }
  }

  void stream(const httplib::Request&, httplib::Response& res) {
    if (streams.fetch_add(1) >= o.max_streams) {
      streams.fetch_sub(1);
      send_error(
          res, 503,
          fmt::format("{} streams are open, this view's limit: close a page", o.max_streams));
      return;
    }
    struct client {
      std::uint64_t seq = 0;
      bool first = true;
    };
    auto c = std::make_shared<client>();
    res.set_header("Cache-Control", "no-cache");
    res.set_header("X-Accel-Buffering", "no");
    res.set_chunked_content_provider(
        "text/event-stream",
        [this, c](std::size_t, httplib::DataSink& sink) {
          static const std::string heartbeat = ": heartbeat\n\n";
          std::shared_ptr<const std::string> text;
          {
            std::unique_lock lock(sm);
            if (stopping) return false;
            if (c->first) {
              c->first = false;
              c->seq = seq;
              lock.unlock();
              std::vector<std::string> all{"fleet",          "plant",       "supervisor",
                                           "identification", "performance", "adaptation"};
              if (arena) all.push_back("arena");
              auto first = std::make_shared<std::string>();
              update_text(c->seq, all, *first);
              text = std::move(first);
            } else {
              const bool news =
                  scv.wait_for(lock, o.heartbeat, [&] { return stopping || seq != c->seq; });
              if (stopping) return false;
              if (news) {
                c->seq = seq;
                text = latest;
              }
            }
          }
          const std::string& t = text ? *text : heartbeat;
          return sink.write(t.data(), t.size());
        },
        [this](bool) { streams.fetch_sub(1); });
  }

  // --- the operator -----------------------------------------------------------------------
  static std::optional<json> body_object(const httplib::Request& req, httplib::Response& res) {
    json j;
    try {
      j = json::parse(req.body);
    } catch (const json::parse_error& e) {
      send_error(res, 400, std::string("the body is not JSON: ") + e.what());
      return std::nullopt;
    }
    if (!j.is_object()) {
      send_error(res, 400, "the body must be a JSON object");
      return std::nullopt;
    }
    return j;
  }

  void supervisors(httplib::Response& res) const {
    json list = json::array();
    if (!o.load.folder.empty()) {
      std::vector<std::pair<std::string, std::uintmax_t>> files;
      std::error_code ec;
      for (const auto& entry : std::filesystem::directory_iterator(o.load.folder, ec)) {
        std::error_code e2;
        if (!entry.is_regular_file(e2)) continue;
        const std::string name = entry.path().filename().string();
        if (name.empty() || name.front() == '.') continue;
        files.emplace_back(name, entry.file_size(e2));
      }
      std::sort(files.begin(), files.end());
      for (const auto& [name, size] : files) list.push_back({{"name", name}, {"bytes", size}});
    }
    send_json(res,
              json{{"folder", o.load.folder.empty() ? json(nullptr) : json(o.load.folder.string())},
                   {"supervisors", std::move(list)}});
  }

  void load(const httplib::Request& req, httplib::Response& res) {
    auto body = body_object(req, res);
    if (!body) return;
    const auto it = body->find("name");
    if (it == body->end())
      return send_error(res, 400, "missing \"name\": the supervisor's file name");
    if (!it->is_string()) return send_error(res, 400, "\"name\" must be a string");
    if (d.adaptive())
      return send_error(res, 409,
                        "this DCM adapts (--adapt) and designs its own supervisors: it loads none");
    if (o.load.folder.empty())
      return send_error(res, 409,
                        "this DCM has no supervisors folder (musel serve --supervisors DIR)");
    const std::string name = it->get<std::string>();
    const dcm_load_result r = load_named_supervisor(d, o.load, name);
    log(fmt::format("live view: {}", r.log));
    if (!r.ok) {
      const bool bad_name = r.message.rfind("a supervisor is named", 0) == 0;
      return send_error(res, r.missing ? 404 : bad_name ? 400 : 409, r.message);
    }
    send_json(res, json{{"supervisor", d.supervisor_name()},
                        {"generation", r.generation},
                        {"applies", "at each session's next reset"}});
  }

  void adaptation(const httplib::Request& req, httplib::Response& res) {
    auto body = body_object(req, res);
    if (!body) return;
    const auto it = body->find("paused");
    if (it == body->end()) return send_error(res, 400, "missing \"paused\": true or false");
    if (!it->is_boolean()) return send_error(res, 400, "\"paused\" must be true or false");
    if (!d.adaptive())
      return send_error(res, 409, "this DCM does not adapt (start it with --adapt)");
    d.hold_adaptation(it->get<bool>());
    log(fmt::format("live view: redesigns {}", it->get<bool>() ? "held" : "resumed"));
    send_json(res, json{{"paused", it->get<bool>()}});
  }

  void costs(httplib::Response& res) const {
    const automaton& g = d.plant();
    if (!g.has_costs()) return send_error(res, 409, "this DCM's plant has no costs");
    if (d.adaptive()) {
      automaton now = g;
      now.set_costs(d.adaptation().costs_in_force);
      res.set_content(to_costs_csv(now), "text/csv");
    } else {
      res.set_content(to_costs_csv(g), "text/csv");
    }
    res.set_header("Content-Disposition", "attachment; filename=\"costs.csv\"");
  }

  void policy(httplib::Response& res) const {
    const dcm_supervisor_info info = d.supervisor_in_force();
    const automaton& g = d.plant();
    if (info.sup && !std::holds_alternative<state_feedback>(*info.sup))
      return send_error(res, 409,
                        "the supervisor in force is an automaton, not state feedback: it has no "
                        "policy JSON");
    res.set_content(
        state_feedback_json(g, info.sup ? std::get<state_feedback>(*info.sup) : permissive(g)),
        "application/json");
    res.set_header("Content-Disposition", "attachment; filename=\"policy.json\"");
  }

  // --- routes -----------------------------------------------------------------------------
  using handler = std::function<void(const httplib::Request&, httplib::Response&, dcm_role)>;

  // An API route: the token first, then the role.
  httplib::Server::Handler api(handler h, bool operator_role = false) {
    return [this, h = std::move(h), operator_role](const httplib::Request& req,
                                                   httplib::Response& res) {
      const auto role = authorise(req, res);
      if (!role) return;
      if (operator_role && !operator_only(*role, res)) return;
      h(req, res, *role);
    };
  }

  void routes() {
    httplib::Server& s = *svr;
    for (const http_asset& a : o.assets) {
      const std::string path(a.path);
      s.Get(path == "/" ? std::string("/") : path,
            [a](const httplib::Request&, httplib::Response& res) {
              res.set_content(std::string(a.bytes), std::string(a.content_type).c_str());
              res.set_header("Cache-Control", "no-cache");
            });
    }
    s.Get("/api/fleet", api([this](auto&, auto& res, dcm_role) {
            send_json(res, fleet_json(d.live()->fleet()));
          }));
    s.Get("/api/plant", api([this](auto&, auto& res, dcm_role) {
            res.set_content(plant_json(), "application/json");
          }));
    s.Get("/api/plant.svg", api([this](auto&, auto& res, dcm_role) {
            std::string text;
            if (plant_svg(text))
              res.set_content(text, "image/svg+xml");
            else
              send_error(res, 409, text);
          }));
    s.Get("/api/supervisor",
          api([this](auto&, auto& res, dcm_role) { send_json(res, supervisor_json()); }));
    s.Get("/api/identification", api([this](auto&, auto& res, dcm_role) {
            res.set_content(
                from_cache(identification_cache, d.live()->fleet_changes(),
                           std::chrono::milliseconds(250), [&] { return identification_json(); }),
                "application/json");
          }));
    s.Get("/api/performance", api([this](auto&, auto& res, dcm_role) {
            res.set_content(
                from_cache(performance_cache, d.live()->missions() * 1'000'003 + d.generation(), {},
                           [&] { return performance_json(); }),
                "application/json");
          }));
    s.Get("/api/adaptation",
          api([this](auto&, auto& res, dcm_role) { send_json(res, adaptation_json()); }));
    s.Get("/api/arena", api([this](auto&, auto& res, dcm_role) {
            if (!arena)
              return send_error(res, 404,
                                "no arena: this DCM serves no physical experiment (musel paper "
                                "--engine enki --live)");
            send_json(res, arena_json(d.live()->fleet()));
          }));
    s.Get("/api/stream", api([this](auto& req, auto& res, dcm_role) { stream(req, res); }));
    s.Get("/api/operator/supervisors",
          api([this](auto&, auto& res, dcm_role) { supervisors(res); }, true));
    s.Post("/api/operator/load",
           api([this](auto& req, auto& res, dcm_role) { load(req, res); }, true));
    s.Post("/api/operator/adaptation",
           api([this](auto& req, auto& res, dcm_role) { adaptation(req, res); }, true));
    s.Get("/api/operator/costs.csv", api([this](auto&, auto& res, dcm_role) { costs(res); }, true));
    s.Get("/api/operator/policy.json",
          api([this](auto&, auto& res, dcm_role) { policy(res); }, true));
    // Everything else: 405 for a known path with another method, 404 otherwise.
    auto other = [this](const httplib::Request& req, httplib::Response& res) {
      const bool get = get_paths.count(req.path) ||
                       std::any_of(o.assets.begin(), o.assets.end(),
                                   [&](const http_asset& a) { return a.path == req.path; });
      const bool post = post_paths.count(req.path) != 0;
      if (get || post) {
        res.set_header("Allow", get ? "GET" : "POST");
        return send_error(
            res, 405,
            fmt::format("{} takes {} only, not {}", req.path, get ? "GET" : "POST", req.method));
      }
      send_error(res, 404, fmt::format("no such path: {}", req.path));
    };
    s.Get(".*", other);
    s.Post(".*", other);
    s.Put(".*", other);
    s.Patch(".*", other);
    s.Delete(".*", other);
    s.Options(".*", other);
    s.set_error_handler([](const httplib::Request&, httplib::Response& res) {
      if (!res.body.empty()) return;
      const std::string why = res.status == 413   ? "the request body is too large"
                              : res.status == 400 ? "malformed request"
                              : res.status == 414 ? "the request's path is too long"
                                                  : fmt::format("HTTP status {}", res.status);
      send_error(res, res.status, why);
    });
    s.set_exception_handler(
        [this](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
          std::string what = "unknown error";
          try {
            std::rethrow_exception(ep);
          } catch (const std::exception& e) {
            what = e.what();
          } catch (...) {
          }
          log(fmt::format("live view: {} {} failed: {}", req.method, req.path, what));
          send_error(res, 500, what);
        });
  }
};

http_view::http_view(dcm& d, http_view_options options)
    : impl_(std::make_unique<impl>(d, std::move(options))) {}

http_view::~http_view() {
  stop();
}

void http_view::check(const http_view_options& options) {
  check_address(options);
}

void http_view::start() {
  impl& s = *impl_;
  std::lock_guard lock(s.stop_mutex);
  if (s.started) throw std::logic_error("http_view::start called twice");
  check_address(s.o);
  if (s.o.tls.enabled()) {
    auto ssl =
        std::make_unique<httplib::SSLServer>(s.o.tls.cert_file.c_str(), s.o.tls.key_file.c_str());
    if (!ssl->is_valid())
      throw std::runtime_error(fmt::format("--http: cannot use the certificate {} and key {}",
                                           s.o.tls.cert_file.string(), s.o.tls.key_file.string()));
    s.svr = std::move(ssl);
  } else {
    s.svr = std::make_unique<httplib::Server>();
  }
  // One thread per connection: the streams hold theirs, the rest serve requests.
  const std::size_t threads = s.o.max_streams + 8;
  s.svr->new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  s.svr->set_payload_max_length(s.o.max_body);
  s.svr->set_keep_alive_timeout(2);
  s.svr->set_keep_alive_max_count(1000);  // a page's requests share its connections
  s.svr->set_read_timeout(10);
  s.svr->set_write_timeout(5);
  s.routes();
  // Every request thread lowers its priority at its first request (the pool's threads also
  // inherit it from the listener, which makes them).
  const view_priority priority = priority_for(s.o);
  s.svr->set_pre_routing_handler([priority](const httplib::Request&, httplib::Response&) {
    yield_to_robots(priority);
    return httplib::Server::HandlerResponse::Unhandled;
  });
  const std::string where = listen_text(s.o.host, s.o.port);
  if (s.o.port == 0) {
    const int p = s.svr->bind_to_any_port(s.o.host);
    if (p < 0) throw std::runtime_error(fmt::format("--http: cannot listen on {}", where));
    s.port = static_cast<std::uint16_t>(p);
  } else {
    if (!s.svr->bind_to_port(s.o.host, s.o.port))
      throw std::runtime_error(
          fmt::format("--http: cannot listen on {}: {}", where, std::strerror(errno)));
    s.port = s.o.port;
  }
  s.listener = std::thread([&s, priority] {
    yield_to_robots(priority);
    s.svr->listen_after_bind();
  });
  s.broadcaster = std::thread([&s, priority] {
    yield_to_robots(priority);
    s.broadcast();
  });
  // Graphviz draws the plant now, at the caller's priority: at a page's first request it would
  // keep that page waiting, and with http_view_options::nice it would run (dot with it) at the
  // view's lower priority on a machine the robots keep busy.
  s.drawer = std::thread([&s] {
    std::string text;
    s.plant_svg(text);
  });
  s.started = true;
}

void http_view::stop() {
  impl& s = *impl_;
  std::lock_guard lock(s.stop_mutex);
  if (!s.started) return;
  {
    std::lock_guard l(s.sm);
    s.stopping = true;
  }
  s.scv.notify_all();
  s.svr->stop();
  if (s.listener.joinable()) s.listener.join();
  if (s.broadcaster.joinable()) s.broadcaster.join();
  if (s.drawer.joinable()) s.drawer.join();
  s.started = false;
}

std::uint16_t http_view::port() const noexcept {
  return impl_->port;
}

const std::string& http_view::host() const noexcept {
  return impl_->o.host;
}

std::size_t http_view::streams() const noexcept {
  return impl_->streams.load();
}

}  // namespace musel
