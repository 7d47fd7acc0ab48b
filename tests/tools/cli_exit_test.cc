// Every program and sub-command answers a bad command line alike: exit status 2, one line on
// stderr, "<command as typed>: error: ... (see <command> --help)", nothing on stdout and nothing
// written. Each is run with (a) an unknown option, (b) a missing required argument (or, where a
// command has none, an option missing its value) and (c) a malformed or out-of-range value.
//
// The inputs named on the command lines do not exist, so a command line that were accepted would
// end in an error about files (status 1), not run; the benchmarks, which read no inputs, run
// under a time limit.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "core/fs.h"
#include "test_util.h"

namespace gth {
namespace {

namespace fs = std::filesystem;

struct BadCommandLine {
  std::string program;  // the binary
  std::string command;  // what the messages must name: the program and its sub-command
  std::string args;     // relative paths: the work folder, which must stay empty
};

std::ostream& operator<<(std::ostream& os, const BadCommandLine& c) {
  return os << c.program << " " << c.args;
}

std::vector<BadCommandLine> Cases() {
  const std::string refine_in = " model --images images -o out";
  const std::string import_in = " predictions.npz --images images -o out";
  const std::string run_in =
      " --config config.json --weights weights.safetensors --inputs inputs.safetensors";
  const std::string study_in = " --scene scene --output-dir out";
  std::vector<BadCommandLine> cases = {
      // gth-sfm, the main command.
      {"gth-sfm", "gth-sfm", "images -o out --bogus"},
      {"gth-sfm", "gth-sfm", "-o out"},
      {"gth-sfm", "gth-sfm", "images -o out --sigma -1"},
      {"gth-sfm", "gth-sfm", "images -o out --k two"},
      {"gth-sfm", "gth-sfm", "images -o out --refine --refine-radial sometimes"},
      {"gth-sfm", "gth-sfm", "images -o out --refine --refine-no-radial"},  // the old spelling
      {"gth-sfm", "gth-sfm", "images -o out --l-sample 30"},  // past VGGT's 24 global layers
      {"gth-sfm", "gth-sfm", "images -o out --memory-fraction 1.5"},
      // A main-command option does not go with a sub-command.
      {"gth-sfm", "gth-sfm doctor", "--k 3 doctor"},
      // gth-sfm doctor: no required argument.
      {"gth-sfm", "gth-sfm doctor", "doctor --bogus"},
      {"gth-sfm", "gth-sfm doctor", "doctor --cache"},
      {"gth-sfm", "gth-sfm doctor", "doctor --verify=maybe"},
      // gth-sfm refine and gth-refine: one command.
      {"gth-sfm", "gth-sfm refine", "refine" + refine_in + " --bogus"},
      {"gth-sfm", "gth-sfm refine", "refine model -o out"},
      {"gth-sfm", "gth-sfm refine", "refine" + refine_in + " --prior-rotation-deg -1"},
      {"gth-refine", "gth-refine", refine_in + " --bogus"},
      {"gth-refine", "gth-refine", "model -o out"},
      {"gth-refine", "gth-refine", "--images images -o out"},
      {"gth-refine", "gth-refine", refine_in + " --prior-focal nan"},
      {"gth-refine", "gth-refine", refine_in + " --max-features 0"},
      {"gth-refine", "gth-refine", refine_in + " --threads -2"},
      {"gth-refine", "gth-refine", refine_in + " --camera sometimes"},
      {"gth-refine", "gth-refine", refine_in + " --radial sometimes"},
      {"gth-refine", "gth-refine", refine_in + " --loss square"},
      {"gth-refine", "gth-refine", refine_in + " --shared-intrinsics"},  // the old spelling
      // gth-sfm import.
      {"gth-sfm", "gth-sfm import", "import" + import_in + " --bogus"},
      {"gth-sfm", "gth-sfm import", "import predictions.npz -o out"},
      {"gth-sfm", "gth-sfm import", "import" + import_in + " --target-size 500"},
      {"gth-sfm", "gth-sfm import", "import" + import_in + " --conf-percentile 100"},
      // gth-compare.
      {"gth-compare", "gth-compare", "images -o out --bogus"},
      {"gth-compare", "gth-compare", "-o out"},
      {"gth-compare", "gth-compare", "images"},
      {"gth-compare", "gth-compare", "images -o out --threads two"},
      {"gth-compare", "gth-compare", "images -o out --threads 0"},
      {"gth-compare", "gth-compare", "images -o out --matcher fuzzy"},
      {"gth-compare", "gth-compare", "images -o out --stage-timeout -5"},
      // gth-eval and its commands.
      {"gth-eval", "gth-eval", "--bogus"},
      {"gth-eval", "gth-eval", ""},
      {"gth-eval", "gth-eval", "frobnicate --gt gt --pred pred --json out.json"},
      {"gth-eval", "gth-eval poses", "poses --gt gt --pred pred --json out.json --bogus"},
      {"gth-eval", "gth-eval poses", "poses --gt gt --json out.json"},
      {"gth-eval", "gth-eval poses", "poses --gt gt --pred pred --json out.json --rpe-delta 0"},
      {"gth-eval", "gth-eval poses", "poses --gt gt --pred pred --json out.json --dataset kitti"},
      {"gth-eval", "gth-eval poses", "poses --gt gt --pred pred --json out.json --knn 5"},
      {"gth-eval", "gth-eval points", "points --gt gt --pred pred --json out.json --bogus"},
      {"gth-eval", "gth-eval points", "points --pred pred --json out.json"},
      {"gth-eval", "gth-eval points", "points --gt gt --pred pred --json out.json --knn x"},
      {"gth-eval", "gth-eval points", "points --gt gt --pred pred --json out.json --crop -1"},
      {"gth-eval", "gth-eval depth", "depth --gt gt --pred pred --json out.json --bogus"},
      {"gth-eval", "gth-eval depth", "depth --gt gt --json out.json"},
      {"gth-eval", "gth-eval depth", "depth --gt gt --pred pred --json out.json --max-depth -1"},
      {"gth-eval", "gth-eval depth", "depth --gt gt --pred pred --json out.json --align none"},
      {"gth-eval", "gth-eval depth", "depth --gt a --gt b --pred pred --json out.json"},
      // gth-run.
      {"gth-run", "gth-run", run_in + " --output out.safetensors --bogus"},
      {"gth-run", "gth-run", "--config config.json --weights weights.safetensors --output o.st"},
      {"gth-run", "gth-run", run_in + " --output out.safetensors --threads -2"},
      // gth-descriptor-study.
      {"gth-descriptor-study", "gth-descriptor-study",
       study_in + " --scenes-config scenes.json --bogus"},
      {"gth-descriptor-study", "gth-descriptor-study", study_in},
      {"gth-descriptor-study", "gth-descriptor-study", study_in + " --scenes-config s.json --k 0"},
      // gth-synth.
      {"gth-synth", "gth-synth", "-o out --bogus"},
      {"gth-synth", "gth-synth", "--frames 20"},
      {"gth-synth", "gth-synth", "-o out --frames 9"},
      {"gth-synth", "gth-synth", "-o out --frames 5001"},
      {"gth-synth", "gth-synth", "-o out --trajectory spiral"},
      {"gth-synth", "gth-synth", "-o out --width 0"},
      {"gth-synth", "gth-synth", "-o out --focal -3"},
      {"gth-synth", "gth-synth", "-o out --seed x"},
      // gth-bench and its benchmarks, which have no required argument.
      // The program's own options go before the benchmark, whose name the message then includes
      // (the parse has chosen it when the values are checked).
      {"gth-bench", "gth-bench gemm", "--bogus gemm"},
      {"gth-bench", "gth-bench", ""},
      {"gth-bench", "gth-bench gemm", "--threads x gemm"},
      {"gth-bench", "gth-bench gemm", "gemm --bogus"},
      {"gth-bench", "gth-bench gemm", "gemm 5"},              // takes no argument at all
      {"gth-bench", "gth-bench vggt", "vggt --retain-disk"},  // the old spelling
      {"gth-bench", "gth-bench vggt", "vggt --retain swap"},
  };
  for (const char* bench : {"vggt", "global-block", "dpt", "pi3", "megaloc"}) {
    const std::string b = bench;
    cases.push_back({"gth-bench", "gth-bench " + b, b + " --bogus"});
    cases.push_back({"gth-bench", "gth-bench " + b, b + " --frames"});
    cases.push_back({"gth-bench", "gth-bench " + b, b + " --frames 0"});
  }
  cases.push_back({"gth-bench", "gth-bench attention", "attention --bogus"});
  cases.push_back({"gth-bench", "gth-bench attention", "attention --keys"});
  cases.push_back({"gth-bench", "gth-bench attention", "attention --queries 0"});
  return cases;
}

size_t CountLines(const std::string& s) {
  size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

class CliExit : public ::testing::TestWithParam<BadCommandLine> {};

TEST_P(CliExit, ExitsWithTwoAndOneLineAndWritesNothing) {
  const BadCommandLine& c = GetParam();
  TempDirectory tmp("cli_exit");
  const fs::path work = tmp.path() / "work";
  fs::create_directories(work);
  const std::string err = (tmp.path() / "stderr").string();
  const std::string out = (tmp.path() / "stdout").string();
  // An empty weights cache outside the work folder: gth-sfm never looks in the user's.
  const std::string command = "(cd '" + work.string() + "' && GTH_WEIGHTS='" +
                              (tmp.path() / "cache").string() + "' timeout 120 " +
                              testing::BinPath(c.program) + " " + c.args + " 2>'" + err + "' >'" +
                              out + "')";
  EXPECT_EQ(testing::RunCommand(command), 2) << c;
  const std::string message = ReadTextFile(err);
  EXPECT_EQ(CountLines(message), 1u) << c << "\n" << message;
  EXPECT_EQ(message.rfind(c.command + ": error: ", 0), 0u) << c << "\n" << message;
  EXPECT_NE(message.find("(see " + c.command + " --help)\n"), std::string::npos) << c << "\n"
                                                                                 << message;
  EXPECT_EQ(ReadTextFile(out), "") << c;
  EXPECT_TRUE(fs::is_empty(work)) << c;
  EXPECT_FALSE(fs::exists(tmp.path() / "cache")) << c;
}

INSTANTIATE_TEST_SUITE_P(EveryProgram, CliExit, ::testing::ValuesIn(Cases()));

// The other side of the rule: errors about files and data exit with 1 (one line, naming the
// command), the command line being fine.
TEST(CliExit, MissingInputsExitWithOne) {
  TempDirectory tmp("cli_exit");
  const std::string none = (tmp.path() / "none").string();
  const std::string out = (tmp.path() / "out").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"gth-refine", none + " --images " + none + " -o " + out},
      {"gth-sfm refine", "refine " + none + " --images " + none + " -o " + out},
      {"gth-sfm import", "import " + none + ".npz --images " + none + " -o " + out},
      {"gth-compare", none + " -o " + out},
      {"gth-eval", "poses --gt " + none + " --pred " + none},
      {"gth-run",
       "--config " + none + " --weights " + none + " --inputs " + none + " --output " + out},
      {"gth-descriptor-study", "--scene " + none + " --scenes-config " + none},
  };
  for (const auto& [command, args] : cases) {
    const std::string program = command.substr(0, command.find(' '));
    std::string log;
    EXPECT_EQ(testing::RunCommand(testing::BinPath(program) + " " + args, &log), 1) << command;
    EXPECT_EQ(CountLines(log), 1u) << command << "\n" << log;
    EXPECT_EQ(log.rfind(command + ": error: ", 0), 0u) << command << "\n" << log;
    EXPECT_FALSE(fs::exists(out)) << command;
  }
}

}  // namespace
}  // namespace gth
