// musel serve: the DES control module (DCM) as a TCP server speaking docs/protocol.md.
#include <fmt/format.h>
#include <pthread.h>
#include <signal.h>

#include <fmt/chrono.h>

#include <chrono>
#include <ctime>
#include <functional>
#include <iostream>
#include <variant>

#include "commands.hpp"
#include "common.hpp"
#include "musel/dcm/client.hpp"
#include "musel/dcm/http_view.hpp"
#include "musel/dcm/server.hpp"
#include "musel/error.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel::cli {

namespace {
std::string utc_now() {
  const auto now = std::chrono::system_clock::now();
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()) % 1000;
  return fmt::format("{:%Y-%m-%dT%H:%M:%S}.{:03}Z",
                     fmt::gmtime(std::chrono::system_clock::to_time_t(now)), ms.count());
}

// The server's log on stderr: "musel serve: ..." lines (escape codes made printable), or one
// JSON object a line with the record's fields (docs/cli.md, "--log-format json").
void write_log(bool json, const dcm_log_record& r) {
  if (!json) {
    std::cerr << "musel serve: " << printable(r.message) << '\n';
    return;
  }
  nlohmann::ordered_json j;
  j["ts"] = utc_now();
  j["level"] = r.level;
  j["source"] = "musel serve";
  j["event"] = r.event;
  j["session"] = r.session ? nlohmann::ordered_json(r.session) : nlohmann::ordered_json(nullptr);
  j["peer"] = r.peer.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(r.peer);
  j["message"] = r.message;
  for (const dcm_log_field& f : r.fields)
    std::visit([&](const auto& v) { j[f.name] = v; }, f.value);
  std::cerr << j.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace) << '\n';
}

// A line of the server's own (not a session's): the adaptation's, a signal.
std::function<void(std::string_view)> server_log(const std::string& format,
                                                 std::string_view event) {
  const bool json = format == "json";
  return [json, event](std::string_view line) {
    write_log(json, dcm_log_record{"info", event, 0, "", line, {}});
  };
}

struct serve_args {
  std::filesystem::path model;
  std::optional<std::filesystem::path> costs;
  std::optional<std::filesystem::path> supervisor_file;
  std::string decide = "sample";
  std::string convention = "redistribute";
  std::string host = "127.0.0.1";
  unsigned port = 0;
  std::size_t sessions = 0;
  std::size_t max_sessions = 256;
  std::size_t max_sessions_per_peer = 64;
  double idle_timeout = 60.0;
  bool no_load = false;
  // --adapt and its parameters (docs/adaptation.md).
  bool adapt = false;
  bool check = false;
  std::string log_format = "text";
  adaptation_options adaptation;
  std::string rule = "optimal";
  std::optional<std::filesystem::path> state_dir;
  std::optional<std::filesystem::path> auth;
  std::optional<std::filesystem::path> supervisors;
  std::size_t max_supervisor_bytes = std::size_t{64} << 20;
  std::optional<std::filesystem::path> tls_cert;
  std::optional<std::filesystem::path> tls_key;
  std::optional<std::filesystem::path> tls_client_ca;
  // The live view (--http HOST:PORT; docs/live-view.md).
  std::optional<std::string> http;
  bool http_operator = false;
  std::size_t http_max_streams = 128;
  std::optional<std::string> http_scheduling;  // normal, batch or idle; none: normal
  common_options common;
};

