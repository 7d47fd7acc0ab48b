gth_add_executable(NAME gth-eval SRCS main.cc LIBS gth_eval CLI11::CLI11)
