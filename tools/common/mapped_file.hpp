#pragma once
/// A read-only memory map of a whole file (page-aligned, so 8-byte aligned records can be viewed
/// in place). Unmapped on destruction.

#include <cstdint>
#include <span>
#include <string>

namespace tribors::tools {

class MappedFile {
 public:
  /// Throws InputError naming the file when it cannot be opened or mapped.
  explicit MappedFile(const std::string& path);
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  [[nodiscard]] std::span<const std::uint8_t> bytes() const { return {data_, size_}; }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  std::string path_;
  const std::uint8_t* data_ = nullptr;
  std::size_t size_ = 0;
};

}  // namespace tribors::tools
