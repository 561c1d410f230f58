// musel: the command line. Parses options, calls the library, prints; exit codes are
// 0 success, 1 bad input (or no result), 2 bad usage, 3 the DES control module could not be
// reached or went away (docs/cli.md).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <iostream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "common.hpp"
#include "musel/dcm/link.hpp"
#include "musel/error.hpp"

int main(int argc, char** argv) {
  using namespace musel::cli;
  CLI::App app{"musel: behaviour selection by the language measure of discrete-event models",
               "musel"};
  app.set_version_flag("--version", "musel 0.1.0");
  app.require_subcommand(1);
  app.fallthrough(false);

  register_info(app);
  register_compose(app);
  register_supcon(app);
  register_measure(app);
  register_convert(app);
  register_synthesize(app);
  register_compare(app);
  register_export(app);
  register_identify(app);
  register_serve(app);
  register_adapt_status(app);
#ifdef MUSEL_WITH_ROBOT
  register_simulate(app);
  register_evaluate(app);
  register_paper(app);
  register_robot(app);
#endif

  // CLI11 reports an unknown command as "a subcommand is required": say what is wrong.
  if (argc > 1 && argv[1][0] != '-') {
    std::vector<std::string> known;
    for (const CLI::App* sub : app.get_subcommands({})) known.push_back(sub->get_name());
    if (std::find(known.begin(), known.end(), argv[1]) == known.end()) {
      std::cerr << "musel: unknown command '" << argv[1] << "'"
                << musel::did_you_mean(argv[1], known) << " (see musel --help)\n";
      return bad_usage;
    }
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "musel: " << e.what() << " (see musel --help)\n";
    return bad_usage;
  } catch (const usage_error& e) {
    std::cerr << "musel: " << e.what() << '\n';
    return bad_usage;
  } catch (const musel::parse_error& e) {
    for (const auto& d : e.diagnostics()) std::cerr << "musel: " << d.str() << '\n';
    return bad_input;
  } catch (const musel::model_error& e) {
    std::cerr << "musel: " << e.what() << '\n';
    return bad_input;
  } catch (const musel::dcm_unavailable& e) {
    std::cerr << "musel: " << e.what() << '\n';
    return dcm_lost;
  } catch (const std::bad_alloc&) {
    std::cerr << "musel: out of memory\n";
    return bad_input;
  } catch (const std::exception& e) {
    std::cerr << "musel: " << e.what() << '\n';
    return bad_input;
  }
  return ok;
}
