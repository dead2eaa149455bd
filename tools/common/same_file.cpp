#include "tools/common/same_file.hpp"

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
