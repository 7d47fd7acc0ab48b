gth_add_library(NAME gth_core
  SRCS check.cc tensor.cc parallel.cc safetensors.cc npy.cc fs.cc geometry.cc interrupt.cc log.cc memory.cc processes.cc svg.cc text_io.cc utf8.cc
  PUBLIC_LIBS OpenMP::OpenMP_CXX Eigen3::Eigen
  PRIVATE_LIBS nlohmann_json::nlohmann_json PkgConfig::LIBZIP)
# MPI is optional: without it every run is one process (core/processes.h).
if(GTH_MPI_FOUND)
  target_link_libraries(gth_core PRIVATE MPI::MPI_C)
  target_compile_definitions(gth_core PRIVATE GTH_HAVE_MPI)
endif()
