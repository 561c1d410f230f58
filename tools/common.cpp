#include "common.hpp"

#include <fmt/format.h>
#include <cstdlib>
#include <fstream>
#include <iostream>

#include "musel/measure/measure.hpp"
#include "progress.hpp"

namespace musel::cli {

void add_common_options(CLI::App& cmd, common_options& options) {
  cmd.add_flag("--json", options.json, "Print one JSON object on stdout instead of text");
  cmd.add_flag("-q,--quiet", options.quiet, "Do not print warnings");
}

void add_max_states_option(CLI::App& cmd, common_options& options) {
  cmd.add_option("--max-states", options.max_states,
                 "Stop composing past N states (default: what fits in the memory available)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{4294967294}));
}

namespace {
// MemAvailable of /proc/meminfo, in bytes (0 when it cannot be read).
std::size_t available_memory() {
  std::ifstream in("/proc/meminfo");
  for (std::string key; in >> key;) {
    std::size_t kib = 0;
    std::string unit;
    in >> kib >> unit;
    if (key == "MemAvailable:") return kib * 1024;
  }
  return 0;
}
}  // namespace

compose_options command_compose_options(const common_options& common,
                                        std::span<const automaton* const> parts, std::string* why) {
  compose_options o;
  o.max_states = common.max_states;
  if (o.max_states == 0) {
    double degree = 0.0;
    for (const automaton* g : parts)
      degree += g->num_states() ? static_cast<double>(g->num_transitions()) /
                                      static_cast<double>(g->num_states())
                                : 0.0;
    const std::size_t per = bytes_per_state(parts.size(), degree, o.name_states);
    const std::size_t memory = available_memory();
    // Three quarters of what is available: the automaton is copied once more after compose.
    o.max_states = memory ? std::max<std::size_t>(memory / 4 * 3 / per, 1) : 0;
    if (why && memory)
      *why = fmt::format(
          "the default limit, {} states, is what fits in three quarters of the {:.1f} GiB of "
          "memory available at about {} bytes a state",
          o.max_states, static_cast<double>(memory) / (1u << 30), per);
  }
  return o;
}

automaton plant_of(const model& m, const std::filesystem::path& model_file,
                   const common_options* common) {
  const common_options none;
  const common_options& c = common ? *common : none;
  std::vector<const automaton*> parts;
  for (const automaton& g : m.components) parts.push_back(&g);
  std::string why;
  compose_options co = command_compose_options(c, parts, &why);
  terminal_progress progress("compose", common && !common->quiet);
  co.on_progress = [&](std::size_t explored, std::size_t found) {
    progress.count(explored, 0, "states explored", fmt::format("{} found", short_count(found)));
  };
  automaton plant;
  try {
    plant = build_plant(m, co);
  } catch (const compose_limit_error& e) {
    progress.clear();
    throw model_error(fmt::format("{}: {}{}", model_file.string(), e.what(),
                                  why.empty() ? "" : " (" + why + ")"));
  }
  return plant;
}

automaton load_plant(const std::filesystem::path& model_file,
                     const std::optional<std::filesystem::path>& costs_csv,
                     const common_options* common) {
  automaton plant = plant_of(read_model(model_file), model_file, common);
  if (costs_csv) apply_costs(plant, read_costs_csv(*costs_csv));
  if (plant.has_costs()) {
    // Name the file the costs came from: "state 'p': ..." alone does not say where to look.
    try {
      validate_costs(plant);
    } catch (const model_error& e) {
      throw model_error(
          fmt::format("{}: {}", (costs_csv ? *costs_csv : model_file).string(), e.what()));
    }
  }
  return plant;
}

void print_json(const nlohmann::json& j) {
  std::cout << j.dump(2) << '\n';
}

void warn(const common_options& options, const std::string& message) {
  if (!options.quiet) std::cerr << "musel: warning: " << message << '\n';
}

void write_output(const automaton& g, const std::filesystem::path& file) {
  write_automaton(g, file);
}

std::string number(double v) {
  return fmt::format("{}", v);
}

CLI::Option* add_convention_option(CLI::App& cmd, std::string& value, const std::string& help) {
  return cmd.add_option("--convention", value, help)
      ->check(CLI::IsMember({"redistribute", "selfloop"}))
      ->capture_default_str();
}

// "host:port" (IPv6 literals in brackets: "[::1]:5000").
std::string client_token(const std::optional<std::filesystem::path>& file) {
  if (!file) {
    const char* env = std::getenv("MUSEL_TOKEN");
    return env ? std::string(env) : std::string();
  }
  std::ifstream in(*file);
  std::string token;
  if (!in || !std::getline(in, token))
    throw usage_error(fmt::format("--token-file {}: cannot read a token from it", file->string()));
  while (!token.empty() && (token.back() == '\r' || token.back() == ' ')) token.pop_back();
  if (token.empty())
    throw usage_error(fmt::format("--token-file {}: its first line is empty", file->string()));
  return token;
}

void add_tls_client_options(CLI::App& cmd, tls_client_args& args) {
  cmd.add_option("--tls-ca", args.ca,
                 "Connect with TLS: the CA (PEM) that signed the DCM's certificate (musel serve "
                 "--tls-cert)");
  cmd.add_option("--tls-cert", args.cert,
                 "--tls-ca: this client's certificate (PEM), for a DCM with --tls-client-ca");
  cmd.add_option("--tls-key", args.key, "--tls-ca: the key (PEM) of --tls-cert");
  cmd.add_option("--tls-server-name", args.server_name,
                 "--tls-ca: the name the DCM's certificate must carry (default: the host)");
}

std::optional<tcp_link_tls> client_tls(const tls_client_args& a) {
  if (!a.ca) {
    if (a.cert || a.key || !a.server_name.empty())
      throw usage_error(
          "--tls-cert, --tls-key and --tls-server-name need --tls-ca FILE (the CA that signed "
          "the DCM's certificate)");
    return std::nullopt;
  }
  if (a.cert.has_value() != a.key.has_value())
    throw usage_error(a.cert ? "--tls-cert needs --tls-key FILE"
                             : "--tls-key needs --tls-cert FILE");
  tcp_link_tls t;
  t.ca_file = *a.ca;
  if (a.cert) t.cert_file = *a.cert;
  if (a.key) t.key_file = *a.key;
  t.server_name = a.server_name;
  return t;
}

std::pair<std::string, std::uint16_t> parse_address(const std::string& text,
                                                    std::string_view what) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size())
    throw usage_error(
        fmt::format("{}: '{}' is not HOST:PORT (for example 127.0.0.1:5000)", what, text));
  std::string host = text.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']')
    host = host.substr(1, host.size() - 2);
  const std::string port_text = text.substr(colon + 1);
  unsigned long port = 0;
  std::size_t used = 0;
  try {
    port = std::stoul(port_text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != port_text.size() || port == 0 || port > 65535)
    throw usage_error(
        fmt::format("{}: port '{}' is not a number from 1 to 65535", what, port_text));
  return {host, static_cast<std::uint16_t>(port)};
}

}  // namespace musel::cli
