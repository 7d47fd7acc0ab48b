#include "nn/conv.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <unordered_map>
#include <vector>

#include "core/check.h"
#include "core/parallel.h"
#include "nn/dnnl_engine.h"
#include "nn/gemm.h"
#include "nn/linear_bf16.h"
#include "nn/workspace.h"

namespace gth::nn {

namespace {

using dnnl::memory;
using Tag = memory::format_tag;
constexpr auto kF32 = memory::data_type::f32;

// Runs a convolution or deconvolution primitive whose weights the user holds in `user_weights`'
// layout: the weights are reordered into the kernel's blocked layout on every call (a few MB,
// against tens of milliseconds of compute; caching them by address could outlive a model).
template <typename PrimitiveDesc, typename Primitive>
void Execute(const PrimitiveDesc& pd, const Tensor& x, const Tensor& w, Tag user_weights, const Tensor& b,
             Tensor* out) {
  dnnl::engine& eng = DnnlEngine();
  dnnl::stream stream(eng);
  // The blocked weights and a bf16 kernel's rounded input live in buffers the thread keeps,
  // uninitialised: a vector would be zeroed, on one thread, whenever it is made or grown.
  thread_local Workspace buffers;
  void* src = const_cast<float*>(x.data());
  if (pd.src_desc().data_type() == memory::data_type::bf16) {
    auto* x_bf16 = reinterpret_cast<uint16_t*>(buffers.Get(0, (x.numel() + 1) / 2));
    ConvertToBf16(x.data(), x.numel(), x_bf16);
    src = x_bf16;
  }
  // Logical dims stay (O, I, kh, kw); the tag says how the user's array is laid out.
  const memory::desc user_wd(pd.weights_desc().dims(), kF32, user_weights);
  memory user_w(user_wd, eng, const_cast<float*>(w.data()));
  memory kernel_w = user_w;
  if (pd.weights_desc() != user_wd) {
    float* blocked = buffers.Get(1, static_cast<int64_t>((pd.weights_desc().get_size() + sizeof(float) - 1) / sizeof(float)));
    kernel_w = memory(pd.weights_desc(), eng, blocked);
    dnnl::reorder(user_w, kernel_w).execute(stream, user_w, kernel_w);
  }
  std::unordered_map<int, memory> args = {{DNNL_ARG_SRC, memory(pd.src_desc(), eng, src)},
                                          {DNNL_ARG_WEIGHTS, kernel_w},
                                          {DNNL_ARG_DST, memory(pd.dst_desc(), eng, out->data())}};
  if (b.numel()) args.insert({DNNL_ARG_BIAS, memory(pd.bias_desc(), eng, const_cast<float*>(b.data()))});
  Primitive(pd).execute(stream, args);
  stream.wait();
}

// [1, C, H, W] in channels-last memory.
memory::desc Nhwc(int64_t c, int64_t h, int64_t w, memory::data_type type = kF32) {
  return memory::desc({1, c, h, w}, type, Tag::nhwc);
}

// A zero descriptor tells oneDNN there is no bias.
memory::desc BiasDesc(const Tensor& b) { return b.numel() ? memory::desc({b.numel()}, kF32, Tag::x) : memory::desc(); }

void CheckMap(const Tensor& t, const Shape& shape, const char* what) {
  GTH_CHECK(t.shape() == shape) << what << " is " << ShapeToString(t.shape()) << ", expected "
                                << ShapeToString(shape);
}

}  // namespace

int64_t ConvOutputSize(int64_t n, int64_t k, int stride, int pad) { return (n + 2 * pad - k) / stride + 1; }
int64_t ConvTransposeOutputSize(int64_t n, int64_t k, int stride, int pad) { return (n - 1) * stride - 2 * pad + k; }

void Conv2d(const Tensor& x, const Tensor& w, const Tensor& b, int stride, int pad, const ConvOptions& options,
            Tensor* out) {
  Conv2d(x, w, b, stride, ConvPadding{pad, pad, pad}, options, out);
}

void Conv2d(const Tensor& x, const Tensor& w, const Tensor& b, int stride, const ConvPadding& pad,
            const ConvOptions& options, Tensor* out) {
  GTH_CHECK(x.ndim() == 3 && w.ndim() == 4) << ShapeToString(x.shape()) << " * " << ShapeToString(w.shape());
  const int64_t h = x.dim(0), wd = x.dim(1), cin = x.dim(2);
  const int64_t cout = w.dim(0), kh = w.dim(2), kw = w.dim(3);
  GTH_CHECK_EQ(w.dim(1), cin);
  GTH_CHECK(stride >= 1 && pad.top >= 0 && pad.bottom >= 0 && pad.sides >= 0);
  const int64_t ho = (h + pad.top + pad.bottom - kh) / stride + 1, wo = ConvOutputSize(wd, kw, stride, pad.sides);
  GTH_CHECK(ho > 0 && wo > 0) << "conv output would be empty";
  if (b.numel()) GTH_CHECK_EQ(b.numel(), cout);
  CheckMap(*out, {ho, wo, cout}, "conv output");
  GTH_CHECK(out->data() != x.data()) << "conv output cannot be its input";
  dnnl::post_ops ops;
  if (options.accumulate) ops.append_sum(1.0f);
  if (options.relu) ops.append_eltwise(1.0f, dnnl::algorithm::eltwise_relu, 0.0f, 0.0f);
  dnnl::primitive_attr attr;
  attr.set_post_ops(ops);
  if (options.bf16) RequireBf16Matmul("bf16 convolution");
  const auto type = options.bf16 ? memory::data_type::bf16 : kF32;
  const memory::desc wdesc({cout, cin, kh, kw}, type, Tag::any);
  const memory::dims strides{stride, stride}, padding{pad.top, pad.sides};
  // The right/bottom padding that makes the output exactly (ho, wo).
  const memory::dims padding_r{(ho - 1) * stride + kh - h - pad.top, (wo - 1) * stride + kw - wd - pad.sides};
  const auto kind = dnnl::prop_kind::forward_inference;
  const auto alg = dnnl::algorithm::convolution_direct;
  const dnnl::convolution_forward::desc desc(kind, alg, Nhwc(cin, h, wd, type), wdesc, BiasDesc(b),
                                             Nhwc(cout, ho, wo), strides, padding, padding_r);
  const dnnl::convolution_forward::primitive_desc pd(desc, attr, DnnlEngine());
  Execute<dnnl::convolution_forward::primitive_desc, dnnl::convolution_forward>(pd, x, w, Tag::oihw, b, out);
  AddFlops(2 * cout * cin * kh * kw * ho * wo);
}

void ConvTranspose2d(const Tensor& x, const Tensor& w, const Tensor& b, int stride, int pad, Tensor* out) {
  GTH_CHECK(x.ndim() == 3 && w.ndim() == 4);
  const int64_t h = x.dim(0), wd = x.dim(1), cin = x.dim(2);
  GTH_CHECK_EQ(w.dim(0), cin);
  const int64_t cout = w.dim(1), kh = w.dim(2), kw = w.dim(3);
  GTH_CHECK(stride >= 1 && pad >= 0);
  const int64_t ho = ConvTransposeOutputSize(h, kh, stride, pad), wo = ConvTransposeOutputSize(wd, kw, stride, pad);
  GTH_CHECK(ho > 0 && wo > 0);
  if (b.numel()) GTH_CHECK_EQ(b.numel(), cout);
  CheckMap(*out, {ho, wo, cout}, "transposed conv output");
  const memory::desc wdesc({cout, cin, kh, kw}, kF32, Tag::any);
  const memory::dims strides{stride, stride}, padding{pad, pad};
  const auto kind = dnnl::prop_kind::forward_inference;
  const auto alg = dnnl::algorithm::deconvolution_direct;
  const dnnl::deconvolution_forward::desc desc(kind, alg, Nhwc(cin, h, wd), wdesc, BiasDesc(b), Nhwc(cout, ho, wo),
                                               strides, padding, padding);
  const dnnl::deconvolution_forward::primitive_desc pd(desc, DnnlEngine());
  // PyTorch keeps a transposed convolution's weights [Cin, Cout, kh, kw]: oneDNN's iohw.
  Execute<dnnl::deconvolution_forward::primitive_desc, dnnl::deconvolution_forward>(pd, x, w, Tag::iohw, b, out);
  AddFlops(2 * cout * cin * kh * kw * h * wd);
}

void ResizeBilinearAlignCorners(const Tensor& x, Tensor* out, int64_t full_h, int64_t row0) {
  GTH_CHECK(x.ndim() == 3 && out->ndim() == 3 && out->dim(2) == x.dim(2))
      << ShapeToString(x.shape()) << " -> " << ShapeToString(out->shape());
  const int64_t h = x.dim(0), w = x.dim(1), c = x.dim(2), out_h = out->dim(0), out_w = out->dim(1);
  if (full_h < 0) full_h = out_h;
  GTH_CHECK(out_h > 0 && out_w > 0 && out->data() != x.data());
  GTH_CHECK(row0 >= 0 && row0 + out_h <= full_h) << "rows " << row0 << ".." << row0 + out_h << " of " << full_h;
  // Float arithmetic as PyTorch's CPU kernel: source = dst * (in - 1) / (out - 1).
  const float sy = full_h > 1 ? static_cast<float>(h - 1) / (full_h - 1) : 0.0f;
  const float sx = out_w > 1 ? static_cast<float>(w - 1) / (out_w - 1) : 0.0f;
  std::vector<int64_t> x0(out_w), x1(out_w);
  std::vector<float> lx(out_w);
  for (int64_t j = 0; j < out_w; ++j) {
    float src = sx * j;
    x0[j] = std::min<int64_t>(static_cast<int64_t>(src), w - 1);
    x1[j] = x0[j] + (x0[j] < w - 1 ? 1 : 0);
    lx[j] = src - x0[j];
  }
  const float* xp = x.data();
  float* op = out->data();
  ParallelFor(out_h, 1, [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      const float src = sy * (row0 + i);
      const int64_t y0 = std::min<int64_t>(static_cast<int64_t>(src), h - 1);
      const int64_t y1 = y0 + (y0 < h - 1 ? 1 : 0);
      const float ly = src - y0, hy = 1.0f - ly;
      for (int64_t j = 0; j < out_w; ++j) {
        const float hx = 1.0f - lx[j], wx = lx[j];
        const float* a0 = xp + (y0 * w + x0[j]) * c;
        const float* a1 = xp + (y0 * w + x1[j]) * c;
        const float* b0 = xp + (y1 * w + x0[j]) * c;
        const float* b1 = xp + (y1 * w + x1[j]) * c;
        float* dst = op + (i * out_w + j) * c;
        for (int64_t ch = 0; ch < c; ++ch) dst[ch] = hy * (hx * a0[ch] + wx * a1[ch]) + ly * (hx * b0[ch] + wx * b1[ch]);
      }
    }
  });
}

