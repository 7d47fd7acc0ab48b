#include "core/processes.h"

#include <algorithm>
#include <cstdlib>

#include "core/check.h"

#ifdef GTH_HAVE_MPI
// The C API only (Open MPI and MPICH would pull in their deprecated C++ bindings).
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace gth {

Processes& Processes::World() {
  static Processes world;
  return world;
}

bool MpiBuilt() {
#ifdef GTH_HAVE_MPI
  return true;
#else
  return false;
#endif
}

#ifdef GTH_HAVE_MPI

namespace {

// Open MPI's, PMIx's and Slurm's (srun) variables for the ranks they start.
bool StartedByLauncher() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_SIZE", "PMI_RANK"})
    if (std::getenv(name)) return true;
  return false;
}

void Finalize() {
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized) MPI_Finalize();
}

}  // namespace

void InitProcesses(int* argc, char*** argv) {
  if (!StartedByLauncher()) return;
  int provided = 0;
  // Only the main thread calls MPI (the worker threads are OpenMP's and our signal thread).
  MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
  Processes& w = Processes::World();
  MPI_Comm_rank(MPI_COMM_WORLD, &w.rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &w.size_);
  std::atexit(Finalize);
}

void Processes::Broadcast(void* data, int64_t bytes) const {
  if (size_ == 1) return;
  constexpr int64_t kChunk = int64_t{1} << 30;
  for (int64_t off = 0; off < bytes; off += kChunk)
    MPI_Bcast(static_cast<char*>(data) + off, static_cast<int>(std::min(kChunk, bytes - off)), MPI_BYTE, 0,
              MPI_COMM_WORLD);
}

bool Processes::Any(bool flag) const {
  if (size_ == 1) return flag;
  int in = flag ? 1 : 0, out = 0;
  MPI_Allreduce(&in, &out, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  return out != 0;
}

void Processes::Barrier() const {
  if (size_ > 1) MPI_Barrier(MPI_COMM_WORLD);
}

void Processes::Abort(int code) const {
  if (size_ > 1) MPI_Abort(MPI_COMM_WORLD, code);
  std::_Exit(code);
}

#else

void InitProcesses(int*, char***) {}
void Processes::Broadcast(void*, int64_t) const {}
bool Processes::Any(bool flag) const { return flag; }
void Processes::Barrier() const {}
void Processes::Abort(int code) const { std::_Exit(code); }

#endif

void Processes::Broadcast(std::string* text) const {
  if (size_ == 1) return;
  int64_t n = static_cast<int64_t>(text->size());
  Broadcast(&n, sizeof(n));
  text->resize(static_cast<size_t>(n));
  Broadcast(text->data(), n);
}

}  // namespace gth
