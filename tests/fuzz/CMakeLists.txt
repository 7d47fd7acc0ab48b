# libFuzzer targets for the loaders of files we do not control. Configure with
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -DGTH_FUZZ=ON -DGTH_ASAN=ON -DGTH_TESTS=ON
# Each <name>_fuzzer.cmake next to its source calls gth_add_fuzzer().
if(NOT GTH_FUZZ)
  return()
endif()

function(gth_add_fuzzer)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LIBS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_compile_options(${ARG_NAME} PRIVATE -fsanitize=fuzzer)
  target_link_options(${ARG_NAME} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_LIBS})
  set_target_properties(${ARG_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
endfunction()

# The seed corpora in tests/data/fuzz/ (colmap/, images/) are written by make_seeds.
add_executable(make_seeds make_seeds.cc)
target_link_libraries(make_seeds PRIVATE gth_colmap opencv_core opencv_imgcodecs)
set_target_properties(make_seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)

file(GLOB fuzzer_cmakes ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzzer.cmake)
foreach(f ${fuzzer_cmakes})
  include(${f})
endforeach()
