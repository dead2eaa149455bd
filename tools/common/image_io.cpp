#include "tools/common/image_io.hpp"

#include <filesystem>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <streambuf>

#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"

namespace tribors::tools {

cv::Mat ReadGrey(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    const std::string why = NotARegularFile(path);
    throw InputError(Where(path, 0, why.empty() ? "no such image file" : why));
  }
  cv::Mat img;
  {
    // OpenCV's decoders write their own complaints to std::cerr; ours is the one-line message.
    struct NullBuffer : std::streambuf {
      int overflow(int c) override { return c; }
    } null_buffer;
    std::streambuf* const saved = std::cerr.rdbuf(&null_buffer);
    try {
      img = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
    } catch (const cv::Exception&) {
      img.release();
    }
    std::cerr.rdbuf(saved);
  }
  if (img.empty())
    throw InputError(Where(path, 0, "not a readable image (expected PGM/PNG/JPEG...)"));
  if (img.channels() == 3) cv::cvtColor(img, img, cv::COLOR_BGR2GRAY);
  if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2GRAY);
  if (img.depth() == CV_16U) img.convertTo(img, CV_8U, 1.0 / 257.0);
  if (img.type() != CV_8UC1)
    throw InputError(Where(path, 0, "unsupported pixel format (expected 8/16-bit grey or colour)"));
  return img;
}

void WriteImage(const std::string& path, const cv::Mat& image) {
  bool ok = false;
  try {
    ok = cv::imwrite(path, image);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok)
    throw InputError(Where(path, 0, "cannot write image (check the directory and extension)"));
}

ImageView View(const cv::Mat& grey) {
  return {grey.data, grey.cols, grey.rows, static_cast<std::ptrdiff_t>(grey.step[0])};
}

}  // namespace tribors::tools
