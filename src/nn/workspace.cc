#include "nn/workspace.h"

#include <cstdlib>
#include <string>

#include "core/check.h"
#include "core/memory.h"

namespace gth::nn {

void Workspace::Free::operator()(float* p) const { std::free(p); }

float* Workspace::Get(int slot, int64_t n) {
  GTH_CHECK(slot >= 0 && n >= 0);
  if (slot >= static_cast<int>(buffers_.size())) {
    buffers_.resize(slot + 1);
    sizes_.resize(slot + 1, 0);
  }
  if (n > sizes_[slot] || !buffers_[slot]) {
    buffers_[slot].reset();
    buffers_[slot].reset(static_cast<float*>(AllocateBuffer(static_cast<size_t>(std::max<int64_t>(n, 16)) * sizeof(float))));
    sizes_[slot] = n;
  }
  return buffers_[slot].get();
}

int64_t Workspace::bytes() const {
  int64_t total = 0;
  for (int64_t s : sizes_) total += s * static_cast<int64_t>(sizeof(float));
  return total;
}

}  // namespace gth::nn
