// The `inspire` command line (BRIEF.md "Interfaces"): index, search, suggest, serve, eval,
// segment, render, assemble, generate-library, demo.
#pragma once

namespace inspire {

// Parses argv and runs one subcommand. Every user error (bad flag, bad file, bad library)
// prints one line "inspire: error: ..." on stderr and returns non-zero; never throws.
int run_cli(int argc, char** argv);

}  // namespace inspire
