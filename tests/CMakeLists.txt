# Shared test main: deterministic seeding, GTH_TEST_DATA lookup helpers.
add_library(gth_test_main STATIC test_main.cc test_util.cc)
target_include_directories(gth_test_main PUBLIC ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gth_test_main PUBLIC GTest::gtest GTest::gmock gth_core)

# One folder per library layer; GTH_TEST_MODULES restricts the build to some of them.
set(GTH_TEST_MODULES "core;nn;image;hunt;models;colmap;refine;synth;sfm;eval;tools;fuzz" CACHE STRING "Test folders to build")
foreach(module ${GTH_TEST_MODULES})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