void run_serve(const serve_args& a) {
  // SIGINT and SIGTERM are taken by sigtimedwait below. Blocked before any thread exists
  // (the server's, OpenMP's in the measure of --decide best), so none of them is killed by one.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  // A journal that reaches the file-size limit gets EFBIG (learning pauses) instead of the
  // signal's default, which would kill the server and every robot's session.
  signal(SIGXFSZ, SIG_IGN);

  dcm_server_config config;
  config.decide = parse_decide_mode(a.decide);
  config.conv = parse_convention(a.convention);
  config.plant = load_plant(a.model, a.costs, a.common);
  if (a.supervisor_file) {
    supervisor s = [&] {
      try {
        return read_supervisor(config.plant, *a.supervisor_file);
      } catch (const model_error& e) {
        // Say which file does not fit: "policy: no state 'x'" alone does not.
        throw model_error(fmt::format("{}: {}", a.supervisor_file->string(), e.what()));
      }
    }();
    config.supervisor_name = a.supervisor_file->stem().string();
    if (const auto* m = std::get_if<automaton>(&s); m && !m->name().empty())
      config.supervisor_name = m->name();
    config.initial_supervisor = std::move(s);
  }
  if (config.plant.name().empty()) config.model_name = a.model.stem().string();
  const bool quiet = a.common.quiet;
  if (a.adapt) {
    adaptation_options ao = a.adaptation;
    ao.synthesis.rule = parse_synthesis_rule(a.rule);
    if (!quiet) ao.log = server_log(a.log_format, "adaptation");
    config.adapt = std::move(ao);
  }
  if (a.state_dir) config.state_dir = *a.state_dir;
  config.live = a.http.has_value();

  dcm_server_options o;
  o.host = a.host;
  o.port = static_cast<std::uint16_t>(a.port);
  o.stop_after_sessions = a.sessions;
  o.max_sessions = a.max_sessions;
  o.max_sessions_per_peer = a.max_sessions_per_peer;
  o.idle_timeout = std::chrono::milliseconds(static_cast<long long>(a.idle_timeout * 1000.0));
  o.allow_load = !a.no_load;
  if (a.supervisors) {
    if (!std::filesystem::is_directory(*a.supervisors))
      throw usage_error(fmt::format("--supervisors {}: not a folder", a.supervisors->string()));
    o.load.folder = *a.supervisors;
  }
  o.load.max_bytes = a.max_supervisor_bytes;
  if (a.auth) {
    std::vector<std::string> warnings;
    o.auth = std::make_shared<const dcm_auth>(dcm_auth::read(*a.auth, &warnings));
    for (const std::string& w : warnings) warn(a.common, w);
  }
  if (a.tls_cert || a.tls_key || a.tls_client_ca) {
    if (!a.tls_cert || !a.tls_key)
      throw usage_error(a.tls_cert ? "--tls-cert needs --tls-key FILE"
                                   : "--tls-key and --tls-client-ca need --tls-cert FILE and "
                                     "--tls-key FILE");
    o.tls.cert_file = *a.tls_cert;
    o.tls.key_file = *a.tls_key;
    if (a.tls_client_ca) o.tls.client_ca_file = *a.tls_client_ca;
  }
  const bool loopback = a.host == "localhost" || a.host == "::1" || a.host.rfind("127.", 0) == 0;
  if (o.auth && !o.tls.enabled() && !loopback)
    warn(a.common,
         fmt::format("listening on {} without TLS: the tokens and every event cross the network "
                     "in clear text; give --tls-cert FILE --tls-key FILE (docs/deployment.md, "
                     "\"TLS\")",
                     a.host));
  if (!a.common.quiet) {
    const bool json = a.log_format == "json";
    o.log_record = [json](const dcm_log_record& r) { write_log(json, r); };
  }
  const auto signal_log = server_log(a.log_format, "shutdown");

  std::optional<http_view_options> view;
  if (a.http) {
    // Port 0 (a free port, printed) is allowed here, unlike a robot's --connect.
    http_view_options v = live_view_options(*a.http, "--http HOST:PORT");
    v.auth = o.auth;
    v.open_operator = a.http_operator;
    v.load = o.load;
    v.tls = o.tls;
    v.max_streams = a.http_max_streams;
    v.scheduling = a.http_scheduling == "idle"    ? view_scheduling::idle
                   : a.http_scheduling == "batch" ? view_scheduling::batch
                                                  : view_scheduling::normal;
    if (!quiet) v.log = server_log(a.log_format, "http");
    view = std::move(v);
  } else if (a.http_operator) {
    throw usage_error("--http-operator needs --http HOST:PORT");
  } else if (a.http_scheduling) {
    throw usage_error("--http-scheduling needs --http HOST:PORT");
  }

  std::string supervisor_name = config.supervisor_name;
  if (a.check) {
    // Everything start() would do but bind and journal: the model, costs, supervisor,
    // adaptation options, auth file and address were read and checked above or here.
    dcm_server::check(o);
    if (view) http_view::check(*view);
    config.state_dir.clear();
    dcm checked(std::move(config));
    std::cout << fmt::format(
                     "musel serve --check: the configuration is valid (model {}, {} states, "
                     "supervisor {}, decide {}{}{}{}); it would listen on {}:{}",
                     checked.model_name(), checked.plant().num_states(),
                     supervisor_name.empty() ? "none" : supervisor_name,
                     to_string(checked.decide()), checked.adaptive() ? ", adapting" : "",
                     o.auth ? fmt::format(", {} tokens", o.auth->size()) : std::string(),
                     o.tls.enabled()
                         ? o.tls.client_ca_file.empty() ? ", TLS" : ", TLS with client certificates"
                         : "",
                     o.host, o.port)
              << std::endl;
    return;
  }
  const bool tls = o.tls.enabled();
  dcm_server server(std::move(config), std::move(o));
  server.start();
  std::optional<http_view> live;
  if (view) {
    live.emplace(server.model(), std::move(*view));
    live->start();
  }
  const std::string view_url =
      live ? fmt::format("{}://{}:{}/", tls ? "https" : "http", live->host(), live->port())
           : std::string();
  const std::string name = supervisor_name.empty() ? "none" : supervisor_name;
  if (a.common.json) {
    nlohmann::json j{{"host", server.host()},
                     {"port", server.port()},
                     {"model", server.model().model_name()},
                     {"supervisor", supervisor_name.empty() ? nlohmann::json(nullptr)
                                                            : nlohmann::json(supervisor_name)},
                     {"decide", to_string(server.model().decide())},
                     {"convention", to_string(server.model().conv())},
                     {"adapt", server.model().adaptive()},
                     {"tls", tls},
                     {"generation", server.model().generation()},
                     {"http", live ? nlohmann::json(view_url) : nlohmann::json(nullptr)}};
    std::cout << j.dump() << std::endl;  // one line, flushed: scripts read the port from it
  } else {
    std::cout << fmt::format(
                     "musel serve: listening on {}:{}{} (model {}, supervisor {}, decide {}{})",
                     server.host(), server.port(), tls ? " with TLS" : "",
                     server.model().model_name(),
                     server.model().generation() > 1 ? server.model().supervisor_name() : name,
                     to_string(server.model().decide()),
                     server.model().adaptive()
                         ? fmt::format(", adapting, generation {}", server.model().generation())
                         : "")
              << std::endl;
    if (live) std::cout << "musel serve: live view on " << view_url << std::endl;
  }

  const timespec tick{0, 100'000'000};
  for (;;) {
    siginfo_t info;
    const int sig = sigtimedwait(&signals, &info, &tick);
    if (sig == SIGINT || sig == SIGTERM) {
      if (!a.common.quiet) signal_log(sig == SIGINT ? "SIGINT: stopping" : "SIGTERM: stopping");
      if (live) live->stop();
      server.stop();
      break;
    }
    if (server.wait_for(std::chrono::milliseconds(0))) break;  // --sessions reached
  }
  if (live) live->stop();
  server.stop();
}
}  // namespace

