#include "core/tensor.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "core/check.h"
#include "core/memory.h"

namespace gth {

std::string ShapeToString(const Shape& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i) s += ", ";
    s += std::to_string(shape[i]);
  }
  return s + "]";
}

int64_t ShapeNumel(const Shape& shape) {
  int64_t n = 1;
  for (int64_t d : shape) {
    GTH_CHECK_GE(d, 0) << "negative dimension in " << ShapeToString(shape);
    n *= d;
  }
  return n;
}

namespace {
// Aligned buffers (core/memory.h) so SIMD kernels can use aligned loads on tensor starts.
std::shared_ptr<void> Allocate(int64_t numel) {
  return std::shared_ptr<void>(AllocateBuffer(static_cast<size_t>(numel) * sizeof(float)), [](void* q) { std::free(q); });
}
}  // namespace

Tensor Tensor::Empty(Shape shape) {
  Tensor t;
  t.numel_ = ShapeNumel(shape);
  t.shape_ = std::move(shape);
  t.storage_ = Allocate(t.numel_);
  t.data_ = static_cast<float*>(t.storage_.get());
  return t;
}

Tensor::Tensor(Shape shape) {
  *this = Empty(std::move(shape));
  std::memset(data_, 0, sizeof(float) * numel_);
}

Tensor Tensor::View(float* data, Shape shape, std::shared_ptr<void> owner) {
  Tensor t;
  t.numel_ = ShapeNumel(shape);
  t.shape_ = std::move(shape);
  t.storage_ = std::move(owner);
  t.data_ = data;
  return t;
}

Tensor Tensor::Full(Shape shape, float value) {
  Tensor t = Empty(std::move(shape));
  t.Fill(value);
  return t;
}

int64_t Tensor::dim(int i) const {
  int n = ndim();
  if (i < 0) i += n;
  GTH_CHECK(i >= 0 && i < n) << "dim " << i << " of a tensor of shape " << ShapeToString(shape_);
  return shape_[i];
}

Tensor Tensor::Reshape(Shape shape) const {
  int infer = -1;
  int64_t known = 1;
  for (size_t i = 0; i < shape.size(); ++i) {
    if (shape[i] == -1) {
      GTH_CHECK_EQ(infer, -1) << "two -1 in reshape";
      infer = static_cast<int>(i);
    } else {
      known *= shape[i];
    }
  }
  if (infer >= 0) {
    GTH_CHECK(known > 0 && numel_ % known == 0) << "cannot reshape " << ShapeToString(shape_);
    shape[infer] = numel_ / known;
  }
  GTH_CHECK_EQ(ShapeNumel(shape), numel_)
      << "reshape " << ShapeToString(shape_) << " -> " << ShapeToString(shape);
  Tensor t = *this;
  t.shape_ = std::move(shape);
  return t;
}

Tensor Tensor::Narrow0(int64_t begin, int64_t end) const {
  GTH_CHECK(ndim() >= 1 && begin >= 0 && begin <= end && end <= shape_[0])
      << "narrow [" << begin << ", " << end << ") of " << ShapeToString(shape_);
  Tensor t = *this;
  int64_t row = shape_[0] ? numel_ / shape_[0] : 0;
  t.shape_[0] = end - begin;
  t.numel_ = row * (end - begin);
  t.data_ = data_ + begin * row;
  return t;
}

Tensor Tensor::Clone() const {
  Tensor t = Empty(shape_);
  if (numel_) std::memcpy(t.data_, data_, sizeof(float) * numel_);
  return t;
}

void Tensor::Fill(float value) { std::fill(data_, data_ + numel_, value); }

Difference Compare(const Tensor& ours, const Tensor& ref) {
  GTH_CHECK(ours.shape() == ref.shape())
      << ShapeToString(ours.shape()) << " vs " << ShapeToString(ref.shape());
  Difference d;
  for (int64_t i = 0; i < ref.numel(); ++i) {
    double diff = std::fabs(static_cast<double>(ours[i]) - ref[i]);
    if (!(diff <= d.max_abs_diff)) d.max_abs_diff = std::isnan(diff) ? INFINITY : diff;
    d.max_abs_ref = std::max(d.max_abs_ref, std::fabs(static_cast<double>(ref[i])));
  }
  return d;
}

}  // namespace gth
