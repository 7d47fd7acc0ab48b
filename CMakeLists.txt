cmake_minimum_required(VERSION 3.22)
project(gth_sfm VERSION 0.1.0 LANGUAGES C CXX)

# One library per layer, bottom up (links enforce the layering):
#   gth_core (tensors, threads, files) -> gth_nn (ops, GEMM) -> gth_hunt (token selection)
#   -> gth_models (VGGT, Pi3, MegaLoc) ; gth_image (decoding, preprocessing)
#   -> gth_colmap (colmap_plugin/) -> gth_sfm (pipeline, BA) -> gth_eval -> tools/
option(GTH_TESTS "Build the unit tests" ON)
option(GTH_NATIVE "Compile for the build machine's CPU (-march=native)" ON)
option(GTH_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(GTH_ASAN "Build with AddressSanitizer and UBSan" OFF)
option(GTH_TSAN "Build with ThreadSanitizer (clang; OpenMP through libomp and its Archer tool)" OFF)
option(GTH_WERROR "Treat warnings as errors" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)

include(cmake/GthHelpers.cmake)
gth_configure_compiler()

find_package(OpenMP REQUIRED)
# oneDNN: Debian's CMake package config demands OpenCL (its GPU runtime), which we do not use,
# so locate the CPU library and header directly.
find_library(DNNL_LIBRARY NAMES dnnl REQUIRED)
find_path(DNNL_INCLUDE_DIR NAMES dnnl.h REQUIRED)
add_library(gth_dnnl INTERFACE)
target_link_libraries(gth_dnnl INTERFACE ${DNNL_LIBRARY})
target_include_directories(gth_dnnl INTERFACE ${DNNL_INCLUDE_DIR})
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs features2d flann)
find_package(Ceres REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(JPEG REQUIRED)  # libjpeg itself, to see the corruption warnings OpenCV hides
find_package(CLI11 2.1 REQUIRED)
if(GTH_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
endif()

add_subdirectory(src)
add_subdirectory(colmap_plugin)
add_subdirectory(tools)
if(GTH_TESTS)
  add_subdirectory(tests)
endif()
