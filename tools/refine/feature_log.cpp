#include "tools/refine/feature_log.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <unordered_map>
#include <utility>

#include "core/util/crc32.hpp"
#include "core/util/printable.hpp"
#include "tools/common/error.hpp"
#include "tools/common/loaded_file.hpp"

namespace tribors::tools {
namespace {

constexpr std::size_t kHeaderCrcBytes = offsetof(FeatureLogHeader, header_crc);
constexpr std::size_t kRecordCrcBytes = offsetof(FeatureRecordHeader, header_crc);
/// Max deviation of R^T R from the identity in a logged pose.
constexpr double kOrthonormalTolerance = 1e-6;

std::string Errno(int e) {
  return std::strerror(e);
}

/// 0 or -errno; loops over short writes. offset < 0: write() at the file position.
int WriteAll(int fd, const void* data, std::size_t size, off_t offset) {
  const auto* p = static_cast<const std::uint8_t*>(data);
  while (size > 0) {
    const ssize_t n = offset < 0 ? ::write(fd, p, size) : ::pwrite(fd, p, size, offset);
    if (n < 0) {
      if (errno == EINTR) continue;
      return -errno;
    }
    if (n == 0) return -EIO;
    p += n;
    size -= static_cast<std::size_t>(n);
    if (offset >= 0) offset += n;
  }
  return 0;
}

/// Copies `src` into a NUL-padded field of `size` bytes, keeping at most size - 1 bytes. A
/// longer string keeps its end behind "..." when `keep_tail` (file names are at the end of
/// paths), its start otherwise; never cuts a UTF-8 sequence.
void CopyField(char* dst, std::size_t size, const std::string& src, bool keep_tail) {
  std::memset(dst, 0, size);
  const std::size_t room = size - 1;
  if (src.size() <= room) {
    std::memcpy(dst, src.data(), src.size());
    return;
  }
  auto continuation = [&](std::size_t i) {
    return (static_cast<unsigned char>(src[i]) & 0xC0u) == 0x80u;
  };
  if (keep_tail) {
    std::size_t from = src.size() - (room - 3);
    while (from < src.size() && continuation(from))
      ++from;
    std::memcpy(dst, "...", 3);
    std::memcpy(dst + 3, src.data() + from, src.size() - from);
  } else {
    std::size_t n = room;
    while (n > 0 && continuation(n))
      --n;
    std::memcpy(dst, src.data(), n);
  }
}

/// The NUL-terminated string of a fixed field, or false when it has no NUL.
bool ReadField(const char* field, std::size_t size, std::string* out) {
  const std::size_t n = ::strnlen(field, size);
  if (n == size) return false;
  out->assign(field, n);
  return true;
}

std::string Hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "0x%08x", v);
  return buf;
}

std::string At(std::uint64_t index, std::uint64_t offset) {
  return "record " + std::to_string(index) + " at byte " + std::to_string(offset) + ": ";
}

}  // namespace

void FillFeatureFrame(std::string_view image, std::uint64_t frame_id, const Result& r,
                      std::span<const Segment> segments, std::span<const EdgeMatch> matches,
                      std::span<std::uint32_t> order, std::span<std::uint32_t> index,
                      FeatureFrame* out, int* dropped) {
  FeatureFrame& f = *out;
  f.image.assign(image.data(), image.size());
  f.frame_id = frame_id;
  f.object = r.object;
  f.view_class = r.view_class;
  f.camera_from_model = r.camera_from_model;
  f.score = r.score;
  const std::size_t n = segments.size();
  for (std::size_t i = 0; i < n; ++i)
    order[i] = static_cast<std::uint32_t>(i);
  // std::sort, not stable_sort (which may allocate); the index breaks ties as a stable sort would.
  std::sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(n),
            [&](std::uint32_t a, std::uint32_t b) {
              const float la = segments[a].length(), lb = segments[b].length();
              return la != lb ? la > lb : a < b;
            });
  const std::size_t kept = std::min<std::size_t>(n, kMaxLoggedSegments);
  constexpr std::uint32_t kNotLogged = 0xFFFFFFFFu;
  std::fill(index.begin(), index.begin() + static_cast<std::ptrdiff_t>(n), kNotLogged);
  f.segments.clear();
  for (std::size_t k = 0; k < kept; ++k) {
    index[order[k]] = static_cast<std::uint32_t>(k);
    const Segment& s = segments[order[k]];
    f.segments.push_back({s.x1, s.y1, s.x2, s.y2});
  }
  f.matches.clear();
  for (const EdgeMatch& m : matches) {
    if (m.segment < n && index[m.segment] != kNotLogged)
      f.matches.push_back({m.edge, index[m.segment]});
    else
      ++*dropped;
  }
}

