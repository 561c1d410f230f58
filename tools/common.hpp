#pragma once
// Plumbing shared by the musel subcommands: loading models, printing, exit codes.
// No algorithm lives here; every command is a thin layer over library calls.
#include <CLI/CLI.hpp>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/compose/compose.hpp"
#include "musel/dcm/client.hpp"
#include "musel/io/model_file.hpp"

namespace musel::cli {

/// Documented exit codes (docs/cli.md).
enum exit_code : int { ok = 0, bad_input = 1, bad_usage = 2, dcm_lost = 3 };

/// Thrown by commands for a wrong combination of options (exit code 2).
class usage_error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Options every command shares.
struct common_options {
  bool json = false;
  bool quiet = false;
  /// --max-states of the commands that compose a model (0: the default, what fits in the
  /// memory available; see default_max_states).
  std::size_t max_states = 0;
};

/// Adds --json (and --quiet) to a subcommand.
void add_common_options(CLI::App& cmd, common_options& options);

/// The plant of a model file (composed, χ overrides and costs applied), with the costs of
/// `costs_csv` applied on top when given.
automaton load_plant(const std::filesystem::path& model_file,
                     const std::optional<std::filesystem::path>& costs_csv = {},
                     const common_options* common = nullptr);

/// build_plant with the command's --max-states (a located error naming the limit and how
/// far the composition got) and its progress on a terminal.
automaton plant_of(const model& m, const std::filesystem::path& model_file,
                   const common_options* common);

/// Adds --max-states N to a command that composes models.
void add_max_states_option(CLI::App& cmd, common_options& options);

/// The composition options of a command: its --max-states, or what fits in the memory
/// available for a product of `parts` (about bytes_per_state each); progress on a terminal
/// unless --quiet. `why` receives how the default was chosen, for the error message.
compose_options command_compose_options(const common_options& common,
                                        std::span<const automaton* const> parts, std::string* why);

/// Adds --convention (redistribute or selfloop) to a subcommand; another value is a usage
/// error (exit 2), as for every option with a fixed set of values.
CLI::Option* add_convention_option(CLI::App& cmd, std::string& value, const std::string& help);

/// Prints one JSON object on stdout (pretty, with a final newline).
void print_json(const nlohmann::json& j);

/// "musel: warning: ..." on stderr, unless quiet.
void warn(const common_options& options, const std::string& message);

/// Writes `g` to `file` (format by extension) atomically.
void write_output(const automaton& g, const std::filesystem::path& file);

/// A value formatted for tables: shortest round-trip representation.
std::string number(double v);

/// The token a client sends to a DCM started with --auth: the first line of `file` when given
/// (usage_error if it cannot be read or is empty), else $MUSEL_TOKEN, else "" (none). Never on
/// the command line itself, where `ps` would show it.
std::string client_token(const std::optional<std::filesystem::path>& file);

/// A DCM client's TLS options: --tls-ca FILE [--tls-cert FILE --tls-key FILE]
/// [--tls-server-name NAME].
struct tls_client_args {
  std::optional<std::filesystem::path> ca;
  std::optional<std::filesystem::path> cert;
  std::optional<std::filesystem::path> key;
  std::string server_name;
};
void add_tls_client_options(CLI::App& cmd, tls_client_args& args);
/// The link's TLS options (none without --tls-ca); usage_error for --tls-cert without --tls-key
/// and the like, or any of them without --tls-ca.
std::optional<tcp_link_tls> client_tls(const tls_client_args& args);

/// "host:port" (IPv6 literals in brackets: "[::1]:5000"); a usage_error names `what` (the
/// option or argument) otherwise.
std::pair<std::string, std::uint16_t> parse_address(const std::string& text, std::string_view what);

}  // namespace musel::cli
