#include "tools/common/image_io.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <streambuf>

#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"

namespace tribors::tools {
namespace {

/// The maxval of a binary PGM (P5) `path`, or 0 when it is none (or the header is unreadable:
/// the decoder reports that).
int PgmMaxval(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[2] = {};
  if (!in.read(magic, 2) || magic[0] != 'P' || magic[1] != '5') return 0;
  long values[3] = {};
  for (long& v : values) {
    int c = in.get();
    while (c == '#' || std::isspace(c)) {  // whitespace and comment lines between the fields
      if (c == '#')
        while (c != '\n' && c != EOF)
          c = in.get();
      c = in.get();
    }
    if (!std::isdigit(c)) return 0;
    for (v = 0; std::isdigit(c) && v < 1000000; c = in.get())
      v = v * 10 + (c - '0');
  }
  return values[2] >= 1 && values[2] <= 65535 ? static_cast<int>(values[2]) : 0;
}

/// 16-bit grey to 8-bit as the cell's cameras do (drivers/camera/convert.hpp Grey16ToGrey8):
/// the top 8 of the significant bits. A 12-bit PGM (maxval 4095) was divided by 257 as if it
/// had 16, and came out 16 times too dark: the offline tools and the cell saw other images.
cv::Mat Grey16ToGrey8(const cv::Mat& img, int significant_bits) {
  const int shift = std::clamp(significant_bits, 8, 16) - 8;
  cv::Mat out(img.size(), CV_8UC1);
  for (int y = 0; y < img.rows; ++y) {
    const auto* s = img.ptr<std::uint16_t>(y);
    auto* d = out.ptr<std::uint8_t>(y);
    for (int x = 0; x < img.cols; ++x)
      d[x] = static_cast<std::uint8_t>(std::min(255u, static_cast<unsigned>(s[x]) >> shift));
  }
  return out;
}

}  // namespace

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
      // Pixels as stored: an EXIF orientation tag turned a JPEG and gave another pose.
      img = cv::imread(path,
                       cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR | cv::IMREAD_IGNORE_ORIENTATION);
    } catch (const cv::Exception&) {
      img.release();
    }
    std::cerr.rdbuf(saved);
  }
  if (img.empty())
    throw InputError(Where(path, 0, "not a readable image (expected PGM/PNG/JPEG...)"));
  if (img.channels() == 3) cv::cvtColor(img, img, cv::COLOR_BGR2GRAY);
  if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2GRAY);
  if (img.depth() == CV_16U) {
    const int maxval = PgmMaxval(path);
    img = Grey16ToGrey8(img, maxval > 0 ? std::bit_width(static_cast<unsigned>(maxval)) : 16);
  } else if (img.type() == CV_8UC1) {
    // An 8-bit PGM of maxval below 255 (15: 4 bits) keeps its samples at the top of the byte, as
    // the cell's images: camera reads it (drivers/camera/convert.hpp Grey8Msb); OpenCV gives
    // them as stored, 0..15, and `lines` found 33 segments instead of 139.
    const int maxval = PgmMaxval(path);
    if (maxval > 0 && maxval < 128) {
      const int shift = 8 - std::bit_width(static_cast<unsigned>(maxval));
      img.convertTo(img, CV_8U, static_cast<double>(1 << shift));  // saturating
    }
  }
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

bool HasExtension(const std::string& path, std::initializer_list<std::string_view> extensions) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  return std::find(extensions.begin(), extensions.end(), ext) != extensions.end();
}

ImageView View(const cv::Mat& grey) {
  return {grey.data, grey.cols, grey.rows, static_cast<std::ptrdiff_t>(grey.step[0])};
}

}  // namespace tribors::tools
