// The one oneDNN CPU engine of the process (its primitives run on the OpenMP threads).
#pragma once

#include <dnnl.hpp>

namespace gth::nn {

dnnl::engine& DnnlEngine();

}  // namespace gth::nn
