gth_add_executable(NAME gth-compare SRCS main.cc LIBS gth_eval CLI11::CLI11)
