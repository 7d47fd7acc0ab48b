# gth_image: decoding (OpenCV), PIL-exact resizing, VGGT / MegaLoc preprocessing, folder listing.
gth_add_library(NAME gth_image
  SRCS image.cc exif.cc jpeg_stream.cc resize.cc preprocess.cc list.cc
  PUBLIC_LIBS gth_core opencv_core opencv_imgproc opencv_imgcodecs
  PRIVATE_LIBS JPEG::JPEG)
# Bit-exact reproduction of Pillow's resampling and torchvision's normalisation needs plain IEEE
# double/float arithmetic: no fused multiply-add contraction (GCC would contract with
# -march=native in GNU mode; clang contracts within expressions by default).
target_compile_options(gth_image PRIVATE -ffp-contract=off)