namespace {

// Keys cubic convolution kernel with parameter a (PIL and antialiased torch use -0.5, torch's plain
// bicubic -0.75).
double Cubic(double x, double a) {
  x = std::fabs(x);
  if (x < 1) return ((a + 2) * x - (a + 3)) * x * x + 1;
  if (x < 2) return (((x - 5) * x + 8) * x - 4) * a;
  return 0;
}
double CubicAntialias(double x) { return Cubic(x, -0.5); }
double Triangle(double x) {
  x = std::fabs(x);
  return x < 1 ? 1 - x : 0;
}

// Taps of one output index along an axis: first input index and normalised weights.
struct Taps {
  std::vector<int64_t> start;
  std::vector<std::vector<float>> weights;
};

// PIL / torch antialias taps: the kernel (support `filter_support` at scale 1) is stretched by
// max(in / out, 1) and its weights normalised to sum 1.
Taps AntialiasTaps(int64_t in, int64_t out, double (*filter)(double), double filter_support) {
  Taps t;
  const double scale = static_cast<double>(in) / out;
  const double support = filter_support * std::max(scale, 1.0);
  const double inv = 1.0 / std::max(scale, 1.0);
  for (int64_t i = 0; i < out; ++i) {
    const double center = scale * (i + 0.5);
    const int64_t lo = std::max<int64_t>(static_cast<int64_t>(std::floor(center - support + 0.5)), 0);
    const int64_t hi = std::min<int64_t>(static_cast<int64_t>(std::floor(center + support + 0.5)), in);
    std::vector<float> w;
    double total = 0;
    std::vector<double> raw;
    for (int64_t j = lo; j < hi; ++j) {
      raw.push_back(filter((j - center + 0.5) * inv));
      total += raw.back();
    }
    for (double r : raw) w.push_back(static_cast<float>(total != 0 ? r / total : 0));
    t.start.push_back(lo);
    t.weights.push_back(std::move(w));
  }
  return t;
}

// torch's plain bicubic (antialias=False, align_corners=False) with a given scale factor s:
// source coordinate (i + 0.5) / s - 0.5 (float, as the CPU kernel), four taps i0 - 1 .. i0 + 2
// clamped to the input, a = -0.75. Clamped taps are merged so each output has one contiguous
// range.
Taps ScaledBicubicTaps(int64_t in, int64_t out, double scale_factor) {
  Taps t;
  const float inv = static_cast<float>(1.0 / scale_factor);
  for (int64_t i = 0; i < out; ++i) {
    const float src = inv * (static_cast<float>(i) + 0.5f) - 0.5f;
    const int64_t i0 = static_cast<int64_t>(std::floor(src));
    const double frac = static_cast<double>(src) - static_cast<double>(i0);
    const int64_t lo = std::clamp<int64_t>(i0 - 1, 0, in - 1);
    const int64_t hi = std::clamp<int64_t>(i0 + 2, 0, in - 1);
    std::vector<float> w(hi - lo + 1, 0.0f);
    for (int k = -1; k <= 2; ++k) {
      const int64_t j = std::clamp<int64_t>(i0 + k, 0, in - 1);
      w[j - lo] += static_cast<float>(Cubic(frac - k, -0.75));
    }
    t.start.push_back(lo);
    t.weights.push_back(std::move(w));
  }
  return t;
}

// Separable resampling of x [C, H, W] with per-axis taps: horizontal pass, then vertical.
Tensor ResizeSeparable(const Tensor& x, const Taps& tx, const Taps& ty) {
  const int64_t c = x.dim(0), h = x.dim(1), w = x.dim(2);
  const int out_w = static_cast<int>(tx.start.size()), out_h = static_cast<int>(ty.start.size());
  Tensor mid = Tensor::Empty({c, h, out_w});
  const float* xp = x.data();
  float* mp = mid.data();
  ParallelFor(c * h, 16, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const float* src = xp + r * w;
      for (int j = 0; j < out_w; ++j) {
        float acc = 0;
        const auto& wt = tx.weights[j];
        for (size_t k = 0; k < wt.size(); ++k) acc += wt[k] * src[tx.start[j] + k];
        mp[r * out_w + j] = acc;
      }
    }
  });
  Tensor out = Tensor::Empty({c, out_h, out_w});
  float* op = out.data();
  ParallelFor(c * out_h, 16, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const int64_t ch = r / out_h, i = r % out_h;
      const auto& wt = ty.weights[i];
      float* dst = op + r * out_w;
      std::fill(dst, dst + out_w, 0.0f);
      for (size_t k = 0; k < wt.size(); ++k) {
        const float* src = mp + (ch * h + ty.start[i] + k) * out_w;
        for (int j = 0; j < out_w; ++j) dst[j] += wt[k] * src[j];
      }
    }
  });
  return out;
}

}  // namespace

