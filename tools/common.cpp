#include "common.hpp"

#include <fmt/format.h>
#include <cstdlib>
#include <fstream>
#include <iostream>

#include "musel/measure/measure.hpp"

namespace musel::cli {

void add_common_options(CLI::App& cmd, common_options& options) {
  cmd.add_flag("--json", options.json, "Print one JSON object on stdout instead of text");
  cmd.add_flag("-q,--quiet", options.quiet, "Do not print warnings");
}

automaton load_plant(const std::filesystem::path& model_file,
                     const std::optional<std::filesystem::path>& costs_csv) {
  model m = read_model(model_file);
  automaton plant = build_plant(m);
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