void register_serve(CLI::App& app) {
  auto a = std::make_shared<serve_args>();
  CLI::App* cmd = app.add_subcommand(
      "serve", "Run the DES control module: a supervisor served over TCP (docs/protocol.md)");
  cmd->add_option("--model", a->model, "Plant model (YAML/JSON/.gen)")->required();
  add_costs_options(*cmd, a->costs, a->common,
                    "Event costs CSV (needed by --decide sample and best)");
  cmd->add_option("--supervisor", a->supervisor_file,
                  "Policy JSON (musel synthesize) or supervisor model; default: the open plant");
  cmd->add_option("--decide", a->decide, "How commands are chosen: sample, uniform or best")
      ->check(CLI::IsMember({"sample", "uniform", "best"}))
      ->capture_default_str();
  add_convention_option(*cmd, a->convention,
                        "Closed-loop costs for --decide best: redistribute or selfloop");
  cmd->add_option("--host", a->host,
                  "Address to listen on (loopback by default; any other needs --auth)")
      ->capture_default_str();
  add_whole_option(*cmd, "--port", a->port, "TCP port; 0 picks a free one (printed)", 0, 65535)
      ->capture_default_str();
  add_whole_option(*cmd, "--sessions", a->sessions,
                   "Exit 0 after this many sessions have ended (0: run until SIGINT or SIGTERM)", 0,
                   1000000000)
      ->capture_default_str();
  add_whole_option(*cmd, "--max-sessions", a->max_sessions, "Sessions open at once, at most", 1,
                   65536)
      ->capture_default_str();
  add_whole_option(*cmd, "--max-sessions-per-peer", a->max_sessions_per_peer,
                   "Sessions open at once from one address, at most (0: no limit)", 0, 65536)
      ->capture_default_str();
  add_real_option(*cmd, "--idle-timeout", a->idle_timeout,
                  "Seconds a session may send nothing before it is closed (0: never)",
                  {0.0, 86400.0})
      ->capture_default_str();
  cmd->add_flag("--no-load", a->no_load, "Refuse 'load' requests (no supervisor hot swap)");
  cmd->add_option("--supervisors", a->supervisors,
                  "The folder 'load' may name supervisor files of (plain names only); without "
                  "it, supervisors are loaded inline only");
  add_whole_option(
      *cmd, "--max-supervisor-bytes", a->max_supervisor_bytes,
      "The largest supervisor file 'load' reads (inline ones are bounded by the line limit)", 1,
      std::uint64_t{1} << 40)
      ->capture_default_str();
  cmd->add_option("--auth", a->auth,
                  "Tokens and roles (docs/deployment.md): sessions must present one; needed to "
                  "listen on anything but loopback");
  cmd->add_option("--tls-cert", a->tls_cert,
                  "Serve TLS: the server's certificate (PEM, chain after it); needs --tls-key");
  cmd->add_option("--tls-key", a->tls_key, "The private key (PEM) of --tls-cert");
  cmd->add_option("--tls-client-ca", a->tls_client_ca,
                  "With --tls-cert: require client certificates signed by this CA (PEM)");
  cmd->add_flag("--check", a->check,
                "Check the configuration (model, costs, supervisor, auth file, TLS files, "
                "folders, address) and exit: 0 when it would start");
  cmd->add_option("--log-format", a->log_format,
                  "Log lines on stderr: text, or json (one object per line: ts, level, event, "
                  "session, peer, message and the event's fields)")
      ->check(CLI::IsMember({"text", "json"}))
      ->capture_default_str();
  cmd->add_flag("--adapt", a->adapt,
                "Learn the event costs from the robots' missions and redesign the supervisor "
                "when they drift (docs/adaptation.md)");
  adaptation_options& ao = a->adaptation;
  add_whole_option(*cmd, "--forget", ao.window,
                   "--adapt: the last W visits per state the estimate rests on (0: all)", 0,
                   1000000000)
      ->capture_default_str();
  add_real_option(*cmd, "--epsilon", ao.drift.epsilon,
                  "--adapt: the change in a cost that calls for a redesign", {0.0, 1.0})
      ->capture_default_str();
  add_real_option(*cmd, "--delta", ao.drift.delta,
                  "--adapt: false-redesign budget per window of visits", {0.0, 1.0, true, true})
      ->capture_default_str();
  add_whole_option(*cmd, "--min-visits", ao.drift.min_visits,
                   "--adapt: states with fewer recent visits are not tested", 1, 1000000000)
      ->capture_default_str();
  add_real_option(*cmd, "--theta", ao.theta,
                  "--adapt: the residue theta of the estimate (as identify)",
                  {0.0, 1.0, false, true})
      ->capture_default_str();
  cmd->add_option("--rule", a->rule, "--adapt: the synthesis rule of a redesign")
      ->check(CLI::IsMember({"optimal", "paper"}))
      ->capture_default_str();
  cmd->add_option("--state-dir", a->state_dir,
                  "Keep the supervisors loaded (and, with --adapt, the missions and redesigns) "
                  "in DIR/journal, and go on from them at the next start");
  cmd->add_option("--http", a->http,
                  "Serve the live view (a web page and JSON API, docs/live-view.md) on HOST:PORT "
                  "(port 0: a free one, printed); loopback unless --auth, HTTPS with --tls-cert")
      ->type_name("HOST:PORT");
  cmd->add_flag("--http-operator", a->http_operator,
                "Without --auth: open the live view's operator endpoints (load, pause, "
                "downloads) to anyone on this machine (the view is on loopback)");
  add_whole_option(*cmd, "--http-max-streams", a->http_max_streams,
                   "Live view: open pages (event streams) at most; one more gets 503", 1, 4096)
      ->capture_default_str();
  cmd->add_option("--http-scheduling", a->http_scheduling,
                  "Live view: the Linux scheduling class of its threads; idle: they run on the "
                  "CPU the robots leave, so a busy machine may starve the page (docs/live-view.md)")
      ->check(CLI::IsMember({"normal", "batch", "idle"}))
      ->default_str("normal");  // shown only: unset means normal, and set needs --http
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_serve(*a); });
}

