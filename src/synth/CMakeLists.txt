# gth_synth: synthetic scenes with known geometry (textured rectangles), their rendering (images
# and depth), camera paths, initial models made from a truth, and gth-synth's sequence generator. OpenCV stays private (no public
# header includes it); gth_refine gives the camera models.
gth_add_library(NAME gth_synth
  SRCS scene.cc render.cc trajectory.cc generate.cc initial_model.cc
  PUBLIC_LIBS gth_colmap gth_core Eigen3::Eigen
  PRIVATE_LIBS gth_refine ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
