gth_add_test(NAME nn/ops_test SRCS ops_test.cc LIBS gth_nn)
gth_add_test(NAME nn/attention_test SRCS attention_test.cc LIBS gth_nn)
gth_add_test(NAME nn/conv_test SRCS conv_test.cc LIBS gth_nn)
gth_add_test(NAME nn/linear_bf16_test SRCS linear_bf16_test.cc LIBS gth_nn)