std::string FeatureFrameError(const FeatureFrame& frame) {
  if (frame.segments.size() > static_cast<std::size_t>(kMaxLoggedSegments))
    return std::to_string(frame.segments.size()) + " segments, more than " +
           std::to_string(kMaxLoggedSegments);
  if (frame.matches.size() > frame.segments.size())
    return std::to_string(frame.matches.size()) + " matches for " +
           std::to_string(frame.segments.size()) + " segments";
  const Pose& p = frame.camera_from_model;
  if (!p.R.allFinite() || !p.t.allFinite()) return "pose is not finite";
  if (!((p.R.transpose() * p.R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <=
            kOrthonormalTolerance &&
        p.R.determinant() > 0))
    return "pose rotation is not orthonormal";
  // What a verified match can be: the part in front of the camera, a score (the explained share)
  // in [0, 1], segments of an image (sides up to 65535 px); refine took a pose behind the
  // camera, end points near 1e30 and a score of -1e30 into a model.
  if (!(p.t.z() > 0)) return "pose puts the part behind the camera (tz <= 0)";
  if (!(frame.score >= 0 && frame.score <= 1)) return "score is not in [0, 1]";
  constexpr double kMaxCoordinate = 1e6;  // [px]
  for (std::size_t i = 0; i < frame.segments.size(); ++i) {
    const Line2& s = frame.segments[i];
    for (double v : {s.x1, s.y1, s.x2, s.y2})
      if (!(std::abs(v) <= kMaxCoordinate))
        return "segment " + std::to_string(i) + " has an end point beyond 1e6 px (or not finite)";
  }
  // Without allocating (the cell appends in its loop): matches <= segments <= 512, so the edge
  // and segment ids fit arrays on the stack, sorted to find one given twice.
  std::array<std::uint32_t, kMaxLoggedSegments> edges, segs;
  const std::size_t nm = frame.matches.size();
  auto which = [](std::size_t i) { return "match " + std::to_string(i) + ": "; };
  for (std::size_t i = 0; i < nm; ++i) {
    const FeatureFrame::Match& m = frame.matches[i];
    if (m.edge >= kMaxLoggedEdgeId)
      return which(i) + "edge id " + std::to_string(m.edge) + " out of range (< " +
             std::to_string(kMaxLoggedEdgeId) + ")";
    if (m.segment >= frame.segments.size())
      return which(i) + "segment index " + std::to_string(m.segment) + " out of range (" +
             std::to_string(frame.segments.size()) + " segments)";
    edges[i] = m.edge;
    segs[i] = m.segment;
  }
  std::sort(edges.begin(), edges.begin() + static_cast<std::ptrdiff_t>(nm));
  std::sort(segs.begin(), segs.begin() + static_cast<std::ptrdiff_t>(nm));
  const auto twice = [nm](const std::array<std::uint32_t, kMaxLoggedSegments>& ids) {
    const auto* end = ids.begin() + nm;
    return std::adjacent_find(ids.begin(), end) != end;
  };
  if (twice(edges) || twice(segs)) {  // name the first match that repeats one
    for (std::size_t i = 0; i < nm; ++i)
      for (std::size_t j = 0; j < i; ++j) {
        if (frame.matches[i].edge == frame.matches[j].edge)
          return which(i) + "edge " + std::to_string(frame.matches[i].edge) + " matched twice";
        if (frame.matches[i].segment == frame.matches[j].segment)
          return which(i) + "segment " + std::to_string(frame.matches[i].segment) +
                 " matched twice";
      }
  }
  return {};
}

// ---------------------------------------------------------------------------------------------
// Writer

FeatureLogWriter::FeatureLogWriter(const std::string& path, const FeatureLogInfo& info)
    : path_(path) {
  if (info.image_width <= 0 || info.image_height <= 0 || info.image_width > 65535 ||
      info.image_height > 65535)
    throw InputError(Where(path, 0,
                           "image size " + std::to_string(info.image_width) + "x" +
                               std::to_string(info.image_height) + " out of range 1..65535"));
  std::memset(&header_, 0, sizeof(header_));
  std::memcpy(header_.magic, kFeatureLogMagic, sizeof(kFeatureLogMagic));
  header_.version = kFeatureLogVersion;
  header_.header_bytes = sizeof(FeatureLogHeader);
  header_.record_header_bytes = sizeof(FeatureRecordHeader);
  header_.model_crc = info.model_crc;
  header_.model_bytes = info.model_bytes;
  CopyField(header_.model_name, sizeof(header_.model_name), info.model_name, false);
  header_.image_width = static_cast<std::uint32_t>(info.image_width);
  header_.image_height = static_cast<std::uint32_t>(info.image_height);
  header_.record_count = 0;
  header_.header_crc = Crc32(&header_, kHeaderCrcBytes);

  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    const int e = errno;
    throw FeatureLogIoError(Where(path, 0, "cannot create: " + Errno(e)), e);
  }
  if (const int rc = WriteAll(fd_, &header_, sizeof(header_), -1); rc < 0) {
    ::close(fd_);
    fd_ = -1;
    throw FeatureLogIoError(Where(path, 0, "cannot write the header: " + Errno(-rc)), -rc);
  }
  buffer_.reserve(FeatureRecordBytes(kMaxLoggedSegments, kMaxLoggedSegments));
}

