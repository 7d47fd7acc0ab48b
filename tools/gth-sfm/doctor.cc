#include "doctor.h"

#include <dnnl.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "core/check.h"
#include "core/log.h"
#include "core/memory.h"
#include "core/parallel.h"
#include "sfm/weights_cache.h"

namespace fs = std::filesystem;

namespace {

constexpr const char* kNeededPath = "vggt-1b/model.safetensors";
constexpr const char* kExampleImages = "data/examples/templeSparseRing/images";

std::string Env(const char* name) {
  const char* v = std::getenv(name);
  return v ? std::string(v) : std::string();
}

// The value of the first "<key><tabs or spaces>: <value>" line of /proc/cpuinfo.
std::string CpuInfoField(const std::string& key) {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);) {
    if (line.compare(0, key.size(), key) != 0) continue;
    const size_t colon = line.find_first_not_of(" \t", key.size());
    if (colon == std::string::npos || line[colon] != ':') continue;
    const size_t value = line.find_first_not_of(' ', colon + 1);
    return value == std::string::npos ? std::string() : line.substr(value);
  }
  return "";
}

std::set<std::string> CpuFlags() {
  std::istringstream words(CpuInfoField("flags"));
  std::set<std::string> flags;
  for (std::string w; words >> w;) flags.insert(w);
  return flags;
}

// The instruction-set extensions this binary was compiled to use (the compiler's own macros, set
// by -march=<GTH_ARCH>: the build machine's CPU by default), as /proc/cpuinfo names them.
std::vector<std::string> CompiledFeatures() {
  std::vector<std::string> f;
#ifdef __AVX2__
  f.push_back("avx2");
#endif
#ifdef __FMA__
  f.push_back("fma");
#endif
#ifdef __F16C__
  f.push_back("f16c");
#endif
#ifdef __AVX512F__
  f.push_back("avx512f");
#endif
#ifdef __AVX512BW__
  f.push_back("avx512bw");
#endif
#ifdef __AVX512VL__
  f.push_back("avx512vl");
#endif
#ifdef __AVX512BF16__
  f.push_back("avx512_bf16");
#endif
  return f;
}

const char* IsaName(dnnl_cpu_isa_t isa) {
  switch (isa) {
    case dnnl_cpu_isa_sse41:
      return "sse4.1";
    case dnnl_cpu_isa_avx:
      return "avx";
    case dnnl_cpu_isa_avx2:
      return "avx2";
    case dnnl_cpu_isa_avx2_vnni:
      return "avx2_vnni";
    case dnnl_cpu_isa_avx512_mic:
      return "avx512_mic";
    case dnnl_cpu_isa_avx512_mic_4ops:
      return "avx512_mic_4ops";
    case dnnl_cpu_isa_avx512_core:
      return "avx512_core";
    case dnnl_cpu_isa_avx512_core_vnni:
      return "avx512_core_vnni";
    case dnnl_cpu_isa_avx512_core_bf16:
      return "avx512_core_bf16";
    case dnnl_cpu_isa_avx512_core_amx:
      return "avx512_core_amx";
    default:
      return "default";
  }
}

const char* RuntimeName(unsigned runtime) {
  switch (runtime) {
    case DNNL_RUNTIME_OMP:
      return "OpenMP";
    case DNNL_RUNTIME_TBB:
      return "TBB";
    case DNNL_RUNTIME_SEQ:
      return "sequential";
    case DNNL_RUNTIME_THREADPOOL:
      return "threadpool";
    default:
      return "other";
  }
}

// Full path of `program` on $PATH, or "".
std::string FindOnPath(const std::string& program) {
  std::istringstream dirs(Env("PATH"));
  for (std::string dir; std::getline(dirs, dir, ':');) {
    const std::string p = (dir.empty() ? std::string(".") : dir) + "/" + program;
    if (::access(p.c_str(), X_OK) == 0 && fs::is_regular_file(p)) return p;
  }
  return "";
}

// First non-empty line a command prints (stdout and stderr).
std::string FirstLine(const std::string& command) {
  std::FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return "";
  char buf[512];
  std::string first;
  while (std::fgets(buf, sizeof(buf), pipe)) {
    std::string line(buf);
    while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
    if (first.empty() && line.find_first_not_of(" \t") != std::string::npos) first = line;
  }
  ::pclose(pipe);
  return first;
}

std::string Purpose(const gth::sfm::WeightsEntry& e) {
  if (e.path == kNeededPath) return "needed by gth-sfm";
  if (e.path.find("config.json") != std::string::npos) return "optional: gth-sfm --config";
  if (e.model == "megaloc")
    return "optional: gth-sfm --descriptors megaloc --descriptor-weights FILE";
  if (e.model == "pi3") return "optional: the Pi3 model";
  return "optional";
}

