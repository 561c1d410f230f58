#pragma once
// Plumbing shared by the musel subcommands: loading models, printing, exit codes.
// No algorithm lives here; every command is a thin layer over library calls.
#include <CLI/CLI.hpp>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/compose/compose.hpp"
#include "musel/dcm/client.hpp"
#include "musel/dcm/http_view.hpp"
#include "musel/error.hpp"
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
  /// --missing-costs (commands with --costs): what a costs table that leaves transitions out
  /// means; "error" unless given.
  std::string missing_costs = "error";
  /// --strict (commands that write models): a format that would drop χ or costs is an error.
  bool strict = false;
  bool in_place = false;  ///< --in-place
  /// --max-input-size: the largest input file read (musel/io/file_policy.hpp).
  std::uint64_t max_input_size = std::uint64_t{1} << 30;
  /// --max-states of the commands that compose a model (0: the default, what fits in the
  /// memory available; command_compose_options).
  std::size_t max_states = 0;
};

/// Adds --json (and --quiet) to a subcommand.
void add_common_options(CLI::App& cmd, common_options& options);

/// Adds --costs CSV and --missing-costs error|zero|uniform to a subcommand.
void add_costs_options(CLI::App& cmd, std::optional<std::filesystem::path>& costs,
                       common_options& options, const std::string& help);

/// The plant of a model file (composed, χ overrides and costs applied), with the costs of
/// `costs_csv` applied instead of the model's when given. Transitions without a cost are an
/// error, or filled as --missing-costs says, with a warning that counts them.
automaton load_plant(const std::filesystem::path& model_file,
                     const std::optional<std::filesystem::path>& costs_csv,
                     const common_options& options);

/// The same for a model already read (`m.source` names it).
automaton load_plant(model m, const std::optional<std::filesystem::path>& costs_csv,
                     const common_options& options);

/// The plant of a model whose costs the command does not use (supcon, identify).
automaton load_structure(const std::filesystem::path& model_file,
                         const common_options* options = nullptr);

/// Adds --max-states N to a command that composes models.
void add_max_states_option(CLI::App& cmd, common_options& options);

/// The composition options of a command: its --max-states, or what fits in the memory
/// available for a product of `parts` (about bytes_per_state each). `why` receives how the
/// default was chosen, for the error message.
compose_options command_compose_options(const common_options& common,
                                        std::span<const automaton* const> parts, std::string* why);

/// build_plant with the command's --max-states (a located error naming the limit and how far
/// the composition got) and its progress on a terminal unless --quiet.
automaton compose_model(const model& m, missing_costs missing, std::size_t* filled,
                        const common_options* options);

/// Applies the costs CSV `file` to g (replacing its costs) under --missing-costs, with the
/// warning of load_plant.
void apply_costs_file(automaton& g, const std::filesystem::path& file,
                      const common_options& options);

/// Adds --convention (redistribute or selfloop) to a subcommand; another value is a usage
/// error (exit 2), as for every option with a fixed set of values.
CLI::Option* add_convention_option(CLI::App& cmd, std::string& value, const std::string& help);

/// Numeric options. Every one has a range, shown at the end of its --help line ("(1 to
/// 10000000)", "(in (0, 1])") and checked on the text before CLI11 converts it, so that "-1" is
/// not read as 2^64 - 1 nor 1e400 as inf: a value outside, or not a number, is one line and exit
/// 2 ("--missions: '-1' is not a whole number from 1 to 10000000"). docs/cli.md lists them all.
CLI::Validator whole_range(std::uint64_t min, std::uint64_t max);
std::string whole_range_text(std::uint64_t min, std::uint64_t max);

/// The range of a real option: [min, max], either end open.
struct real_range {
  double min;
  double max;
  bool min_open = false;
  bool max_open = false;
};
CLI::Validator real_range_check(const real_range& r);
std::string real_range_text(const real_range& r);

namespace detail {
template <class T>
struct option_value {
  using type = T;
};
template <class T>
struct option_value<std::optional<T>> {
  using type = T;
};
}  // namespace detail

/// Adds an option taking a whole number in [min, max] (T unsigned, or std::optional of it).
template <class T>
CLI::Option* add_whole_option(CLI::App& cmd, const std::string& name, T& value,
                              const std::string& help, std::uint64_t min, std::uint64_t max) {
  using V = typename detail::option_value<T>::type;
  static_assert(std::is_integral_v<V> && std::is_unsigned_v<V>, "whole options are unsigned");
  if (max > std::numeric_limits<V>::max() || min > max)
    throw std::logic_error("add_whole_option: the range does not fit the option's type");
  return cmd.add_option(name, value, help + " (" + whole_range_text(min, max) + ")")
      ->check(whole_range(min, max));
}

/// Adds an option taking a finite real number in the range `r`.
CLI::Option* add_real_option(CLI::App& cmd, const std::string& name, double& value,
                             const std::string& help, const real_range& r);

/// The command's JSON result: kept until the command returns, then printed on stdout (pretty,
/// with a final newline) by main. A command that fails after it gives the failure object
/// instead, with this result under "result" (docs/cli.md, "Errors"), so that stdout holds one
/// JSON object either way.
void print_json(const nlohmann::json& j);

/// The result print_json kept, if any (main takes it).
std::optional<nlohmann::json> take_json_result();

/// `{"ok": false, "error": {"message", "exit_code", and "file", "line", "column" when the
/// error has a location}}`: what --json prints on stdout for a failure (docs/cli.md).
nlohmann::ordered_json failure_json(const std::string& message, int exit_code,
                                    const std::vector<diagnostic>& where = {});

/// "musel: warning: ..." on stderr, unless quiet.
void warn(const common_options& options, const std::string& message);

/// Writes `g` to `file` (format by extension) atomically. What the format drops (χ and costs
/// in .gen) is a warning that names it, or with --strict an error before anything is written.
void write_output(const automaton& g, const std::filesystem::path& file,
                  const common_options& options);

/// Adds the options of a subcommand that writes files: --force (replace a read-only file),
/// --in-place (allow an output that is one of the inputs) and, when it writes models,
/// --strict.
void add_output_options(CLI::App& cmd, common_options& options, bool models = true);

/// The input files of a command: a model, and its costs and another file when given.
std::vector<std::filesystem::path> inputs_of(
    const std::filesystem::path& model, const std::optional<std::filesystem::path>& costs,
    const std::optional<std::filesystem::path>& other = {});

/// A usage_error when `output` is the same file as one of `inputs` (same inode, whatever the
/// path), unless --in-place.
void check_output(const std::optional<std::filesystem::path>& output,
                  const std::vector<std::filesystem::path>& inputs, const common_options& options);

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

/// The live view's options for `--http HOST:PORT` (serve) and `--live HOST:PORT` (paper): the
/// address as parse_address reads it but that port 0 is allowed (a free port, chosen when it
/// binds), and the page's embedded files. A usage_error names `what`.
http_view_options live_view_options(const std::string& text, std::string_view what);

}  // namespace musel::cli
