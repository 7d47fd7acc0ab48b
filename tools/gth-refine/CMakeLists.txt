# The refine command as a library (gth-sfm adds it as its `refine` sub-command) and as the
# stand-alone gth-refine program.
gth_add_library(NAME gth_refine_cli
  SRCS refine_command.cc
  PUBLIC_LIBS gth_refine gth_colmap gth_core CLI11::CLI11)
target_include_directories(gth_refine_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
gth_add_executable(NAME gth-refine SRCS main.cc LIBS gth_refine_cli)
