gth_add_library(NAME gth_models
  SRCS config_json.cc weights.cc vggt_config.cc vggt.cc vggt_heads.cc vggt_memory.cc vggt_stream.cc frame_rows.cc layer_store.cc pi3.cc pi3_heads.cc pi3_stream.cc megaloc.cc
  PUBLIC_LIBS gth_hunt gth_nn gth_core
  PRIVATE_LIBS nlohmann_json::nlohmann_json)
