#include "tools/common/loaded_file.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"

namespace tribors::tools {

namespace {

/// Closes the descriptor on every way out of the constructor.
struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

LoadedFile::LoadedFile(const std::string& path, std::uint64_t max_bytes) : path_(path) {
  // O_NONBLOCK: a FIFO's open() would wait for a writer; it fails the S_ISREG test below instead.
  const Fd f{::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK)};
  if (f.fd < 0)
    throw InputError(Where(path, 0, std::string("cannot open: ") + std::strerror(errno)));
  struct stat st {};
  if (::fstat(f.fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    const std::string why = NotARegularFile(path);  // the same words as every other input's
    throw InputError(Where(path, 0, why.empty() ? "not a regular file" : why));
  }
  const auto size = static_cast<std::uint64_t>(st.st_size);
  if (size > max_bytes)
    throw InputError(Where(path, 0,
                           std::to_string(size) + " bytes: expected at most " +
                               std::to_string(max_bytes) + " (not a file of this kind?)"));
  if (size == 0) return;
  // Anonymous memory is page-aligned and zero-filled; the pages are only touched as they are read.
  void* p = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED)
    throw InputError(Where(
        path, 0, "cannot allocate " + std::to_string(size) + " bytes: " + std::strerror(errno)));
  data_ = static_cast<std::uint8_t*>(p);
  size_ = static_cast<std::size_t>(size);
  std::size_t done = 0;
  while (done < size_) {
    const ssize_t n = ::pread(f.fd, data_ + done, size_ - done, static_cast<off_t>(done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = n < 0 ? std::string("cannot read: ") + std::strerror(errno)
                                    : "shrank from " + std::to_string(size_) + " to " +
                                          std::to_string(done) +
                                          " bytes while it was read (being rewritten?)";
      ::munmap(data_, size_);
      data_ = nullptr;
      size_ = 0;
      throw InputError(Where(path, 0, why));
    }
    done += static_cast<std::size_t>(n);
  }
  ::mprotect(data_, size_, PROT_READ);
}

LoadedFile::~LoadedFile() {
  if (data_) ::munmap(data_, size_);
}

}  // namespace tribors::tools
