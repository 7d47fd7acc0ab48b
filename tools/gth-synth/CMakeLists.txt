gth_add_executable(NAME gth-synth SRCS main.cc LIBS gth_synth gth_core CLI11::CLI11)
