// The processes of one run: one (the default), or the ranks of an MPI job when the binary was
// built with MPI (GTH_HAVE_MPI) and started by an MPI launcher (mpirun, srun). Everything a
// multi-process run exchanges goes through here, so the rest of the code never includes mpi.h.
#pragma once

#include <cstdint>
#include <string>

namespace gth {

class Processes {
 public:
  // This process's view; one rank until InitProcesses found a launcher.
  static Processes& World();

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool is_root() const { return rank_ == 0; }

  // Root's bytes to every rank (in chunks below MPI's int counts). `data` holds `bytes` on all.
  void Broadcast(void* data, int64_t bytes) const;
  // Root's string to every rank (resized on the others).
  void Broadcast(std::string* text) const;
  // Whether any rank passed true.
  bool Any(bool flag) const;
  void Barrier() const;
  // Stops every rank of the job (after this rank printed its error); a single process exits.
  [[noreturn]] void Abort(int code) const;

 private:
  friend void InitProcesses(int* argc, char*** argv);
  int rank_ = 0;
  int size_ = 1;
};

// Whether this binary can run as an MPI job (built with MPI).
bool MpiBuilt();
// Joins the MPI job when the process was started by an MPI launcher (its environment says so);
// otherwise (and without MPI) a no-op. Finalizes at exit.
void InitProcesses(int* argc, char*** argv);

}  // namespace gth
