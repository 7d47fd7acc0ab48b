gth_add_library(NAME gth_core
  SRCS check.cc tensor.cc parallel.cc safetensors.cc fs.cc geometry.cc interrupt.cc log.cc memory.cc svg.cc utf8.cc
  PUBLIC_LIBS OpenMP::OpenMP_CXX Eigen3::Eigen
  PRIVATE_LIBS nlohmann_json::nlohmann_json)
