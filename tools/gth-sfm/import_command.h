// `gth-sfm import <predictions> --images <dir> -o <out> [options]`: a COLMAP model (sparse/0,
// points.ply, database.db, report.json, report.html; refined with --refine) from VGGT or Pi3
// predictions written by the official PyTorch code (.npz or .safetensors; sfm/import.h).
// Exit codes: 0 success, 1 the import failed (one line on stderr, no output folder), 2 bad
// command line.
#pragma once

// argv[0] is "import" (main() passes its arguments from the subcommand on).
int ImportCommandMain(int argc, char** argv);
