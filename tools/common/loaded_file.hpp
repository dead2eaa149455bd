#pragma once
/// A whole file read into memory of its own (page-aligned, so 8-byte aligned records can be
/// viewed in place), freed on destruction. A copy, not a map of the file: a model or log that is
/// rewritten or truncated while it is in use (a new model copied over the old one before the
/// cell's reload) changes nothing here; a shared or private map of it ended the process with
/// SIGBUS at the next access past the file's new end.

#include <cstdint>
#include <span>
#include <string>

namespace tribors::tools {

class LoadedFile {
 public:
  /// [bytes] what the constructor reads at most unless told otherwise: far above any model (a
  /// 4 GiB sparse file would be read for minutes before its CRC could refuse it).
  static constexpr std::uint64_t kDefaultMaxBytes = std::uint64_t{1} << 30;

  /// Throws InputError naming the file when it cannot be opened or read, is not a regular file,
  /// is larger than `max_bytes`, or shrinks while it is read.
  explicit LoadedFile(const std::string& path, std::uint64_t max_bytes = kDefaultMaxBytes);
  ~LoadedFile();
  LoadedFile(const LoadedFile&) = delete;
  LoadedFile& operator=(const LoadedFile&) = delete;

  [[nodiscard]] std::span<const std::uint8_t> bytes() const { return {data_, size_}; }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::uint8_t* data_ = nullptr;
  std::size_t size_ = 0;
};

}  // namespace tribors::tools