FeatureLogWriter::~FeatureLogWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void FeatureLogWriter::Close() {
  if (fd_ < 0) return;
  const int rc = ::close(fd_);
  fd_ = -1;
  if (rc != 0) {
    const int e = errno;
    throw FeatureLogIoError(Where(path_, 0, "close: " + Errno(e)), e);
  }
}

void FeatureLogWriter::Append(const FeatureFrame& frame) {
  if (fd_ < 0) throw InputError(Where(path_, 0, "feature log is not open"));
  if (const std::string error = FeatureFrameError(frame); !error.empty())
    throw InputError(Where(
        path_, 0, "frame " + std::to_string(frame.frame_id) + " (" + frame.image + "): " + error));
  const std::size_t ns = frame.segments.size(), nm = frame.matches.size();
  const std::size_t bytes = FeatureRecordBytes(ns, nm);
  buffer_.assign(bytes, 0);  // capacity reserved for the largest record: no reallocation

  FeatureRecordHeader rh;
  std::memset(&rh, 0, sizeof(rh));
  rh.magic = kFeatureRecordMagic;
  rh.record_bytes = static_cast<std::uint32_t>(bytes);
  rh.frame_id = frame.frame_id;
  CopyField(rh.image, sizeof(rh.image), frame.image, true);
  rh.object = frame.object;
  rh.view_class = frame.view_class;
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b)
      rh.R[3 * a + b] = frame.camera_from_model.R(a, b);
    rh.t[a] = frame.camera_from_model.t[a];
  }
  rh.score = frame.score;
  rh.segment_count = static_cast<std::uint32_t>(ns);
  rh.match_count = static_cast<std::uint32_t>(nm);

  std::uint8_t* payload = buffer_.data() + sizeof(FeatureRecordHeader);
  for (std::size_t i = 0; i < ns; ++i) {
    const Line2& l = frame.segments[i];
    const FeatureLogSegment s{static_cast<float>(l.x1), static_cast<float>(l.y1),
                              static_cast<float>(l.x2), static_cast<float>(l.y2)};
    std::memcpy(payload + i * sizeof(s), &s, sizeof(s));
  }
  std::uint8_t* match_bytes = payload + ns * sizeof(FeatureLogSegment);
  for (std::size_t i = 0; i < nm; ++i) {
    const FeatureLogMatch m{frame.matches[i].edge, frame.matches[i].segment};
    std::memcpy(match_bytes + i * sizeof(m), &m, sizeof(m));
  }
  rh.payload_crc = Crc32(payload, bytes - sizeof(FeatureRecordHeader));
  rh.header_crc = Crc32(&rh, kRecordCrcBytes);
  std::memcpy(buffer_.data(), &rh, sizeof(rh));

  if (const int rc = WriteAll(fd_, buffer_.data(), bytes, -1); rc < 0) {
    ::close(fd_);
    fd_ = -1;
    throw FeatureLogIoError(
        Where(path_, 0, "cannot write record " + std::to_string(count_) + ": " + Errno(-rc)), -rc);
  }
  // The record is complete (in the page cache) before the count says so. Count, reserved word
  // and header CRC are the header's last 16 bytes: one pwrite.
  FeatureLogHeader updated = header_;
  updated.record_count = count_ + 1;
  updated.header_crc = Crc32(&updated, kHeaderCrcBytes);
  constexpr std::size_t kTail = offsetof(FeatureLogHeader, record_count);
  if (const int rc = WriteAll(fd_, reinterpret_cast<const std::uint8_t*>(&updated) + kTail,
                              sizeof(updated) - kTail, static_cast<off_t>(kTail));
      rc < 0) {
    ::close(fd_);
    fd_ = -1;
    throw FeatureLogIoError(Where(path_, 0, "cannot update the record count: " + Errno(-rc)), -rc);
  }
  header_ = updated;
  ++count_;
}

