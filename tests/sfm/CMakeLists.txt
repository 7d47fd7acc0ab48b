gth_add_test(NAME sfm/cameras_test SRCS cameras_test.cc LIBS gth_sfm)
gth_add_test(NAME sfm/build_model_test SRCS build_model_test.cc LIBS gth_sfm)
gth_add_test(NAME sfm/pi3_predictions_test SRCS pi3_predictions_test.cc LIBS gth_sfm)
gth_add_test(NAME sfm/pipeline_test SRCS pipeline_test.cc LIBS gth_sfm)
