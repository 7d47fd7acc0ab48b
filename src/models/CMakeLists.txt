gth_add_library(NAME gth_models
  SRCS weights.cc config_reader.cc blocks.cc dino.cc layer_store.cc frame_rows.cc frame_pass.cc
       vggt_config.cc vggt_heads.cc vggt.cc vggt_memory.cc vggt_stream.cc
       pi3_config.cc pi3_heads.cc pi3.cc pi3_stream.cc
       megaloc.cc
  PUBLIC_LIBS gth_hunt gth_nn gth_core
  PRIVATE_LIBS nlohmann_json::nlohmann_json)
