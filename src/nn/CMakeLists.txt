gth_add_library(NAME gth_nn
  SRCS workspace.cc gemm.cc ops.cc attention.cc attention_bf16.cc rope.cc transformer.cc conv.cc linear_bf16.cc
  PUBLIC_LIBS gth_core
  PRIVATE_LIBS gth_dnnl Eigen3::Eigen)
