// gth-refine: bundle-adjustment refinement of a COLMAP model (see refine_command.h).
#include <CLI/CLI.hpp>
#include <utility>

#include "../common/cli_parse.h"
#include "core/interrupt.h"
#include "refine_command.h"

int main(int argc, char** argv) {
  constexpr const char* kProgram = "gth-refine";
  gth::InstallInterruptHandler(kProgram);
  CLI::App app{"", kProgram};
  gth::refine::RefineCommand command;
  gth::refine::AddRefineCommand(&app, &command);
  if (const int rc = gth::tools::ParseCommandLine(app, argc, argv, kProgram); rc >= 0) return rc;
  return gth::refine::RunRefineCommand(std::move(command), kProgram);
}
