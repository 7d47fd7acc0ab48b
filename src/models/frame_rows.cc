#include "models/frame_rows.h"

#include <cstring>

#include "core/check.h"

namespace gth::models {

Tensor FrameOf(const Tensor& batch, int64_t i) {
  if (batch.numel() == 0) return Tensor();
  Tensor out = Tensor::Empty(Shape(batch.shape().begin() + 1, batch.shape().end()));
  std::memcpy(out.data(), batch.data() + i * out.numel(), sizeof(float) * out.numel());
  return out;
}

void ScatterFrame(const Tensor& part, Tensor* whole, int64_t f, int64_t frames) {
  if (part.numel() == 0) return;
  if (whole->numel() == 0) {
    Shape shape{frames};
    shape.insert(shape.end(), part.shape().begin(), part.shape().end());
    *whole = Tensor::Empty(shape);
  }
  GTH_CHECK(whole->numel() == frames * part.numel() && f >= 0 && f < frames);
  std::memcpy(whole->data() + f * part.numel(), part.data(), sizeof(float) * part.numel());
}

int64_t TotalBytes(const std::vector<Tensor>& tensors) {
  int64_t bytes = 0;
  for (const Tensor& t : tensors) bytes += t.numel() * static_cast<int64_t>(sizeof(float));
  return bytes;
}

Tensor GatherFrames(const Tensor& all, const std::vector<int>& frames) {
  const int64_t per = all.numel() / all.dim(0);
  Shape shape = all.shape();
  shape[0] = static_cast<int64_t>(frames.size());
  Tensor out = Tensor::Empty(shape);
  for (size_t i = 0; i < frames.size(); ++i) {
    GTH_CHECK(frames[i] >= 0 && frames[i] < all.dim(0));
    std::memcpy(out.data() + i * per, all.data() + frames[i] * per, sizeof(float) * per);
  }
  return out;
}

}  // namespace gth::models
