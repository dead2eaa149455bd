#pragma once
/// The grey-level step across a straight edge in an 8-bit image: what `tribors eval
/// --verify-truth` measures at a reference pose (tools/eval/edge_contrast.hpp) and what
/// `tribors render` writes into its ground truth for the scene before occluders and noise.

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

namespace tribors::tools {

/// The step across the segment p0-p1 of the 8-bit image `grey`: the median, over samples every
/// 2 px along it (3 px clear of its ends), of |mean grey 2-3 px on one side - mean grey 2-3 px on
/// the other| (bilinear). Samples whose points leave the image are skipped; a negative value
/// when none is left, the segment is shorter than 7 px or the image is not 8-bit grey.
double StepContrast(const cv::Mat& grey, const Eigen::Vector2d& p0, const Eigen::Vector2d& p1);

}  // namespace tribors::tools
