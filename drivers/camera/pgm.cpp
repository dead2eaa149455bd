#include "drivers/camera/pgm.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace tribors::camera {
namespace {

bool IsSpace(std::uint8_t c) {
  return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

// Skips whitespace and comments; returns false at the end of the data.
bool SkipSeparators(const std::uint8_t* data, std::size_t size, std::size_t* pos) {
  while (*pos < size) {
    if (IsSpace(data[*pos])) {
      ++*pos;
    } else if (data[*pos] == '#') {
      while (*pos < size && data[*pos] != '\n' && data[*pos] != '\r')
        ++*pos;
    } else {
      return true;
    }
  }
  return false;
}

bool ReadNumber(const std::uint8_t* data, std::size_t size, std::size_t* pos, long* value) {
  if (!SkipSeparators(data, size, pos)) return false;
  long v = 0;
  std::size_t digits = 0;
  while (*pos < size && data[*pos] >= '0' && data[*pos] <= '9') {
    v = v * 10 + (data[*pos] - '0');
    if (v > 1000000) return false;
    ++*pos;
    ++digits;
  }
  if (digits == 0) return false;
  *value = v;
  return true;
}

}  // namespace

int ParsePgm(const std::uint8_t* data, std::size_t size, PgmInfo* info, char* reason,
             std::size_t reason_size) {
  auto fail = [&](const char* message) {
    if (reason && reason_size > 0) std::snprintf(reason, reason_size, "%s", message);
    return -EINVAL;
  };
  if (size < 2 || data[0] != 'P' || data[1] != '5')
    return fail("not a binary PGM (expected magic P5)");
  std::size_t pos = 2;
  if (pos >= size || !(IsSpace(data[pos]) || data[pos] == '#'))
    return fail("malformed PGM header after P5");
  long width = 0, height = 0, maxval = 0;
  if (!ReadNumber(data, size, &pos, &width) || width < 1 || width > 65535)
    return fail("PGM width missing or out of 1..65535");
  if (!ReadNumber(data, size, &pos, &height) || height < 1 || height > 65535)
    return fail("PGM height missing or out of 1..65535");
  if (!ReadNumber(data, size, &pos, &maxval) || maxval < 1 || maxval > 65535)
    return fail("PGM maxval missing or out of 1..65535");
  if (pos >= size || !IsSpace(data[pos])) return fail("PGM header must end with one whitespace");
  ++pos;
  PgmInfo out;
  out.width = static_cast<int>(width);
  out.height = static_cast<int>(height);
  out.maxval = static_cast<int>(maxval);
  out.data_offset = pos;
  if (size - pos < out.data_bytes()) {
    if (reason && reason_size > 0)
      std::snprintf(reason, reason_size, "PGM data truncated: %zu of %zu bytes", size - pos,
                    out.data_bytes());
    return -EINVAL;
  }
  if (size - pos > out.data_bytes()) {
    if (reason && reason_size > 0)
      std::snprintf(reason, reason_size, "PGM has %zu trailing bytes after %dx%d samples",
                    size - pos - out.data_bytes(), out.width, out.height);
    return -EINVAL;
  }
  *info = out;
  return 0;
}

int ReadPgmFile(const char* path, std::uint8_t* buffer, std::size_t capacity,
                std::size_t* file_size, PgmInfo* info, char* reason, std::size_t reason_size) {
  auto fail_errno = [&](int e, const char* what) {
    if (reason && reason_size > 0)
      std::snprintf(reason, reason_size, "%s: %s", what, std::strerror(e));
    return -e;
  };
  const int fd = ::open(path, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return fail_errno(errno, "cannot open");
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int e = errno;
    ::close(fd);
    return fail_errno(e, "cannot stat");
  }
  const auto size = static_cast<std::size_t>(st.st_size);
  if (size > capacity) {
    ::close(fd);
    if (reason && reason_size > 0)
      std::snprintf(reason, reason_size, "file is %zu bytes, larger than the %zu-byte buffer", size,
                    capacity);
    return -EFBIG;
  }
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::read(fd, buffer + done, size - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int e = errno;
      ::close(fd);
      return fail_errno(e, "read");
    }
    if (n == 0) break;
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
  if (file_size) *file_size = done;
  return ParsePgm(buffer, done, info, reason, reason_size);
}

int WritePgm(const char* path, const std::uint8_t* pixels, int width, int height,
             std::ptrdiff_t stride, int bytes_per_sample) {
  std::FILE* f = std::fopen(path, "wb");
  if (!f) return -errno;
  std::fprintf(f, "P5\n%d %d\n%d\n", width, height, bytes_per_sample == 2 ? 65535 : 255);
  const std::size_t row = static_cast<std::size_t>(width) * (bytes_per_sample == 2 ? 2 : 1);
  std::uint8_t swapped[2 * 4096];
  bool ok = true;
  for (int y = 0; y < height && ok; ++y) {
    const std::uint8_t* r = pixels + y * stride;
    if (bytes_per_sample != 2) {
      ok = std::fwrite(r, 1, row, f) == row;
      continue;
    }
    for (std::size_t x = 0; x < row && ok; x += sizeof(swapped)) {
      const std::size_t n = row - x < sizeof(swapped) ? row - x : sizeof(swapped);
      for (std::size_t i = 0; i + 1 < n; i += 2) {
        swapped[i] = r[x + i + 1];
        swapped[i + 1] = r[x + i];
      }
      ok = std::fwrite(swapped, 1, n, f) == n;
    }
  }
  const int e = ok ? 0 : errno;
  if (std::fclose(f) != 0 && ok) return -errno;
  return ok ? 0 : -(e ? e : EIO);
}

}  // namespace tribors::camera
