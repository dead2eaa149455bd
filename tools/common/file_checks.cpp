#include "tools/common/file_checks.hpp"

#include <filesystem>
#include <map>

namespace tribors::tools {

bool SameFile(const std::string& a, const std::string& b) {
  if (a.empty() || b.empty()) return false;
  std::error_code ec;
  return std::filesystem::equivalent(a, b, ec) && !ec;
}

const std::string* SameFileAsAny(const std::string& output, std::span<const std::string> inputs) {
  for (const std::string& in : inputs)
    if (SameFile(output, in)) return &in;
  return nullptr;
}

std::string NotARegularFile(const std::string& path) {
  std::error_code ec;
  const std::filesystem::file_status st = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(st) || std::filesystem::is_regular_file(st)) return {};
  if (std::filesystem::is_directory(st)) return "is a directory, expected a file";
  if (std::filesystem::is_fifo(st)) return "is a FIFO (named pipe), expected a regular file";
  if (std::filesystem::is_socket(st)) return "is a socket, expected a regular file";
  return "is a device, expected a regular file";
}

std::string OverlayPath(const std::string& dir, const std::string& image) {
  return dir + "/" + std::filesystem::path(image).stem().string() + ".png";
}

std::string OverlayNameClash(const std::string& dir, std::span<const std::string> images) {
  if (dir.empty()) return {};
  std::map<std::string, const std::string*> by_name;
  for (const std::string& image : images) {
    const std::string out = OverlayPath(dir, image);
    if (SameFileAsAny(out, images)) return "the overlay " + out + " is one of the input images";
    const auto [it, fresh] = by_name.emplace(out, &image);
    if (!fresh && !SameFile(*it->second, image) && *it->second != image)
      return *it->second + " and " + image + " would both write " + out;
  }
  return {};
}

}  // namespace tribors::tools
