// Command-line parsing shared by every program, so that they all answer alike: --help / --version
// exit 0, a usage error is one line on stderr, "<command>: error: <what> (see <command> --help)",
// and exit status 2; errors about files and data are the programs' own (exit status 1).
//
// Sub-commands are CLI11 sub-commands of the program's App; a usage error names the command as the
// user typed it ("gth-sfm refine: error: ...").
#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>

namespace gth::tools {

// The program and the sub-commands the parse selected, as typed: "gth-sfm refine".
inline std::string CommandName(const CLI::App& app, const std::string& program) {
  std::string name = program;
  for (const CLI::App* a = &app; !a->get_subcommands().empty();) {
    a = a->get_subcommands().front();
    name += " " + a->get_name();
  }
  return name;
}

// Parses argv into `app`. Returns -1 when the program should go on, otherwise its exit status.
inline int ParseCommandLine(CLI::App& app, int argc, char** argv, const std::string& program) {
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
    // The sub-command is known even when its own arguments failed: CLI11 records it as selected
    // before it parses them.
    const std::string name = CommandName(app, program);
    std::fprintf(stderr, "%s: error: %s (see %s --help)\n", name.c_str(), e.what(), name.c_str());
    return 2;
  }
}

// One sub-command must be given. CLI11's require_subcommand(1) is checked before the unknown
// arguments, so `gth-eval frobnicate` would only hear "A subcommand is required"; checked after
// them (in the final callback), the word typed is named, and a missing command names the choices.
inline void RequireOneSubcommand(CLI::App& app) {
  app.require_subcommand(0, 1);
  app.callback([&app] {
    if (!app.get_subcommands().empty()) return;
    std::string names;
    for (const CLI::App* sub : app.get_subcommands({}))
      names += (names.empty() ? "" : ", ") + sub->get_name();
    throw CLI::RequiredError("a command (" + names + ")");
  });
}

// Value checks with messages that say what is expected ("--k: must be a positive integer, not
// '0'"). CLI11 2.1's PositiveNumber and NonNegativeNumber are ranges up to DBL_MAX, which they
// print in full (300 digits), and let NaN through.
inline CLI::Validator IntegerCheck(std::function<bool(long long)> ok,
                                   const std::string& what,
                                   const std::string& name) {
  return CLI::Validator(
      [ok, what](std::string& v) {
        try {
          size_t used = 0;
          const long long n = std::stoll(v, &used);
          if (used == v.size() && ok(n)) return std::string();
        } catch (const std::exception&) {
        }
        return "must be " + what + ", not '" + v + "'";
      },
      name);
}
// Finite numbers only: inf and nan are never meant.
inline CLI::Validator NumberCheck(std::function<bool(double)> ok,
                                  const std::string& what,
                                  const std::string& name) {
  return CLI::Validator(
      [ok, what](std::string& v) {
        try {
          size_t used = 0;
          const double x = std::stod(v, &used);
          if (used == v.size() && std::isfinite(x) && ok(x)) return std::string();
        } catch (const std::exception&) {
        }
        return "must be " + what + ", not '" + v + "'";
      },
      name);
}

inline const CLI::Validator kPositiveInteger =
    IntegerCheck([](long long n) { return n > 0; }, "a positive integer", "POSITIVE");
inline const CLI::Validator kNonNegativeInteger =
    IntegerCheck([](long long n) { return n >= 0; }, "a non-negative integer", "NON_NEGATIVE");
// An image side the networks take: whole 14-pixel patches.
inline const CLI::Validator kPatchMultiple =
    IntegerCheck([](long long n) { return n > 0 && n % 14 == 0; },
                 "a positive multiple of 14",
                 "MULTIPLE_OF_14");
inline const CLI::Validator kPositiveNumber =
    NumberCheck([](double x) { return x > 0; }, "a positive number", "POSITIVE");
inline const CLI::Validator kNonNegativeNumber =
    NumberCheck([](double x) { return x >= 0; }, "a non-negative number", "NON_NEGATIVE");

}  // namespace gth::tools
