#include "common.hpp"

#include <fmt/format.h>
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

}  // namespace musel::cli
