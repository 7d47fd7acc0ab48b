// `gth-sfm import <predictions> --images <dir> -o <out> [options]`: a COLMAP model (sparse/0,
// points.ply, database.db, report.json, report.html; refined with --refine) from VGGT or Pi3
// predictions written by the official PyTorch code (.npz or .safetensors; sfm/import.h).
// Exit codes: 0 success, 1 the import failed (one line on stderr, no output folder), 2 bad
// command line.
#pragma once

#include <string>

#include "sfm/import.h"
#include "shared_flags.h"

struct ImportCommand {
  gth::sfm::ImportOptions options;
  gth::tools::SharedFlags shared_flags;
  std::string network = "auto", mode = "auto";
};

// Adds the sub-command's description, arguments and options to `app`, writing into *cmd (which
// must outlive the parse).
void AddImportCommand(CLI::App* app, ImportCommand* cmd);
// Runs a parsed command; returns the exit status (0 success, 1 error, the message on stderr).
int RunImport(ImportCommand& cmd);
