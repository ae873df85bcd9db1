#include "cli/commands.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <optional>

#include "cli/subcommands.h"
#include "core/error.h"
#include "core/printable.h"

namespace inspire {

int run_cli(int argc, char** argv) {
  CLI::App app{"inspire: data-driven part suggestions for 3D modeling (Chaudhuri & Koltun 2010)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "inspire 0.1");
  // Each subcommand's callback stores what to run; it runs after parsing succeeded.
  Action action;
  register_library_commands(app, action);
  register_library_group_commands(app, action);
  register_eval_commands(app, action);
  register_demo_commands(app, action);
  register_suggest_commands(app, action);
  register_segment_commands(app, action);
  register_serve_commands(app, action);
  register_assemble_commands(app, action);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "inspire: error: %s (see inspire --help)\n", printable(e.what()).c_str());
    return 2;
  }
  try {
    if (!action) {
      std::fprintf(stderr, "inspire: error: no command given (see inspire --help)\n");
      return 2;
    }
    return action();
  } catch (const InputError& e) {
    std::fprintf(stderr, "inspire: error: %s\n", printable(e.what()).c_str());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "inspire: error: internal error: %s\n", printable(e.what()).c_str());
    return 3;
  }
}

}  // namespace inspire
