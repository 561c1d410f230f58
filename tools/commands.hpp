#pragma once
// One function per subcommand; each adds itself to the app with its options and callback.
#include <CLI/CLI.hpp>

namespace musel::cli {

void register_info(CLI::App& app);
void register_compose(CLI::App& app);
void register_supcon(CLI::App& app);
void register_measure(CLI::App& app);
void register_convert(CLI::App& app);
void register_generate(CLI::App& app);
void register_synthesize(CLI::App& app);
void register_compare(CLI::App& app);
void register_export(CLI::App& app);
void register_identify(CLI::App& app);
void register_simulate(CLI::App& app);
void register_evaluate(CLI::App& app);
void register_paper(CLI::App& app);
void register_serve(CLI::App& app);
void register_adapt_status(CLI::App& app);
void register_robot(CLI::App& app);

}  // namespace musel::cli
