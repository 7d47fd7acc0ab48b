# gth_synth: the renderer against the brute-force ray cast, the paths' properties, and gth-synth
# end to end (its files against the scene; COLMAP's model_analyzer reads the model when `colmap`
# is on PATH).
gth_add_test(NAME synth/render_test SRCS render_test.cc LIBS gth_synth gth_refine)
gth_add_test(NAME synth/trajectory_test SRCS trajectory_test.cc LIBS gth_synth gth_refine)
gth_add_test(NAME synth/gth_synth_test SRCS gth_synth_test.cc
  LIBS gth_synth gth_colmap_test_util ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
add_dependencies(gth_synth_gth_synth_test gth-synth)
