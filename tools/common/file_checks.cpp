#include "tools/common/file_checks.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>

#include "tools/common/error.hpp"

namespace tribors::tools {

bool SameFile(const std::string& a, const std::string& b) {
  if (a.empty() || b.empty()) return false;
  std::error_code ec;
  return std::filesystem::equivalent(a, b, ec) && !ec;
}

std::string ResolvedPath(const std::string& path) {
  std::error_code ec;
  const std::filesystem::path r = std::filesystem::weakly_canonical(path, ec);
  return ec ? std::filesystem::path(path).lexically_normal().string() : r.string();
}

const std::string* RepeatedFile(std::span<const std::string> paths) {
  for (std::size_t i = 0; i < paths.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (paths[i] == paths[j] || SameFile(paths[i], paths[j])) return &paths[i];
  return nullptr;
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

std::string OutputFileProblem(const std::string& path) {
  if (path.empty()) return "an empty path";
  if (std::string why = NotARegularFile(path); !why.empty()) return why;
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  std::error_code ec;
  if (!dir.empty() && !std::filesystem::is_directory(dir, ec))
    return "its directory " + dir.string() + " does not exist";
  // Found after the work otherwise (train's renders, then "cannot write the model file").
  const std::string at = dir.empty() ? "." : dir.string();
  if (::access(at.c_str(), W_OK) != 0)
    return "its directory " + at + " is not writable: " + std::strerror(errno);
  return {};
}

std::string OutputDirProblem(const std::string& dir) {
  if (dir.empty()) return "an empty path";
  std::error_code ec;
  std::filesystem::path d(dir);
  while (!d.empty() && !std::filesystem::exists(d, ec))  // the nearest part that exists
    d = d.parent_path();
  const std::string at = d.empty() ? "." : d.string();
  if (!std::filesystem::is_directory(at, ec)) return at + " is not a directory";
  if (::access(at.c_str(), W_OK) != 0) return at + " is not writable: " + std::strerror(errno);
  return {};
}

void WriteFileWhole(const std::string& path, const void* bytes, std::size_t size,
                    const std::string& what) {
  if (const std::string why = NotARegularFile(path); !why.empty())
    throw InputError(Where(path, 0, why + " (the " + what + " to write)"));
  // A new file of a unique name beside PATH (mkstemp): a fixed PATH.tmp truncated and then
  // removed a file of that name, even when it was one of the command's inputs.
  std::string tmp = path + ".tmp.XXXXXX";
  const int fd = ::mkostemp(tmp.data(), O_CLOEXEC);
  if (fd < 0)
    throw InputError(Where(path, 0, "cannot write the " + what + ": " + std::strerror(errno)));
  const mode_t mask = ::umask(0);  // mkstemp makes 0600; outputs are 0644 less the umask, as
  ::umask(mask);                   // open(..., 0644) made them
  if (::fchmod(fd, 0644 & ~mask) != 0) {
    const int e = errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    throw InputError(Where(path, 0, "cannot write the " + what + ": " + std::strerror(e)));
  }
  const auto* p = static_cast<const char*>(bytes);
  std::size_t done = 0;
  int err = 0;
  while (done < size) {
    const ssize_t n = ::write(fd, p + done, size - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      err = n < 0 ? errno : EIO;
      break;
    }
    done += static_cast<std::size_t>(n);
  }
  if (err == 0 && ::fsync(fd) != 0) err = errno;
  if (::close(fd) != 0 && err == 0) err = errno;
  std::error_code ec;
  if (err == 0) std::filesystem::rename(tmp, path, ec);
  if (err != 0 || ec) {
    std::filesystem::remove(tmp, ec);
    throw InputError(Where(path, 0,
                           "cannot write the " + what + ": " +
                               (err != 0 ? std::string(std::strerror(err)) : ec.message())));
  }
}

std::string OverlayPath(const std::string& dir, const std::string& image) {
  return dir + "/" + std::filesystem::path(image).stem().string() + ".png";
}

std::string OverlayNameClash(const std::string& dir, std::span<const std::string> images) {
  if (dir.empty()) return {};
  // By resolved path (symbolic links and ".." followed), so thousands of images stay cheap.
  std::set<std::string> inputs;
  for (const std::string& image : images)
    inputs.insert(ResolvedPath(image));
  std::map<std::string, const std::string*> by_name;
  for (const std::string& image : images) {
    const std::string out = OverlayPath(dir, image);
    const std::string out_resolved = ResolvedPath(out);
    if (inputs.count(out_resolved)) return "the overlay " + out + " is one of the input images";
    const auto [it, fresh] = by_name.emplace(out_resolved, &image);
    if (!fresh && ResolvedPath(*it->second) != ResolvedPath(image))
      return *it->second + " and " + image + " would both write " + out;
  }
  return {};
}

}  // namespace tribors::tools
