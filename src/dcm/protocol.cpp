// The JSON-lines protocol of the DCM (docs/protocol.md): requests parsed strictly, every error
// answered with a code and the unchanged state, nothing thrown for bad input.
#include "musel/dcm/protocol.hpp"

#include <fmt/format.h>

#include <nlohmann/json.hpp>
#include <vector>

#include "musel/error.hpp"

namespace musel {

namespace {

using json = nlohmann::json;
using ojson = nlohmann::ordered_json;

// Messages quote what the client sent, cut to 40 bytes by quote_for_message, which may split a
// UTF-8 sequence: dump with replacement characters rather than throw.
std::string dump(const ojson& j) {
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

ojson nullable(const std::string& s) {
  return s.empty() ? ojson(nullptr) : ojson(s);
}

const std::vector<std::string> request_types{"reset", "event", "decide", "stats", "load", "bye"};

struct request_error {
  dcm_error code;
  std::string message;
};

// The state fields every state and error reply carries.
void add_state(ojson& j, const dcm_session& s) {
  const automaton& g = s.server().plant();
  j["state"] = s.plant_state();
  j["state_name"] = g.state_name(s.plant_state());
  if (auto q = s.supervisor_state())
    j["supervisor_state"] = *q;
  else
    j["supervisor_state"] = nullptr;
  ojson enabled = ojson::array();
  for (event_id e : s.enabled()) enabled.push_back(g.events().name(e));
  j["enabled"] = std::move(enabled);
}

// A state reply, or an error reply with the unchanged state.
void state_reply(ojson& reply, const dcm_session& s, const dcm_outcome& o) {
  const event_table& events = s.server().plant().events();
  reply["type"] = o.error == dcm_error::none ? "state" : "error";
  reply["ok"] = o.error == dcm_error::none;
  if (o.error != dcm_error::none) {
    reply["code"] = to_string(o.error);
    reply["message"] = o.message;
  }
  reply["event"] = o.event ? ojson(events.name(*o.event)) : ojson(nullptr);
  add_state(reply, s);
  reply["decision"] = o.decision ? ojson(events.name(*o.decision)) : ojson(nullptr);
}

void add_counts(ojson& j, const dcm_counts& c) {
  ojson decided = ojson::object();
  for (const auto& [name, n] : c.decided) decided[name] = n;
  j["events"] = c.events;
  j["decisions"] = c.decisions;
  j["errors"] = c.errors;
  j["resets"] = c.resets;
  j["decided"] = std::move(decided);
}

// The "offered" member: absent, or an array of strings (views into the request).
std::vector<std::string_view> offered_of(const json& request) {
  std::vector<std::string_view> out;
  auto it = request.find("offered");
  if (it == request.end() || it->is_null()) return out;
  if (!it->is_array())
    throw request_error{dcm_error::bad_field, "'offered' must be an array of event names"};
  out.reserve(it->size());
  for (const auto& x : *it) {
    if (!x.is_string())
      throw request_error{dcm_error::bad_field, "'offered' must be an array of event names"};
    out.push_back(x.get_ref<const std::string&>());
  }
  return out;
}

const std::string& string_field(const json& request, const char* name) {
  auto it = request.find(name);
  if (it == request.end())
    throw request_error{dcm_error::missing_field, fmt::format("missing '{}'", name)};
  if (!it->is_string())
    throw request_error{dcm_error::bad_field, fmt::format("'{}' must be a string", name)};
  return it->get_ref<const std::string&>();
}

std::string without_prefix(std::string what) {
  // nlohmann's messages start with "[json.exception.parse_error.101] ".
  if (auto p = what.find("] "); what.starts_with("[json.exception") && p != std::string::npos)
    what.erase(0, p + 2);
  return what;
}

}  // namespace

dcm_connection::dcm_connection(dcm& d, bool allow_load, std::size_t max_line)
    : dcm_(d), session_(d), allow_load_(allow_load), max_line_(max_line) {}

std::string dcm_connection::greeting() const {
  ojson j;
  j["type"] = "hello";
  j["protocol"] = dcm_protocol_version;
  j["model"] = dcm_.model_name();
  j["supervisor"] = nullable(session_.supervisor_name());
  j["generation"] = session_.generation();
  j["decide"] = to_string(dcm_.decide());
  j["convention"] = to_string(dcm_.conv());
  j["session"] = session_.id();
  j["max_line"] = max_line_;
  j["controllable"] = dcm_.controllable_names();
  j["events"] = dcm_.event_names();
  add_state(j, session_);
  return dump(j);
}

std::string dcm_connection::line_too_long(std::size_t limit) {
  ojson reply;
  const dcm_outcome& o = session_.refuse(
      dcm_error::line_too_long,
      fmt::format("line longer than {} bytes; the rest of it was discarded", limit));
  state_reply(reply, session_, o);
  return dump(reply);
}

std::string dcm_connection::handle(std::string_view line) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  ojson reply;
  ojson id;
  bool has_id = false;
  auto state_reply = [&](const dcm_outcome& o) { musel::state_reply(reply, session_, o); };
  try {
    if (line.find_first_not_of(" \t") == std::string_view::npos)
      throw request_error{dcm_error::parse_error, "empty line: expected one JSON object"};
    json request;
    try {
      request = json::parse(line);
    } catch (const json::parse_error& e) {
      throw request_error{dcm_error::parse_error, "not JSON: " + without_prefix(e.what())};
    }
    if (!request.is_object())
      throw request_error{dcm_error::not_an_object,
                          fmt::format("expected a JSON object, got {}", request.type_name())};
    if (auto it = request.find("id"); it != request.end()) {
      // Scalars only: an id is echoed, and a deeply nested one would cost a deep recursion.
      if (!(it->is_string() || it->is_number() || it->is_null()))
        throw request_error{dcm_error::bad_field, "'id' must be a string or a number"};
      id = *it;
      has_id = true;
    }
    const std::string& type = string_field(request, "type");
    if (type == "reset") {
      auto it = request.find("seed");
      if (it == request.end()) throw request_error{dcm_error::missing_field, "missing 'seed'"};
      if (!it->is_number_unsigned())
        throw request_error{dcm_error::bad_field,
                            "'seed' must be an integer in [0, 18446744073709551615]"};
      state_reply(session_.reset(it->get<std::uint64_t>()));
    } else if (type == "event") {
      const std::string& event = string_field(request, "event");
      const std::vector<std::string_view> offered = offered_of(request);
      state_reply(session_.report(event, offered));
    } else if (type == "decide") {
      const std::vector<std::string_view> offered = offered_of(request);
      state_reply(session_.decide(offered));
    } else if (type == "stats") {
      const dcm_session_stats s = session_.stats();
      const dcm_stats d = dcm_.stats();
      reply["type"] = "stats";
      reply["ok"] = true;
      ojson session;
      session["session"] = s.session;
      session["supervisor"] = nullable(s.supervisor);
      session["generation"] = s.generation;
      session["newer_supervisor_pending"] = s.newer_supervisor_pending;
      add_counts(session, s.counts);
      ojson server;
      server["sessions_open"] = d.sessions_open;
      server["sessions_total"] = d.sessions_total;
      server["uptime_seconds"] = d.uptime_seconds;
      server["supervisor"] = nullable(d.supervisor);
      server["generation"] = d.generation;
      add_counts(server, d.counts);
      reply["session"] = std::move(session);
      reply["server"] = std::move(server);
    } else if (type == "load") {
      const std::string& path = string_field(request, "supervisor");
      if (!allow_load_)
        throw request_error{dcm_error::load_failed,
                            "this server does not load supervisors (started with --no-load)"};
      std::uint64_t generation = 0;
      try {
        generation = dcm_.load_supervisor(path);
      } catch (const parse_error& e) {
        throw request_error{dcm_error::load_failed, e.what()};
      } catch (const model_error& e) {
        throw request_error{dcm_error::load_failed, fmt::format("{}: {}", path, e.what())};
      } catch (const std::exception& e) {
        throw request_error{dcm_error::load_failed, fmt::format("{}: {}", path, e.what())};
      }
      reply["type"] = "loaded";
      reply["ok"] = true;
      reply["supervisor"] = nullable(dcm_.supervisor_name());
      reply["generation"] = generation;
      reply["applies"] = "at each session's next reset";
    } else if (type == "bye") {
      reply["type"] = "bye";
      reply["ok"] = true;
      closing_ = true;
    } else {
      throw request_error{dcm_error::unknown_type,
                          fmt::format("unknown request type {}{}", quote_for_message(type),
                                      did_you_mean(type, request_types))};
    }
  } catch (const request_error& e) {
    reply = ojson();
    state_reply(session_.refuse(e.code, e.message));
  } catch (const std::exception& e) {
    // Out of memory or a bug: answer and keep the connection rather than drop the robot.
    reply = ojson();
    state_reply(session_.refuse(dcm_error::bad_field, e.what()));
  }
  if (has_id) reply["id"] = id;
  return dump(reply);
}

}  // namespace musel
