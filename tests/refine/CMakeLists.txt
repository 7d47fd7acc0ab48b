# The refinement tests' helpers around gth_synth's scenes (known geometry).
add_library(gth_refine_test_util STATIC synthetic_scene.cc)
target_include_directories(gth_refine_test_util PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(gth_refine_test_util PUBLIC gth_synth gth_refine gth_colmap)

gth_add_test(NAME refine/camera_models_test SRCS camera_models_test.cc
  LIBS gth_refine Ceres::ceres)
gth_add_test(NAME refine/bundle_adjustment_test SRCS bundle_adjustment_test.cc
  LIBS gth_refine gth_refine_test_util Ceres::ceres)
gth_add_test(NAME refine/geometry_test SRCS geometry_test.cc
  LIBS gth_refine gth_refine_test_util)
gth_add_test(NAME refine/pairs_test SRCS pairs_test.cc LIBS gth_refine gth_refine_test_util)
gth_add_test(NAME refine/refine_test SRCS refine_test.cc
  LIBS gth_refine gth_refine_test_util ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
gth_add_test(NAME refine/cli_test SRCS cli_test.cc
  LIBS gth_refine gth_refine_test_util gth_colmap nlohmann_json::nlohmann_json)
add_dependencies(gth_refine_cli_test gth-refine)
# The issue's real-scene comparison (minutes, needs ../shared/data and the colmap binary).
gth_add_test(NAME refine/real_scenes_test SRCS real_scenes_test.cc
  LIBS gth_refine gth_refine_test_util gth_colmap LABELS slow)
# Feed-forward-like initial models made from the real scenes' ground truth (minutes).
gth_add_test(NAME refine/initial_models_test SRCS initial_models_test.cc
  LIBS gth_refine gth_refine_test_util gth_colmap LABELS slow)
# The refinement's COLMAP database, and COLMAP's mapper and point_triangulator on it.
gth_add_test(NAME refine/database_test SRCS database_test.cc
  LIBS gth_refine gth_refine_test_util gth_colmap_test_util LABELS colmap_binary)
target_include_directories(gth_refine_database_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/colmap)
# Given intrinsics held, known poses (a COLMAP model, a TUM trajectory, positions) as priors.
gth_add_test(NAME refine/pose_priors_test SRCS pose_priors_test.cc
  LIBS gth_refine gth_refine_test_util gth_colmap)