namespace {
struct adapt_status_args {
  std::string address;
  std::optional<std::filesystem::path> token_file;
  tls_client_args tls;
  bool states = false;
  double timeout = 10.0;
  common_options common;
};

void run_adapt_status(const adapt_status_args& a) {
  const auto [host, port] = parse_address(a.address, "HOST:PORT");
  tcp_link_options lo;
  lo.connect_timeout = lo.timeout =
      std::chrono::milliseconds(static_cast<long long>(a.timeout * 1000.0));
  lo.token = client_token(a.token_file);
  lo.tls = client_tls(a.tls);
  tcp_link link(host, port, lo);
  const nlohmann::json j = link.adaptation(a.states || a.common.json);
  link.close();
  if (a.common.json) {
    print_json(j);
    return;
  }
  std::cout << adaptation_text(j, a.states);
}
}  // namespace

void register_adapt_status(CLI::App& app) {
  auto a = std::make_shared<adapt_status_args>();
  CLI::App* cmd = app.add_subcommand(
      "adapt-status",
      "Print what an adaptive DCM (musel serve --adapt) has learned and redesigned");
  cmd->add_option("address", a->address, "HOST:PORT of the DCM")->required();
  cmd->add_flag("--states", a->states, "Also a row per visited state (the JSON always has them)");
  cmd->add_option("--token-file", a->token_file,
                  "An operator token for a DCM started with --auth (default: $MUSEL_TOKEN)");
  add_tls_client_options(*cmd, a->tls);
  add_real_option(*cmd, "--timeout", a->timeout, "Seconds to wait for the DCM", {0.001, 86400.0})
      ->capture_default_str();
  add_common_options(*cmd, a->common);
  cmd->callback([a] { run_adapt_status(*a); });
}

}  // namespace musel::cli
