#include "tests/support/test_paths.hpp"

#include <unistd.h>

#include <filesystem>

namespace tribors::test {

std::string SourceDir() {
  return TRIBORS_SOURCE_DIR;
}
std::string DataPath(const std::string& relative) {
  return std::string(TRIBORS_SOURCE_DIR) + "/tests/data/" + relative;
}
std::string VispPath(const std::string& relative) {
  return std::string(TRIBORS_VISP_DIR) + "/" + relative;
}
bool HaveVisp() {
  return std::filesystem::is_directory(TRIBORS_VISP_DIR);
}
std::string TempDir() {
  static const std::string dir = [] {
    auto p =
        std::filesystem::temp_directory_path() / ("tribors-test-" + std::to_string(::getpid()));
    std::filesystem::create_directories(p);
    return p.string();
  }();
  return dir;
}

}  // namespace tribors::test
