// musel: the command line. Parses options, calls the library, prints; exit codes are
// 0 success, 1 bad input (or no result), 2 bad usage, 3 the DES control module could not be
// reached or went away (docs/cli.md).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <iostream>
#include <string>
#include <string_view>
#include <vector>

#include "commands.hpp"
#include "common.hpp"
#include "musel/dcm/link.hpp"
#include "musel/error.hpp"
#include "musel/io/file_policy.hpp"

int main(int argc, char** argv) {
  using namespace musel::cli;
  // A write interrupted by SIGINT or SIGTERM leaves no temporary file behind (musel serve
  // takes both signals itself, with sigtimedwait, before any write).
  musel::remove_temporaries_on_signals();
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
  register_generate(app);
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
      std::cerr << "musel: unknown command '" << musel::printable(argv[1]) << "'"
                << musel::did_you_mean(argv[1], known) << " (see musel --help)\n";
      return bad_usage;
    }
  }

  // --json: a failure is one JSON object on stdout too (docs/cli.md, "Errors"), beside the
  // line on stderr. Asked for when the command has --json and it is among the arguments.
  bool json = false;
  if (argc > 1 && argv[1][0] != '-') {
    const CLI::App* sub = app.get_subcommand(argv[1]);  // known: checked above
    if (sub->get_option_no_throw("--json"))
      for (int i = 2; i < argc && std::string_view(argv[i]) != "--"; ++i)
        json = json || std::string_view(argv[i]) == "--json";
  }
  auto fail = [&](int code, const std::string& message,
                  const std::vector<musel::diagnostic>& where = {},
                  const std::string& hint = "") -> int {
    if (where.empty())
      std::cerr << "musel: " << musel::printable(message) << hint << '\n';
    else
      for (const auto& d : where) std::cerr << "musel: " << musel::printable(d.str()) << '\n';
    if (json) {
      nlohmann::ordered_json j = failure_json(message, code, where);
      if (auto result = take_json_result())
        j["result"] = nlohmann::ordered_json::parse(
            result->dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
      std::cout << j.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) << '\n';
    }
    return code;
  };

  try {
    app.parse(argc, argv);
    if (auto result = take_json_result()) std::cout << result->dump(2) << '\n';
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    return fail(bad_usage, e.what(), {}, " (see musel --help)");
  } catch (const usage_error& e) {
    return fail(bad_usage, e.what());
  } catch (const musel::parse_error& e) {
    return fail(bad_input, e.what(), e.diagnostics());
  } catch (const musel::model_error& e) {
    return fail(bad_input, e.what());
  } catch (const musel::dcm_unavailable& e) {
    return fail(dcm_lost, e.what());
  } catch (const std::bad_alloc&) {
    return fail(bad_input, "out of memory");
  } catch (const std::exception& e) {
    return fail(bad_input, e.what());
  }
  return ok;
}
