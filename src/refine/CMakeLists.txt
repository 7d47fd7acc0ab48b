# gth_refine: bundle-adjustment refinement of a COLMAP reconstruction (SIFT correspondences,
# Ceres BA). OpenCV and Ceres stay private: no public header includes them.
gth_add_library(NAME gth_refine
  SRCS options.cc camera_models.cc features.cc pairs.cc matching.cc verification.cc guided_matching.cc
       tracks.cc resection.cc
       triangulation.cc bundle_adjustment.cc pose_priors.cc refine.cc refine_report.cc database.cc
  PUBLIC_LIBS gth_core gth_colmap Eigen3::Eigen
  PRIVATE_LIBS gth_image Ceres::ceres ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
