#pragma once
/// Helpers shared by the fuzz targets (tests/fuzz/*_fuzz.cpp): a scratch directory for parsers
/// that read files, and CRC-32 patching so that mutations get past checksums to the checks
/// behind them.

#include <fcntl.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/util/crc32.hpp"

namespace tribors::fuzz {

/// A directory private to this process, under $TRIBORS_FUZZ_TMP, /dev/shm or /tmp (the first
/// that exists), removed at normal exit. Aborts when it cannot be created.
inline const std::string& ScratchDir() {
  static const std::string dir = [] {
    std::string base = "/tmp";
    if (const char* env = std::getenv("TRIBORS_FUZZ_TMP"); env != nullptr && *env != '\0') {
      base = env;
    } else if (access("/dev/shm", W_OK) == 0) {
      base = "/dev/shm";
    }
    std::string templ = base + "/tribors-fuzz-XXXXXX";
    if (mkdtemp(templ.data()) == nullptr) std::abort();
    static const std::string remove_at_exit = templ;
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(remove_at_exit, ec);
    });
    return templ;
  }();
  return dir;
}

/// Writes `size` bytes to ScratchDir()/name (replacing it) and returns the path.
inline std::string WriteScratchFile(const std::string& name, const std::uint8_t* data,
                                    std::size_t size) {
  const std::string path = ScratchDir() + "/" + name;
  const int fd = open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) std::abort();
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = write(fd, data + done, size - done);
    if (n <= 0) std::abort();
    done += static_cast<std::size_t>(n);
  }
  close(fd);
  return path;
}

/// Stores CRC-32 of bytes [begin, end) of `bytes` at `at` (little-endian), when all are in range.
inline void PatchCrc(std::uint8_t* bytes, std::size_t size, std::size_t begin, std::size_t end,
                     std::size_t at) {
  if (begin > end || end > size || at > size || size - at < 4) return;
  const std::uint32_t crc = Crc32(bytes + begin, end - begin);
  for (int i = 0; i < 4; ++i)
    bytes[at + i] = static_cast<std::uint8_t>(crc >> (8 * i));
}

}  // namespace tribors::fuzz
