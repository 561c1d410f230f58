// The JSON-lines protocol of the DCM (docs/protocol.md): requests parsed strictly, every error
// answered with a code and the unchanged state, nothing thrown for bad input.
#include "musel/dcm/protocol.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <vector>

#include "musel/error.hpp"
#include "musel/io/supervisor_file.hpp"
#include "util/text.hpp"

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

const std::string not_a_hello =
    "this server needs a token: send {\"type\":\"hello\",\"token\":...} first";

const std::vector<std::string> request_types{"hello", "reset", "event",      "decide", "ping",
                                             "stats", "load",  "adaptation", "bye"};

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

// The "pose" member: absent (or null), or {"x", "y", "angle"}, finite numbers.
std::optional<dcm_pose> pose_of(const json& request) {
  auto it = request.find("pose");
  if (it == request.end() || it->is_null()) return std::nullopt;
  if (!it->is_object())
    throw request_error{dcm_error::bad_field,
                        "'pose' must be an object {\"x\": number, \"y\": number, \"angle\": "
                        "number} (the robot's position and heading)"};
  dcm_pose p;
  for (auto [name, field] : {std::pair{"x", &p.x}, {"y", &p.y}, {"angle", &p.angle}}) {
    auto f = it->find(name);
    if (f == it->end())
      throw request_error{dcm_error::missing_field, fmt::format("missing 'pose.{}'", name)};
    if (!f->is_number() || !std::isfinite(f->get<double>()))
      throw request_error{
          dcm_error::bad_field,
          fmt::format("'pose.{}' must be a finite number, not {}", name,
                      f->dump(-1, ' ', false, json::error_handler_t::replace).substr(0, 40))};
    *field = f->get<double>();
  }
  return p;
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

ojson adaptation_to_json(const adaptation_status& s, const dcm& d, bool per_state) {
  const automaton& g = d.plant();
  ojson j;
  j["generation"] = d.generation();
  j["supervisor"] = nullable(d.supervisor_name());
  j["missions"] = s.missions;
  j["events"] = s.events;
  j["learning"] = s.paused.empty() ? "on" : "paused";
  j["paused_reason"] = nullable(s.paused);
  j["missions_not_journaled"] = s.missions_not_journaled;
  const adaptation_options& o = s.options;
  j["options"] = {{"window", o.window},
                  {"epsilon", o.drift.epsilon},
                  {"delta", o.drift.delta},
                  {"min_visits", o.drift.min_visits},
                  {"tests_per_window", o.drift.tests_per_window},
                  {"theta", o.theta},
                  {"rule", to_string(o.synthesis.rule)},
                  {"convention", to_string(d.conv())}};
  j["tests"] = s.tests;
  j["alpha_spent"] = s.alpha_spent;
  j["redesign_running"] = s.redesign_running;
  if (s.journal.empty())
    j["journal"] = nullptr;
  else
    j["journal"] = {{"file", s.journal},
                    {"records", s.journal_records},
                    {"bytes", s.journal_bytes},
                    {"replayed_missions", s.replayed_missions}};
  j["visits"] = s.visits;
  ojson redesigns = ojson::array();
  for (const redesign_record& r : s.redesigns) redesigns.push_back(redesign_to_json(r, g));
  j["redesigns"] = std::move(redesigns);
  if (!per_state) return j;
  ojson states = ojson::array();
  const auto& offsets = g.offsets();
  for (state_id q = 0; q < g.num_states(); ++q) {
    if (s.visits[q] == 0) continue;
    const state_drift& t = s.last_test[q];
    ojson st;
    st["state"] = q;
    st["name"] = g.state_name(q);
    st["visits"] = s.visits[q];
    st["recent_visits"] = s.recent_visits[q];
    st["accuracy"] = s.accuracy[q];
    st["learned"] = s.learned[q] != 0;
    st["reference_visits"] = s.learned[q] ? ojson(s.reference_visits[q]) : ojson(nullptr);
    st["test"] = s.learned[q] ? "drift" : "design";
    st["tested"] = t.tested;
    st["statistic"] = t.tested ? ojson(t.statistic) : ojson(nullptr);
    st["threshold"] = t.tested ? ojson(t.threshold) : ojson(nullptr);
    st["drifted"] = t.drifted;
    ojson events = ojson::object();
    for (std::size_t i = offsets[q]; i < offsets[q + 1]; ++i)
      events[g.events().name(g.transitions()[i].event)] = {{"estimate", s.estimate[i]},
                                                           {"expected", s.expected[i]},
                                                           {"in_force", s.costs_in_force[i]}};
    st["events"] = std::move(events);
    states.push_back(std::move(st));
  }
  j["states"] = std::move(states);
  return j;
}

std::string adaptation_text(const nlohmann::json& j, bool states) {
  std::string out;
  const auto& o = j.at("options");
  out += fmt::format("supervisor {} (generation {}), learning {}\n",
                     j.at("supervisor").is_null() ? "none" : j.at("supervisor").get<std::string>(),
                     j.at("generation").get<std::uint64_t>(), j.at("learning").get<std::string>());
  if (!j.at("paused_reason").is_null())
    out += "  " + j.at("paused_reason").get<std::string>() + "\n";
  out += fmt::format(
      "missions {}, events {}; window {} visits, epsilon {}, delta {}, min visits {}; {} tests "
      "(false-redesign budget spent {:.3g}){}\n",
      j.at("missions").get<std::uint64_t>(), j.at("events").get<std::uint64_t>(),
      o.at("window").get<std::size_t>(), o.at("epsilon").get<double>(), o.at("delta").get<double>(),
      o.at("min_visits").get<std::size_t>(), j.at("tests").get<std::uint64_t>(),
      j.at("alpha_spent").get<double>(),
      j.at("redesign_running").get<bool>() ? "; a redesign is running" : "");
  if (!j.at("journal").is_null())
    out += fmt::format("journal {}: {} records, {} bytes ({} missions replayed at start)\n",
                       j["journal"].at("file").get<std::string>(),
                       j["journal"].at("records").get<std::uint64_t>(),
                       j["journal"].at("bytes").get<std::uint64_t>(),
                       j["journal"].at("replayed_missions").get<std::uint64_t>());
  const auto& redesigns = j.at("redesigns");
  out += fmt::format("\n{} redesign{}\n", redesigns.size(), redesigns.size() == 1 ? "" : "s");
  if (!redesigns.empty()) {
    std::vector<std::vector<std::string>> rows;
    for (const auto& r : redesigns) {
      std::string moved;
      for (const auto& m : r.at("moved"))
        moved += fmt::format("{}{} ({:.3f}, {})", moved.empty() ? "" : ", ",
                             m.at("name").get<std::string>(), m.at("statistic").get<double>(),
                             m.value("test", "design"));
      rows.push_back(
          {std::to_string(r.at("mission").get<std::uint64_t>()), r.at("time").get<std::string>(),
           r.at("ok").get<bool>() ? std::to_string(r.at("generation").get<std::uint64_t>())
                                  : "failed: " + r.at("error").get<std::string>(),
           fmt::format("{:.6f}", r.at("mu_initial_before").get<double>()),
           fmt::format("{:.6f}", r.at("mu_initial_after").get<double>()), moved});
    }
    out += detail::text_table({"mission", "time", "generation", "mu0 before", "mu0 after", "moved"},
                              rows);
  }
  if (!states) return out;
  std::vector<std::vector<std::string>> rows;
  for (const auto& st : j.at("states"))
    rows.push_back(
        {st.at("name").get<std::string>(), std::to_string(st.at("visits").get<std::uint64_t>()),
         std::to_string(st.at("recent_visits").get<std::size_t>()),
         st.at("accuracy").get<double>() < 1.0
             ? fmt::format("{:.3f}", st.at("accuracy").get<double>())
             : "none",
         st.value("test", "design"),
         st.contains("reference_visits") && !st["reference_visits"].is_null()
             ? std::to_string(st["reference_visits"].get<std::size_t>())
             : "-",
         st.at("tested").get<bool>() ? fmt::format("{:.3f}", st.at("statistic").get<double>())
                                     : "-",
         st.at("tested").get<bool>() ? fmt::format("{:.3f}", st.at("threshold").get<double>())
                                     : "-",
         st.at("drifted").get<bool>() ? "yes" : ""});
  out += "\n" + detail::text_table({"state", "visits", "recent", "accuracy", "test", "reference",
                                    "statistic", "threshold", "drifted"},
                                   rows);
  return out;
}

dcm_connection::dcm_connection(dcm& d, bool allow_load, std::size_t max_line, const dcm_auth* auth)
    : dcm_(d), session_(d), allow_load_(allow_load), max_line_(max_line), auth_(auth) {
  if (!auth_) principal_ = dcm_principal{"", dcm_role::operator_};
}

std::string dcm_connection::greeting() const {
  if (auth_ && !principal_) {
    // Nothing about the model before the token: only what it takes to send one.
    ojson j;
    j["type"] = "hello";
    j["protocol"] = dcm_protocol_version;
    j["auth"] = "required";
    j["session"] = session_.id();
    j["max_line"] = max_line_;
    return dump(j);
  }
  return full_greeting();
}

std::string dcm_connection::full_greeting() const {
  ojson j;
  j["type"] = "hello";
  j["protocol"] = dcm_protocol_version;
  j["auth"] = auth_ ? "token" : "none";
  if (auth_) {
    j["name"] = principal_->name;
    j["role"] = to_string(principal_->role);
  }
  j["model"] = dcm_.model_name();
  j["supervisor"] = nullable(session_.supervisor_name());
  j["generation"] = session_.generation();
  j["decide"] = to_string(dcm_.decide());
  j["convention"] = to_string(dcm_.conv());
  j["session"] = session_.id();
  j["max_line"] = max_line_;
  j["idle_timeout"] = static_cast<double>(idle_timeout_.count()) / 1000.0;
  j["controllable"] = dcm_.controllable_names();
  j["events"] = dcm_.event_names();
  add_state(j, session_);
  return dump(j);
}

std::string dcm_connection::timed_out(std::chrono::milliseconds after) {
  session_.refuse(dcm_error::timeout, "");
  ojson reply;
  reply["type"] = "error";
  reply["ok"] = false;
  reply["code"] = to_string(dcm_error::timeout);
  reply["message"] = fmt::format(
      "no request for {} s: the session is closed (send a ping to "
      "keep an idle session)",
      static_cast<double>(after.count()) / 1000.0);
  return dump(reply);
}

std::string dcm_connection::shutting_down() {
  session_.refuse(dcm_error::shutting_down, "");
  ojson reply;
  reply["type"] = "error";
  reply["ok"] = false;
  reply["code"] = to_string(dcm_error::shutting_down);
  reply["message"] = "the DCM is stopping; reconnect to another or later";
  return dump(reply);
}

std::string dcm_connection::line_too_long(std::size_t limit) {
  if (!principal_) return dump(refusal(not_a_hello));
  ojson reply;
  const dcm_outcome& o = session_.refuse(
      dcm_error::line_too_long,
      fmt::format("line longer than {} bytes; the rest of it was discarded", limit));
  state_reply(reply, session_, o);
  return dump(reply);
}

namespace {

// A file of the supervisors folder by plain name, read within the size cap; refusals name the
// kind of problem only.
struct load_refusal {
  std::string message;
};

std::string read_named_supervisor(const dcm_load_options& o, const std::string& name,
                                  std::filesystem::path& file) {
  namespace fs = std::filesystem;
  if (o.folder.empty())
    throw load_refusal{
        "this server loads no supervisor files (no --supervisors DIR): send it "
        "inline ({\"type\":\"load\",\"inline\":...})"};
  const bool plain = !name.empty() && name.size() <= 255 && name.front() != '.' &&
                     name.find_first_not_of(
                         "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz"
                         "0123456789._-") == std::string::npos;
  if (!plain)
    throw load_refusal{
        "a supervisor is named by a plain file name of the supervisors folder "
        "(letters, digits, '.', '_', '-'; no '/', not starting with '.')"};
  file = o.folder / name;
  std::error_code ec;
  const fs::file_status link = fs::symlink_status(file, ec);
  if (ec || !fs::exists(link)) throw load_refusal{fmt::format("no supervisor '{}'", name)};
  if (fs::is_symlink(link)) {
    const fs::path target = fs::weakly_canonical(file, ec);
    const fs::path folder = fs::weakly_canonical(o.folder, ec);
    const auto [f, t] = std::mismatch(folder.begin(), folder.end(), target.begin(), target.end());
    if (ec || f != folder.end())
      throw load_refusal{fmt::format("'{}' links out of the supervisors folder: refused", name)};
  }
  if (!fs::is_regular_file(file, ec))
    throw load_refusal{fmt::format("'{}' is not a regular file: refused", name)};
  const auto size = fs::file_size(file, ec);
  if (ec) throw load_refusal{fmt::format("'{}' cannot be read", name)};
  if (size > o.max_bytes)
    throw load_refusal{
        fmt::format("'{}' is larger than {} bytes: refused unread", name, o.max_bytes)};
  // One byte more than it says: a file that grows meanwhile is caught by the check below.
  std::ifstream in(file, std::ios::binary);
  std::string text(static_cast<std::size_t>(size) + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  if (in.bad()) throw load_refusal{fmt::format("'{}' cannot be read", name)};
  text.resize(static_cast<std::size_t>(in.gcount()));
  if (text.size() > o.max_bytes)
    throw load_refusal{
        fmt::format("'{}' is larger than {} bytes: refused unread", name, o.max_bytes)};
  return text;
}

// Runs off the I/O thread: read or take the text, parse, check against the plant, compile
// (for best: solve), publish.
dcm_load_result run_load(dcm& d, const dcm_load_options& o, const std::string& name,
                         const std::optional<std::string>& inline_text) {
  dcm_load_result r;
  const std::string what = inline_text ? "an inline supervisor" : fmt::format("'{}'", name);
  try {
    std::filesystem::path file;
    const std::string text = inline_text ? *inline_text : read_named_supervisor(o, name, file);
    const std::string source = inline_text ? std::string("inline supervisor") : file.string();
    supervisor s = parse_supervisor(d.plant(), text, source);
    std::string label = inline_text ? (name.empty() ? std::string("inline") : name)
                                    : std::filesystem::path(name).stem().string();
    if (const auto* a = std::get_if<automaton>(&s); a && !a->name().empty() && name.empty())
      label = a->name();
    else if (a && !a->name().empty() && !inline_text)
      label = a->name();
    r.generation = d.set_supervisor(std::move(s), label);
    r.ok = true;
    r.log = fmt::format("loaded {} as '{}' (generation {})", what, label, r.generation);
  } catch (const load_refusal& e) {
    r.code = dcm_error::load_failed;
    r.message = e.message;
    r.missing = e.message.rfind("no supervisor '", 0) == 0;
    r.log = fmt::format("load of {} refused: {}", what, e.message);
  } catch (const parse_error& e) {
    r.code = dcm_error::load_failed;
    const diagnostic& first = e.diagnostics().front();
    // A client's own text may be quoted back; a file's may not (it could be any file).
    r.message = inline_text ? std::string(e.what())
                            : fmt::format(
                                  "{} is not a supervisor file: malformed at line {} "
                                  "(details in the server's log)",
                                  what, first.line);
    r.log = fmt::format("load of {} failed: {}", what, e.what());
  } catch (const model_error& e) {
    r.code = dcm_error::load_failed;
    r.message = inline_text ? std::string(e.what())
                            : fmt::format(
                                  "{} is not a supervisor of this plant (details in the "
                                  "server's log)",
                                  what);
    r.log = fmt::format("load of {} failed: {}", what, e.what());
  } catch (const std::exception& e) {
    r.code = dcm_error::load_failed;
    r.message = fmt::format("{} could not be loaded (details in the server's log)", what);
    r.log = fmt::format("load of {} failed: {}", what, e.what());
  }
  return r;
}

}  // namespace

dcm_load_result load_named_supervisor(dcm& d, const dcm_load_options& o, const std::string& name) {
  return run_load(d, o, name, std::nullopt);
}

std::string dcm_connection::handle(std::string_view line) {
  auto r = handle_or_defer(line);
  if (auto* reply = std::get_if<std::string>(&r)) return std::move(*reply);
  return finish(std::get<deferred>(r).run());
}

std::string dcm_connection::finish(const dcm_load_result& r) {
  ojson reply;
  if (r.ok) {
    reply["type"] = "loaded";
    reply["ok"] = true;
    reply["supervisor"] = nullable(dcm_.supervisor_name());
    reply["generation"] = r.generation;
    reply["applies"] = "at each session's next reset";
  } else {
    state_reply(reply, session_, session_.refuse(r.code, r.message));
  }
  if (r.has_id) reply["id"] = r.id;
  return dump(reply);
}

std::variant<std::string, dcm_connection::deferred> dcm_connection::handle_or_defer(
    std::string_view line) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  ojson reply;
  ojson id;
  bool has_id = false;
  bool protocol_refused = false;  // a hello for another protocol version
  auto state_reply = [&](const dcm_outcome& o) { musel::state_reply(reply, session_, o); };
  try {
    if (line.find_first_not_of(" \t") == std::string_view::npos)
      throw request_error{dcm_error::parse_error, "empty line: expected one JSON object"};
    json request;
    try {
      request = json::parse(line);
    } catch (const json::parse_error& e) {
      throw request_error{dcm_error::parse_error, "not JSON: " + without_prefix(e.what())};
    } catch (const json::out_of_range& e) {
      // A number beyond a double ({"id":1e400}): nlohmann throws out_of_range.406, not a
      // parse_error; the line is still not JSON this server can take.
      throw request_error{dcm_error::parse_error,
                          "not JSON: " + without_prefix(e.what()) + " (beyond a double)"};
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
    if (type == "hello") {
      // A client may say which protocol it speaks; another version than ours is refused with
      // the two versions (docs/protocol.md, "Versions"), never answered as if it were ours.
      if (auto it = request.find("protocol");
          it != request.end() && !(it->is_number_integer() && *it == dcm_protocol_version)) {
        protocol_refused = true;
        throw request_error{
            dcm_error::bad_field,
            fmt::format("this DCM speaks protocol {}; the client asks for {}: use a client of "
                        "protocol {}",
                        dcm_protocol_version,
                        it->dump(-1, ' ', false, json::error_handler_t::replace),
                        dcm_protocol_version)};
      }
    }
    if (!principal_) {
      // --auth: the first request proves a token, or the connection ends.
      auto it = request.find("token");
      std::optional<dcm_principal> who;
      if (type == "hello" && it != request.end() && it->is_string())
        who = auth_->check(it->get_ref<const std::string&>());
      if (!who) {
        closing_ = refused_ = true;
        throw request_error{
            dcm_error::unauthorized,
            type != "hello"
                ? "this server needs a token: send {\"type\":\"hello\",\"token\":...} first"
                : "the token is not valid here"};
      }
      principal_ = std::move(who);
    }
    const bool operator_role = principal_->role == dcm_role::operator_;
    auto require_operator = [&](std::string_view what) {
      if (!operator_role)
        throw request_error{dcm_error::forbidden,
                            fmt::format("{} needs the operator role; this session is robot '{}'",
                                        what, principal_->name)};
    };
    if (type == "hello") {
      const auto j = ojson::parse(full_greeting());
      for (auto& [key, value] : j.items()) reply[key] = value;
      reply["ok"] = true;
    } else if (type == "reset") {
      auto it = request.find("seed");
      if (it == request.end()) throw request_error{dcm_error::missing_field, "missing 'seed'"};
      if (!it->is_number_unsigned())
        throw request_error{dcm_error::bad_field,
                            "'seed' must be an integer in [0, 18446744073709551615]"};
      state_reply(session_.reset(it->get<std::uint64_t>()));
    } else if (type == "event") {
      const std::string& event = string_field(request, "event");
      const std::vector<std::string_view> offered = offered_of(request);
      if (const auto pose = pose_of(request)) session_.set_pose(*pose);
      state_reply(session_.report(event, offered));
    } else if (type == "decide") {
      const std::vector<std::string_view> offered = offered_of(request);
      if (const auto pose = pose_of(request)) session_.set_pose(*pose);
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
      if (dcm_.adaptive())
        server["adaptation"] = adaptation_to_json(dcm_.adaptation(), dcm_, false);
      else
        server["adaptation"] = nullptr;
      reply["session"] = std::move(session);
      if (operator_role)
        reply["server"] = std::move(server);
      else
        reply["server"] = nullptr;  // a robot sees its own session only
    } else if (type == "load") {
      require_operator("load");
      std::optional<std::string> inline_text;
      std::string name;
      if (request.contains("inline")) {
        inline_text = string_field(request, "inline");
        if (request.contains("name")) name = string_field(request, "name");
      } else {
        name = string_field(request, "supervisor");
      }
      if (!allow_load_)
        throw request_error{dcm_error::load_failed,
                            "this server does not load supervisors (started with --no-load)"};
      return deferred{[&d = dcm_, o = load_, name, inline_text, id, has_id] {
        dcm_load_result r = run_load(d, o, name, inline_text);
        r.id = id;
        r.has_id = has_id;
        return r;
      }};
    } else if (type == "adaptation") {
      require_operator("adaptation");
      if (!dcm_.adaptive())
        throw request_error{dcm_error::not_adaptive,
                            "this server does not adapt: start it with musel serve --adapt"};
      bool per_state = true;
      if (auto it = request.find("states"); it != request.end()) {
        if (!it->is_boolean())
          throw request_error{dcm_error::bad_field, "'states' must be true or false"};
        per_state = it->get<bool>();
      }
      ojson body = adaptation_to_json(dcm_.adaptation(), dcm_, per_state);
      reply["type"] = "adaptation";
      reply["ok"] = true;
      for (auto& [key, value] : body.items()) reply[key] = std::move(value);
    } else if (type == "ping") {
      reply["type"] = "pong";
      reply["ok"] = true;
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
    if (!principal_)
      reply =
          refusal(e.code == dcm_error::unauthorized || protocol_refused ? e.message : not_a_hello);
    else
      state_reply(session_.refuse(e.code, e.message));
  } catch (const std::exception& e) {
    // Out of memory or a bug: answer and keep the connection rather than drop the robot.
    reply = ojson();
    if (!principal_)
      reply = refusal(not_a_hello);
    else
      state_reply(session_.refuse(dcm_error::bad_field, e.what()));
  }
  if (has_id) reply["id"] = id;
  return dump(reply);
}

// --auth, before a valid hello: whatever went wrong, one unauthorized error without state
// (nothing about the model before a token), and the connection ends.
ojson dcm_connection::refusal(const std::string& message) {
  closing_ = refused_ = true;
  session_.refuse(dcm_error::unauthorized, message);
  ojson reply;
  reply["type"] = "error";
  reply["ok"] = false;
  reply["code"] = to_string(dcm_error::unauthorized);
  reply["message"] = message;
  return reply;
}

}  // namespace musel