struct Doctor {
  std::vector<std::string> needed_fixes;    // something the main command needs
  std::vector<std::string> optional_fixes;  // nice to have

  void Line(const std::string& label, const std::string& text) {
    std::printf("%-12s %s\n", label.c_str(), text.c_str());
  }

  void Cpu() {
    const std::set<std::string> flags = CpuFlags();
    const std::string model = CpuInfoField("model name");
    Line("CPU", (model.empty() ? std::string("unknown model") : model) + ", " +
                    std::to_string(sysconf(_SC_NPROCESSORS_ONLN)) + " online CPUs");
    std::string have;
    for (const char* f : {"avx2", "fma", "avx512f", "avx512_bf16"})
      have += std::string(have.empty() ? "" : ", ") + f + (flags.count(f) ? " yes" : " no");
    Line("  features", have);
    std::string compiled, lacking;
    for (const std::string& f : CompiledFeatures()) {
      compiled += (compiled.empty() ? "" : " ") + f;
      if (!flags.count(f)) lacking += (lacking.empty() ? "" : " ") + f;
    }
    if (compiled.empty()) compiled = "none beyond the baseline x86-64 set";
    Line("  build uses", compiled + (lacking.empty() ? "" : "; this CPU LACKS: " + lacking));
    if (!lacking.empty())
      needed_fixes.push_back("this build uses CPU instructions this machine lacks (" + lacking +
                             "): rebuild here (cmake -B build && cmake --build build), or "
                             "configure with -DGTH_ARCH=x86-64-v3 (any AVX2 CPU) or -DGTH_ARCH=portable");
  }

  void Threads() {
    gth::SetNumThreads(0);  // what gth-sfm uses by default (--threads 0)
    const std::string omp = Env("OMP_NUM_THREADS");
    Line("threads", std::to_string(gth::NumThreads()) +
                        " (gth-sfm --threads N changes it; OMP_NUM_THREADS " +
                        (omp.empty() ? std::string("unset") : "= " + omp) + ")");
  }

  void Gemm() {
    const dnnl_version_t* v = dnnl_version();
    char buf[160];
    std::snprintf(buf, sizeof(buf), "oneDNN %d.%d.%d (CPU runtime %s), kernels for %s", v->major,
                  v->minor, v->patch, RuntimeName(v->cpu_runtime),
                  IsaName(dnnl_get_effective_cpu_isa()));
    Line("GEMM", buf);
    const std::string core = Env("OPENBLAS_CORETYPE");
    Line("OpenBLAS",
         "OPENBLAS_CORETYPE " + (core.empty() ? std::string("unset") : "= " + core) +
             " (only Eigen/Ceres may use OpenBLAS; the GEMM is oneDNN's and ignores it)");
    const int64_t avail = gth::AvailableMemoryBytes();
    Line("memory",
         avail > 0 ? gth::sfm::FormatBytes(avail) + " available" : std::string("unknown"));
  }

  void Weights(const gth::sfm::WeightsSetup& setup, bool verify) {
    Line("weights",
         "cache " + setup.cache_dir +
             (setup.cache_from_env ? " (from GTH_WEIGHTS)" : " (default; GTH_WEIGHTS moves it)"));
    std::vector<gth::sfm::WeightsEntry> entries;
    try {
      entries = gth::sfm::ReadWeightsManifest(setup.manifest);
      Line("", "manifest " + setup.manifest);
    } catch (const gth::Error& e) {
      Line("", std::string("manifest: ") + e.what() + " (only the file's presence can be checked)");
      optional_fixes.push_back(
          "the weights manifest: set GTH_WEIGHTS_MANIFEST to tools/weights-manifest.tsv of the "
          "repository");
    }
    bool listed = false;
    for (const auto& e : entries) listed = listed || e.path == kNeededPath;
    if (!listed) {
      gth::sfm::WeightsEntry vggt;
      vggt.model = "vggt";
      vggt.path = kNeededPath;
      entries.insert(entries.begin(), vggt);
    }
    size_t width = 0;
    for (const auto& e : entries) width = std::max(width, e.path.size());
    for (const auto& e : entries) {
      std::unique_ptr<gth::Progress> progress;
      gth::sfm::HashProgress report;
      if (verify) {
        report = [&](int64_t done, int64_t total) {
          if (!progress)
            progress =
                std::make_unique<gth::Progress>("sha256 " + e.path + ", MB", total / 1000000);
          progress->Update(done / 1000000);
        };
      }
      const gth::sfm::WeightsCheck c =
          gth::sfm::CheckCachedWeights(e, setup.cache_dir, verify, report);
      if (progress) progress->Finish();
      const bool needed = e.path == kNeededPath;
      std::printf("  %-*s  %s\n", static_cast<int>(width), e.path.c_str(), c.Describe().c_str());
      if (c.Usable()) continue;
      const std::string fix = gth::sfm::FetchCommand(setup, e.model) +
                              (c.state == gth::sfm::WeightsState::kWrongSize ||
                                       c.state == gth::sfm::WeightsState::kHashMismatch
                                   ? " --force"
                                   : "");
      const std::string item = e.path + " (" + Purpose(e) + "): " + fix;
      (needed ? needed_fixes : optional_fixes).push_back(item);
    }
    if (!verify)
      Line("", "sizes checked only; 'gth-sfm doctor --verify' also computes each file's sha256");
  }

