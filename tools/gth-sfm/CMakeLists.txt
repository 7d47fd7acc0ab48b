gth_add_executable(NAME gth-sfm SRCS main.cc doctor.cc import_command.cc shared_flags.cc LIBS gth_sfm gth_refine_cli gth_dnnl CLI11::CLI11)
# GTH_SOURCE_DIR: where the weights manifest, the fetch script and the example scene are.
target_compile_definitions(gth-sfm PRIVATE GTH_VERSION="${PROJECT_VERSION}" GTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
