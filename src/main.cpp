// inspire: command-line entry point; see cli/commands.h.
#include "cli/commands.h"

int main(int argc, char** argv) { return inspire::run_cli(argc, argv); }
