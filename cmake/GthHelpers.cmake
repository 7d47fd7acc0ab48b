# Helpers that build every target the same way (flags, include roots, output folders).

macro(gth_configure_compiler)
  add_compile_options(-Wall -Wextra -Wno-unused-parameter)
  if(GTH_WERROR)
    add_compile_options(-Werror)
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      # GCC 12 reports these two from Eigen's headers after inlining (its AVX-512 packet code),
      # past the system-header suppression: warnings, not errors; clang checks our own code.
      add_compile_options(-Wno-error=maybe-uninitialized -Wno-error=aggressive-loop-optimizations)
    endif()
  endif()
  # The bf16 attention kernel carries its own AVX512-BF16 target and is entered only where the
  # CPU has it, so every flavour keeps it.
  if(GTH_ARCH STREQUAL "native" OR GTH_ARCH STREQUAL "x86-64-v3" OR GTH_ARCH STREQUAL "x86-64-v4")
    add_compile_options(-march=${GTH_ARCH})
  elseif(NOT GTH_ARCH STREQUAL "portable")
    message(FATAL_ERROR "GTH_ARCH=${GTH_ARCH}: expected native, x86-64-v3, x86-64-v4 or portable")
  endif()
  if(GTH_ASAN)
    add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    add_link_options(-fsanitize=address,undefined)
  endif()
  if(GTH_TSAN)
    add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
    add_link_options(-fsanitize=thread)
  endif()
  if(GTH_FUZZ)
    # Coverage feedback from every library, not only from the fuzzers' own sources.
    add_compile_options(-fsanitize=fuzzer-no-link)
  endif()
endmacro()

# gth_add_library(NAME gth_x SRCS a.cc b.cc PUBLIC_LIBS ... PRIVATE_LIBS ...)
function(gth_add_library)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  add_library(${ARG_NAME} STATIC ${ARG_SRCS})
  target_include_directories(${ARG_NAME} PUBLIC ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR})
  target_link_libraries(${ARG_NAME} PUBLIC ${ARG_PUBLIC_LIBS} PRIVATE ${ARG_PRIVATE_LIBS})
endfunction()

# gth_add_executable(NAME gth-x SRCS main.cc LIBS ...): lands in build/bin/.
function(gth_add_executable)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LIBS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_LIBS})
endfunction()

# gth_add_test(NAME module/foo_test SRCS foo_test.cc LIBS ... [LABELS ...])
# Target gth_module_foo_test; CTest name module/foo_test; runs from the build dir with
# GTH_TEST_DATA pointing at tests/data. A program that skipped a test exits 77 (tests/test_main.cc):
# CTest shows it as Skipped.
function(gth_add_test)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LIBS;LABELS" ${ARGN})
  string(REPLACE "/" "_" target "gth_${ARG_NAME}")
  add_executable(${target} ${ARG_SRCS})
  target_link_libraries(${target} PRIVATE ${ARG_LIBS} gth_test_main)
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  add_test(NAME ${ARG_NAME} COMMAND ${target})
  set_tests_properties(${ARG_NAME} PROPERTIES
    ENVIRONMENT "GTH_TEST_DATA=${PROJECT_SOURCE_DIR}/tests/data;GTH_SOURCE_DIR=${PROJECT_SOURCE_DIR};GTH_BIN_DIR=${PROJECT_BINARY_DIR}/bin"
    LABELS "${ARG_LABELS}"
    SKIP_RETURN_CODE 77)
endfunction()
