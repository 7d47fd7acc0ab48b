gth_add_library(NAME gth_sfm
  SRCS options.cc cameras.cc build_model.cc checkpoint.cc descriptors.cc stages.cc report.cc networks.cc pipeline.cc import.cc viewer.cc weights_cache.cc pi3_predictions.cc
  PUBLIC_LIBS gth_refine gth_models gth_hunt gth_image gth_colmap gth_core Eigen3::Eigen nlohmann_json::nlohmann_json)
