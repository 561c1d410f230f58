#include "common.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>

#include "musel/error.hpp"
#include "musel/io/binary_plant.hpp"
#include "musel/io/file_policy.hpp"
#include "musel/io/format_loss.hpp"
#include "musel/measure/measure.hpp"
#include "progress.hpp"
#include "view_assets.hpp"

namespace musel::cli {

void add_common_options(CLI::App& cmd, common_options& options) {
  cmd.add_flag("--json", options.json, "Print one JSON object on stdout instead of text");
  cmd.add_flag("-q,--quiet", options.quiet, "Do not print warnings");
  add_whole_option(cmd, "--max-input-size", options.max_input_size,
                   "Largest input file read, in bytes; devices and sockets are never read", 1,
                   std::uint64_t{1} << 40)
      ->capture_default_str()
      ->each([](const std::string& text) { set_max_input_size(std::stoull(text)); });
}

void add_costs_options(CLI::App& cmd, std::optional<std::filesystem::path>& costs,
                       common_options& options, const std::string& help) {
  cmd.add_option("--costs", costs, help);
  cmd.add_option("--missing-costs", options.missing_costs,
                 "Transitions a costs table gives no row: error, zero (cost 0) or uniform (an "
                 "equal share of what the state's given costs leave below 0.99)")
      ->check(CLI::IsMember({"error", "zero", "uniform"}))
      ->capture_default_str();
}

namespace {
void warn_filled(const common_options& options, const std::string& file, std::size_t filled,
                 const automaton& g) {
  if (filled == 0) return;
  warn(options, fmt::format("{}: {} of {} transitions have no cost row; they got {} "
                            "(--missing-costs {})",
                            file, filled, g.num_transitions(),
                            options.missing_costs == "zero" ? "cost 0" : "uniform costs",
                            options.missing_costs));
}
}  // namespace

void apply_costs_file(automaton& g, const std::filesystem::path& file,
                      const common_options& options) {
  const missing_costs missing = parse_missing_costs(options.missing_costs);
  warn_filled(options, file.string(), apply_costs(g, read_costs_csv(file), missing, file.string()),
              g);
}

void add_max_states_option(CLI::App& cmd, common_options& options) {
  add_whole_option(cmd, "--max-states", options.max_states,
                   "Stop composing past N states (default: what fits in the memory available)", 1,
                   4294967294);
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

automaton compose_model(const model& m, missing_costs missing, std::size_t* filled,
                        const common_options* options) {
  const common_options none;
  const common_options& c = options ? *options : none;
  std::vector<const automaton*> parts;
  for (const automaton& g : m.components) parts.push_back(&g);
  std::string why;
  compose_options co = command_compose_options(c, parts, &why);
  terminal_progress progress("compose", options && !options->quiet);
  co.on_progress = [&](std::size_t explored, std::size_t found) {
    progress.count(explored, 0, "states explored", fmt::format("{} found", short_count(found)));
  };
  try {
    return build_plant(m, missing, filled, co);
  } catch (const compose_limit_error& e) {
    progress.clear();
    throw model_error(
        fmt::format("{}: {}{}", m.source, e.what(), why.empty() ? "" : " (" + why + ")"));
  }
}

namespace {
// Name the file the costs came from: "state 'p': ..." alone does not say where to look.
void check_plant_costs(const automaton& plant, const std::filesystem::path& from) {
  if (!plant.has_costs()) return;
  try {
    validate_costs(plant);
  } catch (const model_error& e) {
    throw model_error(fmt::format("{}: {}", from.string(), e.what()));
  }
}
}  // namespace

automaton load_structure(const std::filesystem::path& model_file, const common_options* options) {
  if (is_binary_plant_path(model_file)) return read_binary_plant(model_file);
  // Its costs are not used: a costs list that leaves transitions out is no concern here.
  return compose_model(read_model(model_file), missing_costs::zero, nullptr, options);
}

automaton load_plant(const std::filesystem::path& model_file,
                     const std::optional<std::filesystem::path>& costs_csv,
                     const common_options& options) {
  if (!is_binary_plant_path(model_file))
    return load_plant(read_model(model_file), costs_csv, options);
  // A binary plant is the plant already: read straight into it, not through a model's copy.
  automaton plant = read_binary_plant(model_file);
  if (costs_csv) apply_costs_file(plant, *costs_csv, options);
  check_plant_costs(plant, costs_csv ? *costs_csv : model_file);
  return plant;
}

automaton load_plant(model m, const std::optional<std::filesystem::path>& costs_csv,
                     const common_options& options) {
  const std::filesystem::path model_file = m.source;
  if (costs_csv) m.costs.clear();  // replaced by the CSV's
  std::size_t filled = 0;
  automaton plant = compose_model(m, parse_missing_costs(options.missing_costs), &filled, &options);
  warn_filled(options, model_file.string(), filled, plant);
  if (costs_csv) apply_costs_file(plant, *costs_csv, options);
  check_plant_costs(plant, costs_csv ? *costs_csv : model_file);
  return plant;
}

namespace {
std::optional<nlohmann::json>& json_result() {
  static std::optional<nlohmann::json> result;
  return result;
}
}  // namespace

void print_json(const nlohmann::json& j) {
  json_result() = j;
}

std::optional<nlohmann::json> take_json_result() {
  return std::exchange(json_result(), std::nullopt);
}

nlohmann::ordered_json failure_json(const std::string& message, int exit_code,
                                    const std::vector<diagnostic>& where) {
  nlohmann::ordered_json error{{"message", message}, {"exit_code", exit_code}};
  if (!where.empty()) {
    const diagnostic& d = where.front();
    error["message"] = d.message;
    if (!d.file.empty()) error["file"] = d.file;
    if (d.line > 0) error["line"] = d.line;
    if (d.column > 0) error["column"] = d.column;
    if (where.size() > 1) {
      nlohmann::ordered_json all = nlohmann::ordered_json::array();
      for (const diagnostic& e : where) all.push_back(e.str());
      error["diagnostics"] = all;
    }
  }
  nlohmann::ordered_json j;
  j["ok"] = false;
  j["error"] = std::move(error);
  return j;
}

void warn(const common_options& options, const std::string& message) {
  if (!options.quiet) std::cerr << "musel: warning: " << printable(message) << '\n';
}

void add_output_options(CLI::App& cmd, common_options& options, bool models) {
  if (models)
    cmd.add_flag("--strict", options.strict,
                 "Refuse an output format that would drop chi or event costs (.gen) instead of "
                 "warning");
  cmd.add_flag_callback(
      "--force", [] { set_replace_read_only(true); },
      "Replace an output file even if it is read-only (it keeps its mode)");
  cmd.add_flag("--in-place", options.in_place,
               "Allow an output file that is one of the input files (replaced)");
}

std::vector<std::filesystem::path> inputs_of(const std::filesystem::path& model,
                                             const std::optional<std::filesystem::path>& costs,
                                             const std::optional<std::filesystem::path>& other) {
  std::vector<std::filesystem::path> in{model};
  if (costs) in.push_back(*costs);
  if (other) in.push_back(*other);
  return in;
}

void check_output(const std::optional<std::filesystem::path>& output,
                  const std::vector<std::filesystem::path>& inputs, const common_options& options) {
  if (!output || options.in_place) return;
  for (const auto& in : inputs) {
    std::error_code ec;
    if (std::filesystem::equivalent(*output, in, ec) && !ec)
      throw usage_error(fmt::format(
          "{}: the output is the input file {} (the same file); pass --in-place to replace it",
          output->string(), in.string()));
  }
}

void write_output(const automaton& g, const std::filesystem::path& file,
                  const common_options& options) {
  const std::vector<std::string> dropped = dropped_by_format(g, file);
  const std::string what = fmt::format("{}", fmt::join(dropped, " and "));
  if (!dropped.empty() && options.strict)
    throw model_error(
        fmt::format("{}: writing it would drop {} (--strict); write .yaml or "
                    ".json to keep them",
                    file.string(), what));
  write_automaton(g, file);
  if (!dropped.empty())  // after the write: a file that could not be written dropped nothing
    warn(options, fmt::format("{}: dropped {}; write .yaml or .json to keep them (--strict "
                              "makes this an error)",
                              file.string(), what));
}

std::string number(double v) {
  return fmt::format("{}", v);
}

std::string whole_range_text(std::uint64_t min, std::uint64_t max) {
  return fmt::format("{} to {}", min, max);
}

CLI::Validator whole_range(std::uint64_t min, std::uint64_t max) {
  return CLI::Validator(
      [min, max](std::string& text) -> std::string {
        std::uint64_t v = 0;
        const char* end = text.data() + text.size();
        const auto [p, ec] = std::from_chars(text.data(), end, v);
        // Digits only: no sign, no spaces, no exponent; a number past 2^64 - 1 is out of range
        // like any other.
        const bool digits = !text.empty() && std::all_of(text.begin(), text.end(), [](char c) {
          return c >= '0' && c <= '9';
        });
        if (!digits || p != end || ec != std::errc() || v < min || v > max)
          return fmt::format("{} is not a whole number from {}", quote_for_message(text),
                             whole_range_text(min, max));
        return {};
      },
      "", "whole number");
}

std::string real_range_text(const real_range& r) {
  return fmt::format("{}{}, {}{}", r.min_open ? '(' : '[', r.min, r.max, r.max_open ? ')' : ']');
}

CLI::Validator real_range_check(const real_range& r) {
  return CLI::Validator(
      [r](std::string& text) -> std::string {
        double v = 0.0;
        char* end = nullptr;
        const bool blank = text.empty() || std::isspace(static_cast<unsigned char>(text[0]));
        if (!blank) {
          errno = 0;
          v = std::strtod(text.c_str(), &end);
        }
        const bool number =
            !blank && end == text.c_str() + text.size() && errno != ERANGE && std::isfinite(v);
        const bool inside = number && (r.min_open ? v > r.min : v >= r.min) &&
                            (r.max_open ? v < r.max : v <= r.max);
        if (!inside)
          return fmt::format("{} is not a number in {}", quote_for_message(text),
                             real_range_text(r));
        return {};
      },
      "", "real number");
}

CLI::Option* add_real_option(CLI::App& cmd, const std::string& name, double& value,
                             const std::string& help, const real_range& r) {
  return cmd.add_option(name, value, help + " (in " + real_range_text(r) + ")")
      ->check(real_range_check(r));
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

http_view_options live_view_options(const std::string& text, std::string_view what) {
  // parse_address refuses port 0 (a robot cannot connect to it); a listener may take it.
  const bool any_port = text.size() > 2 && text.compare(text.size() - 2, 2, ":0") == 0;
  auto [host, port] = parse_address(any_port ? text.substr(0, text.size() - 1) + "1" : text, what);
  http_view_options v;
  v.host = std::move(host);
  v.port = any_port ? 0 : port;
  v.assets = view_assets();
  return v;
}

}  // namespace musel::cli
