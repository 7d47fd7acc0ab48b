# gth_eval: metrics against ground truth (poses, point clouds, video depth), benchmark dataset
# readers, and the COLMAP comparison behind gth-compare.

# FLANN (libflann-dev): the C++ API is header templates plus libflann_cpp; its serialisation
# headers include lz4.h. Located directly because flann.pc drags in HDF5 and MPI.
find_path(FLANN_INCLUDE_DIR NAMES flann/flann.hpp REQUIRED)
find_library(FLANN_CPP_LIBRARY NAMES flann_cpp REQUIRED)
find_path(LZ4_INCLUDE_DIR NAMES lz4.h REQUIRED)
find_library(LZ4_LIBRARY NAMES lz4 REQUIRED)
add_library(gth_flann INTERFACE)
target_include_directories(gth_flann INTERFACE ${FLANN_INCLUDE_DIR} ${LZ4_INCLUDE_DIR})
target_link_libraries(gth_flann INTERFACE ${FLANN_CPP_LIBRARY} ${LZ4_LIBRARY})

gth_add_library(NAME gth_eval
  SRCS pose_metrics.cc point_cloud_metrics.cc depth_metrics.cc model_eval.cc
    report_json.cc datasets.cc point_io.cc inputs.cc process.cc compare.cc html_report.cc
  PUBLIC_LIBS gth_core gth_colmap Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE_LIBS gth_flann opencv_core opencv_imgcodecs)
