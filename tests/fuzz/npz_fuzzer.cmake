gth_add_fuzzer(NAME npz_fuzzer SRCS ${CMAKE_CURRENT_LIST_DIR}/npz_fuzzer.cc LIBS gth_core)
