#include "tests/support/test_paths.hpp"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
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
    static const std::string remove_at_exit = p.string();
    static const pid_t owner = ::getpid();
    std::atexit([] {
      if (::getpid() != owner) return;  // a forked child that called exit()
      const char* keep = std::getenv("TRIBORS_KEEP_TEST_FILES");
      if (keep != nullptr && *keep != '\0' && *keep != '0') {
        std::fprintf(stderr, "test files kept in %s\n", remove_at_exit.c_str());
        return;
      }
      std::error_code ec;
      std::filesystem::remove_all(remove_at_exit, ec);
    });
    return p.string();
  }();
  return dir;
}

}  // namespace tribors::test
