// A plain driver for a fuzz target (linked instead of libFuzzer): runs LLVMFuzzerTestOneInput once
// on every file named on the command line and on every regular file in the directories named
// (sorted, not recursive). The ctest tests `fuzz_<target>` (label fuzz) run it on the target's
// corpus and regression inputs in every build, so a fixed crash stays fixed.
// Usage: fuzz_<target>_replay PATH...   (exit 0: every input ran; 1: a path is unreadable or
// there was no input at all; a crash ends the process with the sanitizer's or the signal's code)
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

bool Run(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "%s: cannot open\n", file.c_str());
    return false;
  }
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::fprintf(stderr, "running %s (%zu bytes)\n", file.c_str(), bytes.size());
  // A heap copy of exactly the file's size (never a null pointer, even when empty), as libFuzzer
  // hands it, so reads past the end are caught.
  const std::unique_ptr<std::uint8_t[]> input(new std::uint8_t[bytes.size()]);
  std::copy(bytes.begin(), bytes.end(), input.get());
  LLVMFuzzerTestOneInput(input.get(), bytes.size());
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  int inputs = 0;
  for (int i = 1; i < argc; ++i) {
    const std::filesystem::path path(argv[i]);
    std::error_code ec;
    std::vector<std::filesystem::path> files;
    if (std::filesystem::is_directory(path, ec)) {
      for (const auto& entry : std::filesystem::directory_iterator(path, ec))
        if (entry.is_regular_file()) files.push_back(entry.path());
      if (ec) {
        std::fprintf(stderr, "%s: %s\n", path.c_str(), ec.message().c_str());
        return 1;
      }
      std::sort(files.begin(), files.end());
    } else {
      files.push_back(path);
    }
    for (const auto& file : files) {
      if (!Run(file)) return 1;
      ++inputs;
    }
  }
  if (inputs == 0) {
    std::fprintf(stderr, "no input (usage: %s FILE|DIR...)\n", argc > 0 ? argv[0] : "replay");
    return 1;
  }
  std::fprintf(stderr, "%d inputs ran\n", inputs);
  return 0;
}
