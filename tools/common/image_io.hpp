#pragma once
/// Image files for the tools (OpenCV codecs). Core never sees files, only ImageViews.

#include <initializer_list>
#include <opencv2/core.hpp>
#include <string>
#include <string_view>

#include "core/image.hpp"

namespace tribors::tools {

/// Reads an 8-bit grey image (colour files are converted to grey; 16-bit are scaled to 8 bits).
/// Throws InputError naming the file when it is missing or not a decodable image.
cv::Mat ReadGrey(const std::string& path);
/// Writes PGM/PNG (by extension). Throws InputError when the file cannot be written.
void WriteImage(const std::string& path, const cv::Mat& image);
/// Whether `path` ends in one of `extensions` (".png", ...), in any case: a command checks the
/// name of an image it will write before its work (WriteImage picks the format by it).
bool HasExtension(const std::string& path, std::initializer_list<std::string_view> extensions);
/// A view of a CV_8UC1 matrix (stride from the matrix).
ImageView View(const cv::Mat& grey);

}  // namespace tribors::tools