// ---------------------------------------------------------------------------------------------
// Reader

FeatureLog LoadFeatureLog(const std::string& path, bool allow_truncated_tail,
                          std::vector<std::string>* notes) {
  // A long run of the cell logs a few hundred bytes a frame: 8 GiB is millions of frames.
  const LoadedFile file(path, std::uint64_t{8} << 30);
  const std::span<const std::uint8_t> bytes = file.bytes();
  const std::uint64_t size = bytes.size();
  auto fail = [&](const std::string& message) { throw InputError(Where(path, 0, message)); };
  auto note = [&](const std::string& message) {
    if (notes != nullptr) notes->push_back(Where(path, 0, message));
  };

  // Header.
  if (size == 0) fail("empty file (not a tribors feature log)");
  if (std::memcmp(bytes.data(), kFeatureLogMagic, std::min<std::uint64_t>(size, 8)) != 0)
    fail("not a tribors feature log (bad magic)");
  if (size < sizeof(FeatureLogHeader))
    fail("truncated header (" + std::to_string(size) + " bytes, the header is " +
         std::to_string(sizeof(FeatureLogHeader)) + ")");
  FeatureLogHeader h;
  std::memcpy(&h, bytes.data(), sizeof(h));
  if (h.version > kFeatureLogVersion)
    fail("unsupported version " + std::to_string(h.version) + " (this build reads " +
         std::to_string(kFeatureLogVersion) + ")");
  if (h.version == 0) fail("bad version 0");
  if (Crc32(&h, kHeaderCrcBytes) != h.header_crc)
    fail("header at byte 0: header CRC mismatch (corrupted header)");
  FeatureLog log;
  if (h.header_bytes != sizeof(FeatureLogHeader) ||
      h.record_header_bytes != sizeof(FeatureRecordHeader))
    fail("inconsistent header (header " + std::to_string(h.header_bytes) +
         " bytes, record header " + std::to_string(h.record_header_bytes) +
         " bytes; version 1 has " + std::to_string(sizeof(FeatureLogHeader)) + " and " +
         std::to_string(sizeof(FeatureRecordHeader)) + ")");
  if (!ReadField(h.model_name, sizeof(h.model_name), &log.info.model_name))
    fail("header: model name is not NUL-terminated");
  // The writer copies the model's object name, which the model loader keeps printable UTF-8; a
  // name with an escape sequence or a newline reached the terminal raw (`features info`).
  if (!IsValidUtf8(log.info.model_name) || FirstControl(log.info.model_name) != std::string::npos)
    fail("header: model name is not printable UTF-8 text");
  if (h.image_width == 0 || h.image_height == 0 || h.image_width > 65535 || h.image_height > 65535)
    fail("header: image size " + std::to_string(h.image_width) + "x" +
         std::to_string(h.image_height) + " out of range 1..65535");
  // Version 1 writes its reserved fields as zero; anything else is a damaged or foreign file
  // whose CRC was made over it, and what the bytes would mean is unknown.
  for (const std::uint8_t r : h.reserved0)
    if (r != 0) fail("header: reserved bytes 104..111 are not zero");
  if (h.reserved1 != 0) fail("header: reserved word at byte 120 is not zero");
  log.info.model_crc = h.model_crc;
  log.info.model_bytes = h.model_bytes;
  log.info.image_width = static_cast<int>(h.image_width);
  log.info.image_height = static_cast<int>(h.image_height);

  // Records, as many as the file size holds.
  std::uint64_t offset = sizeof(FeatureLogHeader);
  std::uint64_t index = 0;
  bool truncated = false;
  auto truncated_tail = [&](const std::string& what) {
    const std::string before =
        std::to_string(index) + " complete record" + (index == 1 ? "" : "s") + " before it";
    if (!allow_truncated_tail) fail(At(index, offset) + what + " (" + before + ")");
    note(At(index, offset) + what + "; ignored, read the " + before);
    truncated = true;
  };
  while (offset < size) {
    const std::uint64_t remaining = size - offset;
    const std::uint8_t* p = bytes.data() + offset;
    if (remaining < sizeof(FeatureRecordHeader)) {
      const std::uint32_t magic = kFeatureRecordMagic;
      if (std::memcmp(p, &magic, std::min<std::uint64_t>(remaining, sizeof(magic))) != 0)
        fail(At(index, offset) + "bad record magic");
      truncated_tail("truncated (" + std::to_string(remaining) + " of at least " +
                     std::to_string(sizeof(FeatureRecordHeader)) + " bytes)");
      break;
    }
    FeatureRecordHeader rh;
    std::memcpy(&rh, p, sizeof(rh));
    if (rh.magic != kFeatureRecordMagic) fail(At(index, offset) + "bad record magic");
    if (Crc32(&rh, kRecordCrcBytes) != rh.header_crc)
      fail(At(index, offset) + "record header CRC mismatch");
    if (rh.reserved != 0) fail(At(index, offset) + "reserved word is not zero");
    if (rh.segment_count > static_cast<std::uint32_t>(kMaxLoggedSegments))
      fail(At(index, offset) + std::to_string(rh.segment_count) + " segments, more than " +
           std::to_string(kMaxLoggedSegments));
    if (rh.match_count > rh.segment_count)
      fail(At(index, offset) + std::to_string(rh.match_count) + " matches for " +
           std::to_string(rh.segment_count) + " segments");
    if (rh.record_bytes != FeatureRecordBytes(rh.segment_count, rh.match_count))
      fail(At(index, offset) + "record size " + std::to_string(rh.record_bytes) + " does not fit " +
           std::to_string(rh.segment_count) + " segments and " + std::to_string(rh.match_count) +
           " matches");
    if (rh.record_bytes > remaining) {
      truncated_tail("truncated (" + std::to_string(remaining) + " of " +
                     std::to_string(rh.record_bytes) + " bytes)");
      break;
    }
    const std::uint8_t* payload = p + sizeof(FeatureRecordHeader);
    if (Crc32(payload, rh.record_bytes - sizeof(FeatureRecordHeader)) != rh.payload_crc)
      fail(At(index, offset) + "payload CRC mismatch");

    FeatureFrame f;
    if (!ReadField(rh.image, sizeof(rh.image), &f.image))
      fail(At(index, offset) + "image name is not NUL-terminated");
    f.frame_id = rh.frame_id;
    f.object = rh.object;
    f.view_class = rh.view_class;
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b)
        f.camera_from_model.R(a, b) = rh.R[3 * a + b];
      f.camera_from_model.t[a] = rh.t[a];
    }
    f.score = rh.score;
    f.segments.resize(rh.segment_count);
    for (std::uint32_t i = 0; i < rh.segment_count; ++i) {
      FeatureLogSegment s;
      std::memcpy(&s, payload + i * sizeof(s), sizeof(s));
      f.segments[i] = {s.x1, s.y1, s.x2, s.y2};
    }
    const std::uint8_t* match_bytes = payload + rh.segment_count * sizeof(FeatureLogSegment);
    f.matches.resize(rh.match_count);
    for (std::uint32_t i = 0; i < rh.match_count; ++i) {
      FeatureLogMatch m;
      std::memcpy(&m, match_bytes + i * sizeof(m), sizeof(m));
      f.matches[i] = {m.edge, m.segment};
    }
    if (const std::string error = FeatureFrameError(f); !error.empty())
      fail(At(index, offset) + error);
    log.frames.push_back(std::move(f));
    offset += rh.record_bytes;
    ++index;
  }

  if (!truncated && h.record_count > index) {
    // The file ends at a record boundary, but the header counted more: records were cut off.
    truncated_tail("missing (the header counts " + std::to_string(h.record_count) +
                   " records, the file ends after " + std::to_string(index) + ")");
  } else if (h.record_count < index) {
    note("the header counts " + std::to_string(h.record_count) + " records, the file holds " +
         std::to_string(index) + " (the writer stopped before updating the count)");
  }
  return log;
}

