// Registration of the CLI's subcommands, grouped by area (one .cpp per group).
#pragma once

#include <functional>
#include <vector>

namespace CLI {
class App;
}

namespace inspire {

// What a parsed subcommand runs; returns the process exit code. Throws InputError for bad input.
using Action = std::function<int()>;

void register_library_commands(CLI::App& app, Action& action);  // index, search
void register_library_group_commands(CLI::App& app, Action& action);  // library merge
void register_eval_commands(CLI::App& app, Action& action);     // eval retrieval|...
void register_demo_commands(CLI::App& app, Action& action);     // generate-library, demo
void register_suggest_commands(CLI::App& app, Action& action);  // suggest
void register_segment_commands(CLI::App& app, Action& action);  // segment, render
void register_serve_commands(CLI::App& app, Action& action);
void register_assemble_commands(CLI::App& app, Action& action);  // assemble

struct DamagedModel;

// Shared flag helpers.
bool stderr_is_terminal();
// One warning line on stderr per model a library passed over for damaged data.
void warn_damaged(const std::vector<DamagedModel>& damaged);

}  // namespace inspire
