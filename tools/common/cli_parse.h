// Command-line parsing shared by the CLI11-based programs, so that they all answer alike:
// --help / --version exit 0, a usage error is one line on stderr and exit status 2.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdio>

namespace gth::tools {

// Parses argv into `app`. Returns -1 when the program should go on, otherwise its exit status.
inline int ParseCommandLine(CLI::App& app, int argc, char** argv, const char* program) {
  try {
    app.parse(argc, argv);
    return -1;
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "%s: error: %s (see %s --help)\n", program, e.what(), program);
    return 2;
  }
}

}  // namespace gth::tools