  void Programs(const std::string& root) {
    const std::string colmap = FindOnPath("colmap");
    if (colmap.empty()) {
      Line("COLMAP", "not found on PATH (optional: the tests and gth-eval use it)");
      optional_fixes.push_back("COLMAP (optional): sudo apt-get install colmap");
    } else {
      const std::string version = FirstLine("'" + colmap + "' -h");
      Line("COLMAP",
           colmap + ": " +
               (version.empty() ? std::string("(no version line from colmap -h)") : version));
    }
    const std::string curl = FindOnPath("curl"), wget = FindOnPath("wget"),
                      sha = FindOnPath("sha256sum");
    Line("download", (curl.empty() ? std::string("curl missing") : "curl " + curl) + ", " +
                         (wget.empty() ? std::string("wget missing") : "wget " + wget) + ", " +
                         (sha.empty() ? std::string("sha256sum missing") : "sha256sum " + sha));
    if (curl.empty() && wget.empty())
      optional_fixes.push_back(
          "a downloader for tools/download-weights.sh: sudo apt-get install curl");
    const fs::path images = fs::path(root) / kExampleImages;
    std::error_code ec;
    int n = 0;
    if (fs::is_directory(images, ec))
      for (const auto& entry : fs::directory_iterator(images, ec))
        n += entry.path().extension() == ".png";
    Line("example", n > 0 ? images.string() + ": " + std::to_string(n) + " images"
                          : images.string() + ": not found (only in a clone of the repository)");
  }
};

}  // namespace

void AddDoctorCommand(CLI::App* app, DoctorCommand* cmd) {
  app->description(
      "What gth-sfm finds on this machine, and what is missing (exit status 0: ready)");
  app->add_flag("--verify", cmd->verify,
                "Also compute each weight file's SHA-256 (reads every file: 5 to 10 s per GB)");
  app->add_option("--cache", cmd->cache,
                  "The weights cache (default: $GTH_WEIGHTS, else ~/.cache/gth-sfm)");
  app->add_option(
      "--manifest", cmd->manifest,
      "The weights manifest (default: $GTH_WEIGHTS_MANIFEST, else tools/weights-manifest.tsv)");
}

int RunDoctor(const DoctorCommand& cmd) {
  try {
    gth::sfm::WeightsSetup setup = gth::sfm::DefaultWeightsSetup(GTH_SOURCE_DIR);
    if (!cmd.cache.empty()) {
      setup.cache_dir = cmd.cache;
      setup.cache_from_env = true;  // the fetch command must name it
    }
    if (!cmd.manifest.empty()) {
      setup.manifest = cmd.manifest;
      setup.manifest_from_env = true;
    }
    std::printf("gth-sfm %s doctor (source %s)\n", GTH_VERSION, GTH_SOURCE_DIR);
    Doctor d;
    d.Cpu();
    d.Threads();
    d.Gemm();
    d.Weights(setup, cmd.verify);
    d.Programs(GTH_SOURCE_DIR);
    if (!d.needed_fixes.empty()) {
      std::printf("missing for the main command:\n");
      for (const auto& f : d.needed_fixes) std::printf("  %s\n", f.c_str());
    }
    if (!d.optional_fixes.empty()) {
      std::printf("optional:\n");
      for (const auto& f : d.optional_fixes) std::printf("  %s\n", f.c_str());
    }
    std::printf("%s\n", d.needed_fixes.empty()
                            ? "ready: gth-sfm has what it needs"
                            : "NOT READY: fix the items under 'missing for the main command'");
    return d.needed_fixes.empty() ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gth-sfm doctor: error: %s\n", e.what());
    return 1;
  }
}