Tensor ResizeBicubicAntialias(const Tensor& x, int out_h, int out_w) {
  GTH_CHECK(x.ndim() == 3 && out_h > 0 && out_w > 0);
  return ResizeSeparable(x, AntialiasTaps(x.dim(2), out_w, CubicAntialias, 2.0),
                         AntialiasTaps(x.dim(1), out_h, CubicAntialias, 2.0));
}

Tensor ResizeBilinearAntialias(const Tensor& x, int out_h, int out_w) {
  GTH_CHECK(x.ndim() == 3 && out_h > 0 && out_w > 0);
  return ResizeSeparable(x, AntialiasTaps(x.dim(2), out_w, Triangle, 1.0),
                         AntialiasTaps(x.dim(1), out_h, Triangle, 1.0));
}

Tensor ResizeBicubicScaleFactor(const Tensor& x, double scale_h, double scale_w) {
  GTH_CHECK(x.ndim() == 3 && scale_h > 0 && scale_w > 0);
  const int64_t out_h = static_cast<int64_t>(std::floor(x.dim(1) * scale_h));
  const int64_t out_w = static_cast<int64_t>(std::floor(x.dim(2) * scale_w));
  GTH_CHECK(out_h > 0 && out_w > 0) << "scale factors " << scale_h << ", " << scale_w << " on "
                                    << ShapeToString(x.shape());
  return ResizeSeparable(x, ScaledBicubicTaps(x.dim(2), out_w, scale_w),
                         ScaledBicubicTaps(x.dim(1), out_h, scale_h));
}

}  // namespace gth::nn
