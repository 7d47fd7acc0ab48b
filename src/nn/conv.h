// Convolutions and resampling of one image (callers loop over frames).
#pragma once

#include "core/tensor.h"

namespace gth::nn {

// --- Channels-last maps [H, W, C] (the DPT heads): oneDNN's direct convolutions run fastest on
// them (its brgemm kernels at 80% or more of the GEMM peak, against 25% for im2col + GEMM on
// [C, H, W] with the column buffer's traffic). Weights stay in PyTorch's layout.

// Each writes into `out`, which the caller allocates with the output's shape (so a head can keep
// its maps in reused scratch memory: fresh pages cost as much as the convolutions on this VM).

// What a convolution does to its result before it is stored, fused into the kernel, and the
// precision of its products.
struct ConvOptions {
  bool accumulate = false;  // out += result (out holds the addend: a residual, in place)
  bool relu = false;        // max(0, .) after bias and accumulation
  // Input and weights rounded to bf16, float32 accumulation, bias, epilogue and output (the DPT
  // heads under --bf16). Needs Bf16MatmulSupported() (nn/linear_bf16.h).
  bool bf16 = false;
};

// Output side of a convolution (kernel k, stride s, padding p) over n inputs, and of a transposed one.
int64_t ConvOutputSize(int64_t n, int64_t k, int stride, int pad);
int64_t ConvTransposeOutputSize(int64_t n, int64_t k, int stride, int pad);

// PyTorch Conv2d on x [H, W, Cin]: w [Cout, Cin, kh, kw], b [Cout] or undefined, zero padding;
// out [ConvOutputSize(H, kh, ...), ConvOutputSize(W, kw, ...), Cout].
void Conv2d(const Tensor& x, const Tensor& w, const Tensor& b, int stride, int pad, const ConvOptions& options,
            Tensor* out);

// Zero padding of each side: a band of rows of a larger map is convolved as part of it when it
// is padded only where it meets the map's edge (and carries its neighbours' rows elsewhere).
struct ConvPadding {
  int top = 0, bottom = 0, sides = 0;
};
// Conv2d with that padding: out [(H + top + bottom - kh) / stride + 1, ConvOutputSize(W, kw,
// stride, sides), Cout].
void Conv2d(const Tensor& x, const Tensor& w, const Tensor& b, int stride, const ConvPadding& pad,
            const ConvOptions& options, Tensor* out);

// PyTorch ConvTranspose2d on x [H, W, Cin]: w [Cin, Cout, kh, kw];
// out [ConvTransposeOutputSize(H, kh, ...), ..., Cout].
void ConvTranspose2d(const Tensor& x, const Tensor& w, const Tensor& b, int stride, int pad, Tensor* out);

// F.interpolate(mode="bilinear", align_corners=True) of x [H, W, C] to out's size [h, w, C]; with
// full_h given, out holds rows [row0, row0 + h) of the resize to full_h rows (a band of it).
void ResizeBilinearAlignCorners(const Tensor& x, Tensor* out, int64_t full_h = -1, int64_t row0 = 0);

// --- Channel-first images [C, H, W] (preprocessing, position embeddings).

// F.interpolate(mode="bicubic", antialias=True, align_corners=False) to (out_h, out_w): PIL-like
// separable cubic (a = -0.5) whose support widens by the scale factor when downsampling.
Tensor ResizeBicubicAntialias(const Tensor& x, int out_h, int out_w);

// F.interpolate(mode="bilinear", antialias=True, align_corners=False) to (out_h, out_w), as
// torchvision's resize(tensor, antialias=True): triangle filter widened by the scale factor when
// downsampling (weights normalised per output), plain bilinear with edge clamping when upsampling.
Tensor ResizeBilinearAntialias(const Tensor& x, int out_h, int out_w);

// F.interpolate(mode="bicubic", antialias=False, align_corners=False, scale_factor=(scale_h,
// scale_w)): output size floor(in * scale); because a scale factor is given, output index i samples
// source (i + 0.5) / scale - 0.5 (not in / out), with the four taps clamped to the input and
// cubic-convolution weights a = -0.75 (original DINOv2's position-embedding resize).
Tensor ResizeBicubicScaleFactor(const Tensor& x, double scale_h, double scale_w);

}  // namespace gth::nn
