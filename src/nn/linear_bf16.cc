#include "nn/linear_bf16.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <dnnl.hpp>
#include <exception>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>
#include <thread>
#include <tuple>
#include <unordered_map>

#include "core/check.h"
#include "core/parallel.h"
#include "core/timer.h"
#include "nn/attention_bf16.h"
#include "nn/dnnl_engine.h"
#include "nn/gemm.h"
#include "nn/workspace.h"

namespace gth::nn {

namespace {

using dnnl::memory;

const char* IsaName(dnnl::cpu_isa isa) {
  switch (isa) {
    case dnnl::cpu_isa::sse41: return "SSE4.1";
    case dnnl::cpu_isa::avx: return "AVX";
    case dnnl::cpu_isa::avx2: return "AVX2";
    case dnnl::cpu_isa::avx2_vnni: return "AVX2 with VNNI";
    case dnnl::cpu_isa::avx512_core: return "AVX-512 (Core)";
    case dnnl::cpu_isa::avx512_core_vnni: return "AVX-512 with VNNI";
    case dnnl::cpu_isa::avx512_core_bf16: return "AVX-512 with BF16";
    case dnnl::cpu_isa::avx512_core_amx: return "AVX-512 with AMX";
    default: return "unknown";
  }
}

}  // namespace

bool Bf16MatmulSupported(std::string* why) {
  static const std::string problem = [] {
    try {
      const memory::desc a({8, 8}, memory::data_type::bf16, memory::format_tag::ab);
      const memory::desc c({8, 8}, memory::data_type::f32, memory::format_tag::ab);
      dnnl::matmul::primitive_desc(dnnl::matmul::desc(a, a, c), DnnlEngine());
      return std::string();
    } catch (const dnnl::error&) {
      return std::string("this CPU lacks AVX-512 (oneDNN's bf16 products need AVX512-BF16 or AVX512-Core; oneDNN "
                         "found ") +
             IsaName(dnnl::get_effective_cpu_isa()) + "): run without --bf16 (float32 is the reference path)";
    }
  }();
  if (why) *why = problem;
  return problem.empty();
}

void RequireBf16Matmul(const std::string& what) {
  std::string why;
  GTH_USER_CHECK(Bf16MatmulSupported(&why)) << what << ": " << why;
}

void ConvertToBf16(const float* src, int64_t n, uint16_t* dst) {
  const bool vector = CpuHasAvx512Bf16();
  ParallelFor(n, 1 << 15, [&](int64_t b, int64_t e) {
    if (vector) return ConvertToBf16Avx512(src + b, e - b, dst + b);
    for (int64_t i = b; i < e; ++i) {
      uint32_t u;
      std::memcpy(&u, &src[i], 4);
      // Round to nearest even; NaN stays NaN.
      const uint32_t r = ((u & 0x7fffffffu) > 0x7f800000u) ? (u | 0x00400000u) : u + 0x7fffu + ((u >> 16) & 1u);
      dst[i] = static_cast<uint16_t>(r >> 16);
    }
  });
}

namespace {

// One primitive per shape, strides, weights layout and epilogue; the operands are passed at run
// time.
struct BlockKey {
  int64_t m, n, k, lda, ldb, ldc;
  bool trans_b, blocked, accumulate, bias;
  float alpha;
  bool operator<(const BlockKey& o) const {
    return std::tie(m, n, k, lda, ldb, ldc, trans_b, blocked, accumulate, bias, alpha) <
           std::tie(o.m, o.n, o.k, o.lda, o.ldb, o.ldc, o.trans_b, o.blocked, o.accumulate, o.bias, o.alpha);
  }
};

struct BlockPrim {
  dnnl::matmul matmul;
  memory::desc a, b, bias, c, scratch;
};

// c = alpha * a b (+ c) + bias with b described by `weights` (plain or blocked, as the key says).
void Matmul(const BlockKey& key, const memory::desc& weights, const uint16_t* a, const uint16_t* b, float* c,
            const float* bias) {
  // Per thread: no lock, and each primitive's scratchpad is the thread's own (user mode).
  thread_local std::map<BlockKey, BlockPrim> cache;
  thread_local std::vector<uint8_t> scratch;
  auto it = cache.find(key);
  if (it == cache.end()) {
    BlockPrim p;
    p.a = memory::desc({key.m, key.k}, memory::data_type::bf16, memory::dims{key.lda, 1});
    p.b = weights;
    p.c = memory::desc({key.m, key.n}, memory::data_type::f32, memory::dims{key.ldc, 1});
    if (key.bias) p.bias = memory::desc({1, key.n}, memory::data_type::f32, memory::dims{key.n, 1});
    dnnl::primitive_attr attr;
    attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
    if (key.alpha != 1.0f) attr.set_output_scales(0, {key.alpha});
    if (key.accumulate) {
      dnnl::post_ops ops;
      ops.append_sum(1.0f);
      attr.set_post_ops(ops);
    }
    const dnnl::matmul::primitive_desc pd(
        key.bias ? dnnl::matmul::desc(p.a, p.b, p.bias, p.c) : dnnl::matmul::desc(p.a, p.b, p.c), attr, DnnlEngine());
    p.scratch = pd.scratchpad_desc();
    p.matmul = dnnl::matmul(pd);
    it = cache.emplace(key, std::move(p)).first;
  }
  const BlockPrim& p = it->second;
  if (scratch.size() < p.scratch.get_size()) scratch.resize(p.scratch.get_size());
  dnnl::stream stream(DnnlEngine());
  std::unordered_map<int, memory> args = {{DNNL_ARG_SRC, memory(p.a, DnnlEngine(), const_cast<uint16_t*>(a))},
                                          {DNNL_ARG_WEIGHTS, memory(p.b, DnnlEngine(), const_cast<uint16_t*>(b))},
                                          {DNNL_ARG_DST, memory(p.c, DnnlEngine(), c)},
                                          {DNNL_ARG_SCRATCHPAD, memory(p.scratch, DnnlEngine(), scratch.data())}};
  if (bias) args.insert({DNNL_ARG_BIAS, memory(p.bias, DnnlEngine(), const_cast<float*>(bias))});
  p.matmul.execute(stream, args);
  stream.wait();
  AddFlops(2 * key.m * key.n * key.k);
}

// c [m, n] (stride ldc) = a [m, k] (row-major) b + bias, b in the blocked layout `weights`.
void MatmulBf16Weights(int64_t m, int64_t n, int64_t k, const uint16_t* a, const memory::desc& weights,
                       const uint16_t* b, float* c, int64_t ldc, const float* bias) {
  Matmul({m, n, k, k, 0, ldc, false, true, false, bias != nullptr, 1.0f}, weights, a, b, c, bias);
}

}  // namespace

void MatmulBf16(bool trans_b, int64_t m, int64_t n, int64_t k, float alpha, const uint16_t* a, int64_t lda,
                const uint16_t* b, int64_t ldb, bool accumulate, float* c, int64_t ldc, const float* bias) {
  if (m == 0 || n == 0) return;
  const memory::desc weights({k, n}, memory::data_type::bf16, trans_b ? memory::dims{1, ldb} : memory::dims{ldb, 1});
  Matmul({m, n, k, lda, ldb, ldc, trans_b, false, accumulate, bias != nullptr, alpha}, weights, a, b, c, bias);
}

namespace {

// The probe of MeasureBf16Rates, on the calling thread's OpenMP settings.
Bf16Rates ProbeBf16Rates() {
  constexpr int64_t m = 512, n = 1024, k = 1024;
  std::vector<float> a(m * k), b(n * k), c32(m * n), c16(m * n);
  uint32_t state = 12345;  // fixed inputs in [-1, 1): the same probe on every run
  for (std::vector<float>* v : {&a, &b}) {
    for (float& x : *v) {
      state = state * 1664525u + 1013904223u;
      x = static_cast<float>(state >> 8) / static_cast<float>(1 << 23) - 1.0f;
    }
  }
  std::vector<uint16_t> ab(a.size()), bb(b.size());
  ConvertToBf16(a.data(), static_cast<int64_t>(a.size()), ab.data());
  ConvertToBf16(b.data(), static_cast<int64_t>(b.size()), bb.data());
  const auto f32 = [&] {
    Gemm(false, true, m, n, k, 1.0f, a.data(), k, b.data(), k, 0.0f, c32.data(), n);
  };
  const auto bf16 = [&] {
    MatmulBf16(true, m, n, k, 1.0f, ab.data(), k, bb.data(), k, false, c16.data(), n);
  };
  // A product takes 2 to 7 ms on one thread, a scheduler slice lost to another process as long:
  // the two alternate, so that both see the same load, for 0.3 s (at least 20 times each), and
  // the best of each is kept.
  f32();
  bf16();
  double f32_best = std::numeric_limits<double>::infinity(), bf16_best = f32_best;
  const Timer total;
  for (int rep = 0; rep < 20 || (total.Seconds() < 0.3 && rep < 1000); ++rep) {
    Timer timer;
    f32();
    f32_best = std::min(f32_best, timer.Seconds());
    timer.Restart();
    bf16();
    bf16_best = std::min(bf16_best, timer.Seconds());
  }
  const double flops = 2.0 * m * n * k;
  Bf16Rates r;
  r.f32_gflops = 1e-9 * flops / f32_best;
  r.bf16_gflops = 1e-9 * flops / bf16_best;
  float scale = 0, error = 0;
  for (size_t i = 0; i < c32.size(); ++i) {
    scale = std::max(scale, std::fabs(c32[i]));
    error = std::max(error, std::fabs(c16[i] - c32[i]));
  }
  r.max_relative_error = scale > 0 ? error / scale : 0;
  return r;
}

}  // namespace

const Bf16Rates& MeasureBf16Rates() {
  // One thread, a thread of its own (its OpenMP setting and its primitive cache go with it): a
  // multi-threaded product waits at its barrier for whichever thread another process holds, and
  // on 2 cores with one other busy process both products measured the same 134 to 138 GFLOP/s
  // (where they are 850 and 325 on both threads of a Zen 5), so --bf16 warned by chance.
  static const Bf16Rates rates = [] {
    Bf16Rates r;
    std::exception_ptr error;
    std::thread probe([&] {
      try {
        SetNumThreads(1);
        r = ProbeBf16Rates();
      } catch (...) {
        error = std::current_exception();
      }
    });
    probe.join();
    if (error) std::rethrow_exception(error);
    return r;
  }();
  return rates;
}

std::string Bf16SlowerWarning(const std::string& what) {
  const Bf16Rates& r = MeasureBf16Rates();
  if (r.bf16_gflops >= r.f32_gflops) return {};
  std::ostringstream out;
  out << std::fixed << std::setprecision(0) << what << ": this CPU runs bf16 products at "
      << r.bf16_gflops << " GFLOP/s against " << r.f32_gflops
      << " in float32 on one thread (oneDNN's " << IsaName(dnnl::get_effective_cpu_isa())
      << " kernels): the run will be slower than without it; it still halves the transformer's "
         "weight memory";
  return out.str();
}

namespace {

// Output features are the matmul's N: blocks of 64 of them, outermost, each holding every input
// feature (oneDNN's choice for bf16 on AVX-512, for every number of rows: checked on oneDNN 2.6
// from 1 to 26,025 rows). Output features [b, e) are then the elements from b * padded_in on.
constexpr int64_t kOutBlock = 64;
constexpr auto kBlockedTag = memory::format_tag::BA16a64b2a;

}  // namespace

LinearBf16::LinearBf16(const Tensor& w, const Tensor& b) : in_(w.dim(1)), out_(w.dim(0)) {
  GTH_CHECK_EQ(w.ndim(), 2);
  if (b.numel()) {
    GTH_CHECK_EQ(b.numel(), out_);
    bias_.assign(b.data(), b.data() + b.numel());
  }
  std::vector<uint16_t> plain(w.numel());
  ConvertToBf16(w.data(), w.numel(), plain.data());
  // W [out, in] row-major is the matmul's [in, out] operand with strides {1, in}.
  dnnl::engine& eng = DnnlEngine();
  const memory::desc user({in_, out_}, memory::data_type::bf16, memory::dims{1, in_});
  const memory::desc a({1, in_}, memory::data_type::bf16, memory::dims{in_, 1});
  const memory::desc c({1, out_}, memory::data_type::f32, memory::dims{out_, 1});
  const memory::desc any({in_, out_}, memory::data_type::bf16, memory::format_tag::any);
  const memory::desc chosen = dnnl::matmul::primitive_desc(dnnl::matmul::desc(a, any, c), eng).weights_desc();
  blocked_ = out_ % kOutBlock == 0 && chosen == memory::desc({in_, out_}, memory::data_type::bf16, kBlockedTag);
  if (!blocked_) {
    weights_ = std::move(plain);
    return;
  }
  padded_in_ = chosen.data.padded_dims[0];
  weights_.resize((chosen.get_size() + 1) / 2);
  dnnl::stream stream(eng);
  memory src(user, eng, plain.data()), dst(chosen, eng, weights_.data());
  dnnl::reorder(src, dst).execute(stream, src, dst);
  stream.wait();
}

void LinearBf16::Forward(const float* x, int64_t rows, int64_t ldx, float* y, int64_t ldy, int64_t out_begin,
                         int64_t out_end) const {
  GTH_CHECK(!empty() && out_begin >= 0 && out_begin < out_end && out_end <= out_);
  if (rows == 0) return;
  // Uninitialised and kept by the thread: a vector would be zeroed on one thread as it grows.
  thread_local Workspace buffer;
  auto* xb = reinterpret_cast<uint16_t*>(buffer.Get(0, (rows * in_ + 1) / 2));
  if (ldx == in_) ConvertToBf16(x, rows * in_, xb);
  else
    for (int64_t r = 0; r < rows; ++r) ConvertToBf16(x + r * ldx, in_, xb + r * in_);
  const float* bias = bias_.empty() ? nullptr : bias_.data() + out_begin;
  if (!blocked_) {
    // y = x W[out_begin:out_end]^T + b: W [out, in] row-major is op(b) = b^T with ldb = in.
    MatmulBf16(true, rows, out_end - out_begin, in_, 1.0f, xb, in_, weights_.data() + out_begin * in_, in_, false, y,
               ldy, bias);
    return;
  }
  GTH_CHECK(out_begin % kOutBlock == 0 && (out_end % kOutBlock == 0 || out_end == out_))
      << "bf16 weights: output features [" << out_begin << ", " << out_end << ") are not on their blocks of "
      << kOutBlock;
  const int64_t n = out_end - out_begin;
  const memory::desc wd({in_, n}, memory::data_type::bf16, kBlockedTag);
  MatmulBf16Weights(rows, n, in_, xb, wd, weights_.data() + out_begin * padded_in_, y, ldy, bias);
}

}  // namespace gth::nn