namespace {

bool SameFrame(const FeatureFrame& a, const FeatureFrame& b) {
  auto same_line = [](const Line2& p, const Line2& q) {
    return p.x1 == q.x1 && p.y1 == q.y1 && p.x2 == q.x2 && p.y2 == q.y2;
  };
  if (a.image != b.image || a.object != b.object || a.view_class != b.view_class ||
      a.camera_from_model.R != b.camera_from_model.R ||
      a.camera_from_model.t != b.camera_from_model.t || a.segments.size() != b.segments.size() ||
      a.matches.size() != b.matches.size())
    return false;
  for (std::size_t i = 0; i < a.segments.size(); ++i)
    if (!same_line(a.segments[i], b.segments[i])) return false;
  for (std::size_t i = 0; i < a.matches.size(); ++i)
    if (a.matches[i].edge != b.matches[i].edge || a.matches[i].segment != b.matches[i].segment)
      return false;
  return true;
}

std::uint64_t FrameKey(const FeatureFrame& f) {
  std::uint64_t h = std::hash<std::string>{}(f.image);
  auto mix = [&h](double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    h = (h ^ bits) * 0x100000001b3ull;
  };
  mix(f.camera_from_model.t.x());
  mix(f.camera_from_model.t.y());
  mix(f.camera_from_model.t.z());
  mix(static_cast<double>(f.segments.size()));
  return h;
}

}  // namespace

