# The descriptor study (docs/descriptors.md): measurement code in a small library so the
# ground-truth overlap can be unit-tested on a synthetic scene (tests/tools/descriptor_study_test).
gth_add_library(NAME gth_descriptor_study
  SRCS covisibility.cc weight_free.cc study.cc
  PUBLIC_LIBS gth_sfm gth_hunt gth_image gth_core Eigen3::Eigen)
target_include_directories(gth_descriptor_study PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
gth_add_executable(NAME gth-descriptor-study SRCS main.cc
  LIBS gth_descriptor_study gth_models gth_colmap gth_image CLI11::CLI11 nlohmann_json::nlohmann_json)
