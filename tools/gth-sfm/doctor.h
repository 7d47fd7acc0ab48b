// `gth-sfm doctor [--verify] [--cache DIR] [--manifest FILE]`: prints what gth-sfm finds on this
// machine (CPU features the build uses, threads, the GEMM library, weights in the cache and whether
// they pass the manifest's checks, the COLMAP binary, the downloader, the example scene) and what
// is missing, each with the command that fixes it.
// Exit codes: 0 everything the main command needs is there, 1 something it needs is missing or
// wrong, 2 bad command line.
#pragma once

#include <string>

namespace CLI {
class App;
}

struct DoctorCommand {
  bool verify = false;
  std::string cache, manifest;
};

// Adds the sub-command's description and options to `app`, writing into *cmd.
void AddDoctorCommand(CLI::App* app, DoctorCommand* cmd);
// Runs a parsed command; returns the exit status (0 ready, 1 not ready or an error).
int RunDoctor(const DoctorCommand& cmd);