std::size_t DropRepeatedFrames(std::vector<FeatureLog>* logs, const std::vector<std::string>& paths,
                               std::vector<std::string>* notes) {
  std::unordered_multimap<std::uint64_t, std::pair<std::size_t, std::size_t>> seen;  // log, frame
  std::size_t dropped = 0;
  for (std::size_t li = 0; li < logs->size(); ++li) {
    std::vector<FeatureFrame>& frames = (*logs)[li].frames;
    std::vector<FeatureFrame> kept;
    kept.reserve(frames.size());
    std::size_t lost = 0;
    std::string first;
    for (FeatureFrame& f : frames) {
      const std::uint64_t key = FrameKey(f);
      const FeatureFrame* earlier = nullptr;
      std::pair<std::size_t, std::size_t> where{};
      for (auto [it, end] = seen.equal_range(key); it != end && earlier == nullptr; ++it) {
        const auto [lj, fj] = it->second;
        const FeatureFrame& g = lj == li ? kept[fj] : (*logs)[lj].frames[fj];
        if (SameFrame(f, g)) earlier = &g, where = it->second;
      }
      if (earlier != nullptr) {
        if (lost++ == 0)
          first = "frame " + std::to_string(f.frame_id) + " (" + f.image + ") repeats frame " +
                  std::to_string(earlier->frame_id) + " of " + paths[where.first];
        continue;
      }
      seen.emplace(key, std::pair{li, kept.size()});
      kept.push_back(std::move(f));
    }
    frames = std::move(kept);
    if (lost > 0 && notes != nullptr)
      notes->push_back(Where(paths[li], 0,
                             std::to_string(lost) +
                                 " frame(s) repeat earlier ones record for "
                                 "record and count once; the first: " +
                                 first));
    dropped += lost;
  }
  return dropped;
}

std::vector<FeatureLog> LoadFeatureLogs(const std::vector<std::string>& paths,
                                        bool allow_truncated_tail,
                                        std::vector<std::string>* notes) {
  std::vector<FeatureLog> logs;
  logs.reserve(paths.size());
  for (std::size_t i = 0; i < paths.size(); ++i) {
    logs.push_back(LoadFeatureLog(paths[i], allow_truncated_tail, notes));
    const FeatureLogInfo& a = logs.front().info;
    const FeatureLogInfo& b = logs.back().info;
    if (a.model_crc != b.model_crc || a.model_bytes != b.model_bytes)
      throw InputError(Where(paths[i], 0,
                             "made with model " + b.model_name + " (CRC-32 " + Hex32(b.model_crc) +
                                 ", " + std::to_string(b.model_bytes) + " bytes), but " +
                                 paths.front() + " with model " + a.model_name + " (CRC-32 " +
                                 Hex32(a.model_crc) + ", " + std::to_string(a.model_bytes) +
                                 " bytes): logs of different models cannot be " + "combined"));
    if (a.image_width != b.image_width || a.image_height != b.image_height)
      throw InputError(Where(paths[i], 0,
                             "image size " + std::to_string(b.image_width) + "x" +
                                 std::to_string(b.image_height) + " differs from " + paths.front() +
                                 "'s " + std::to_string(a.image_width) + "x" +
                                 std::to_string(a.image_height)));
  }
  return logs;
}

}  // namespace tribors::tools
