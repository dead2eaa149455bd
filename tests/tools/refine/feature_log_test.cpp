// Feature logs (.trfl): exact round trip, combined logs, and every kind of damage named by file,
// record and byte offset.
#include "tools/refine/feature_log.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "core/util/crc32.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools {
namespace {

using ::testing::HasSubstr;

FeatureLogInfo TestInfo(std::uint32_t crc = 0xC0FFEE01u) {
  FeatureLogInfo info;
  info.model_crc = crc;
  info.model_bytes = 123456;
  info.model_name = "cube.trbm";
  info.image_width = 640;
  info.image_height = 480;
  return info;
}

/// A frame with `ns` segments (coordinates exact in float32) and `nm` matches.
FeatureFrame TestFrame(std::uint64_t id, int ns, int nm) {
  FeatureFrame f;
  f.image = "/data/run1/image" + std::to_string(id) + ".pgm";
  f.frame_id = id;
  f.object = static_cast<std::uint32_t>(id % 2);
  f.view_class = static_cast<std::uint32_t>(7 + id);
  f.camera_from_model = Pose::FromRvecT({0.1 * id, -0.7, 0.3}, {0.01 * id, -0.02, 0.5});
  f.score = 0.8125f - 0.01f * id;
  for (int i = 0; i < ns; ++i)
    f.segments.push_back({0.25 * i, 479.75 - i, 639.5 - 0.5 * i, 0.125 * i + id});
  for (int i = 0; i < nm; ++i)
    f.matches.push_back({static_cast<std::uint32_t>(3 * i + 1),
                         static_cast<std::uint32_t>((ns - 1 - 2 * i + ns) % ns)});
  return f;
}

std::string Path(const std::string& name) {
  return tribors::test::TempDir() + "/" + name;
}

std::vector<std::uint8_t> ReadBytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

void WriteBytes(const std::string& path, const std::vector<std::uint8_t>& bytes, std::size_t n) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(n));
}

void WriteLog(const std::string& path, const std::vector<FeatureFrame>& frames,
              const FeatureLogInfo& info = TestInfo()) {
  FeatureLogWriter w(path, info);
  for (const FeatureFrame& f : frames)
    w.Append(f);
  EXPECT_EQ(w.count(), frames.size());
  w.Close();
}

/// The message of the InputError LoadFeatureLog throws ("" when it does not).
std::string LoadError(const std::string& path, bool allow_truncated_tail = true) {
  try {
    LoadFeatureLog(path, allow_truncated_tail);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

/// Recomputes the payload and header CRCs of the record at `offset` (after a deliberate edit).
void Resign(std::vector<std::uint8_t>& bytes, std::size_t offset) {
  FeatureRecordHeader rh;
  std::memcpy(&rh, bytes.data() + offset, sizeof(rh));
  rh.payload_crc = Crc32(bytes.data() + offset + sizeof(rh), rh.record_bytes - sizeof(rh));
  rh.header_crc = Crc32(&rh, offsetof(FeatureRecordHeader, header_crc));
  std::memcpy(bytes.data() + offset, &rh, sizeof(rh));
}

void ResignHeader(std::vector<std::uint8_t>& bytes) {
  FeatureLogHeader h;
  std::memcpy(&h, bytes.data(), sizeof(h));
  h.header_crc = Crc32(&h, offsetof(FeatureLogHeader, header_crc));
  std::memcpy(bytes.data(), &h, sizeof(h));
}

void ExpectSameFrame(const FeatureFrame& a, const FeatureFrame& b) {
  EXPECT_EQ(a.image, b.image);
  EXPECT_EQ(a.frame_id, b.frame_id);
  EXPECT_EQ(a.object, b.object);
  EXPECT_EQ(a.view_class, b.view_class);
  EXPECT_EQ(a.camera_from_model.R, b.camera_from_model.R);  // doubles stored bit for bit
  EXPECT_EQ(a.camera_from_model.t, b.camera_from_model.t);
  EXPECT_EQ(a.score, b.score);
  ASSERT_EQ(a.segments.size(), b.segments.size());
  for (std::size_t i = 0; i < a.segments.size(); ++i) {
    EXPECT_EQ(a.segments[i].x1, b.segments[i].x1) << i;
    EXPECT_EQ(a.segments[i].y1, b.segments[i].y1) << i;
    EXPECT_EQ(a.segments[i].x2, b.segments[i].x2) << i;
    EXPECT_EQ(a.segments[i].y2, b.segments[i].y2) << i;
  }
  ASSERT_EQ(a.matches.size(), b.matches.size());
  for (std::size_t i = 0; i < a.matches.size(); ++i) {
    EXPECT_EQ(a.matches[i].edge, b.matches[i].edge) << i;
    EXPECT_EQ(a.matches[i].segment, b.matches[i].segment) << i;
  }
}

TEST(FeatureLog, RoundTripIsExact) {
  const std::vector<FeatureFrame> frames = {TestFrame(0, 40, 9), TestFrame(1, 0, 0),
                                            TestFrame(5, kMaxLoggedSegments, 12),
                                            TestFrame(6, 3, 3)};
  const std::string path = Path("roundtrip.trfl");
  WriteLog(path, frames);
  std::vector<std::string> notes;
  const FeatureLog log = LoadFeatureLog(path, false, &notes);
  EXPECT_TRUE(notes.empty()) << notes.front();
  EXPECT_EQ(log.info.model_crc, 0xC0FFEE01u);
  EXPECT_EQ(log.info.model_bytes, 123456u);
  EXPECT_EQ(log.info.model_name, "cube.trbm");
  EXPECT_EQ(log.info.image_width, 640);
  EXPECT_EQ(log.info.image_height, 480);
  ASSERT_EQ(log.frames.size(), frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    SCOPED_TRACE(i);
    ExpectSameFrame(log.frames[i], frames[i]);
  }
  // The size is exactly the header plus the records; every record 8-byte aligned.
  std::uint64_t expected = sizeof(FeatureLogHeader);
  for (const FeatureFrame& f : frames) {
    EXPECT_EQ(expected % 8, 0u);
    expected += FeatureRecordBytes(f.segments.size(), f.matches.size());
  }
  EXPECT_EQ(ReadBytes(path).size(), expected);
  FeatureLogHeader h;
  std::memcpy(&h, ReadBytes(path).data(), sizeof(h));
  EXPECT_EQ(h.record_count, frames.size());
}

TEST(FeatureLog, EmptyLogIsValid) {
  const std::string path = Path("empty.trfl");
  WriteLog(path, {});
  std::vector<std::string> notes;
  const FeatureLog log = LoadFeatureLog(path, false, &notes);
  EXPECT_TRUE(log.frames.empty());
  EXPECT_TRUE(notes.empty());
  EXPECT_EQ(log.info.model_name, "cube.trbm");
  EXPECT_EQ(ReadBytes(path).size(), sizeof(FeatureLogHeader));
}

TEST(FeatureLog, LongNamesAreTruncatedKeepingTheFileName) {
  FeatureLogInfo info = TestInfo();
  info.model_name = std::string(100, 'm') + ".trbm";
  FeatureFrame f = TestFrame(2, 5, 2);
  f.image = "/" + std::string(300, 'd') + "/image0042.pgm";
  const std::string path = Path("long.trfl");
  WriteLog(path, {f}, info);
  const FeatureLog log = LoadFeatureLog(path);
  EXPECT_EQ(log.info.model_name, std::string(63, 'm'));
  ASSERT_EQ(log.frames.size(), 1u);
  EXPECT_EQ(log.frames[0].image.size(), 127u);
  EXPECT_EQ(log.frames[0].image.substr(0, 3), "...");
  EXPECT_THAT(log.frames[0].image, ::testing::EndsWith("ddd/image0042.pgm"));
}

TEST(FeatureLog, TwoLogsOfOneModelCombineAndOfTwoModelsDoNot) {
  const std::string a = Path("a.trfl"), b = Path("b.trfl"), c = Path("c.trfl");
  WriteLog(a, {TestFrame(0, 10, 4), TestFrame(1, 12, 5)});
  WriteLog(b, {TestFrame(2, 8, 3)});
  const std::vector<FeatureLog> logs = LoadFeatureLogs({a, b});
  ASSERT_EQ(logs.size(), 2u);
  EXPECT_EQ(logs[0].frames.size(), 2u);
  ASSERT_EQ(logs[1].frames.size(), 1u);
  ExpectSameFrame(logs[1].frames[0], TestFrame(2, 8, 3));

  FeatureLogInfo other = TestInfo(0x12345678u);
  other.model_name = "cube-v2.trbm";
  WriteLog(c, {TestFrame(3, 8, 3)}, other);
  try {
    LoadFeatureLogs({a, b, c});
    ADD_FAILURE() << "logs of two models combined";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_THAT(m, HasSubstr(a));
    EXPECT_THAT(m, HasSubstr(c));
    EXPECT_THAT(m, HasSubstr("cube.trbm"));
    EXPECT_THAT(m, HasSubstr("cube-v2.trbm"));
    EXPECT_THAT(m, HasSubstr("0x12345678"));
  }
  FeatureLogInfo small = TestInfo();
  small.image_width = 320;
  WriteLog(c, {}, small);
  try {
    LoadFeatureLogs({a, c});
    ADD_FAILURE() << "logs of two image sizes combined";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("320x480"));
    EXPECT_THAT(e.what(), HasSubstr(a));
  }
}

TEST(FeatureLog, TruncationAnywhereInTheLastRecord) {
  const std::vector<FeatureFrame> frames = {TestFrame(0, 20, 6), TestFrame(1, 15, 5),
                                            TestFrame(2, 18, 7)};
  const std::string full = Path("full.trfl"), cut = Path("cut.trfl");
  WriteLog(full, frames);
  const std::vector<std::uint8_t> bytes = ReadBytes(full);
  const std::size_t last = bytes.size() - FeatureRecordBytes(18, 7);
  const std::string where = "record 2 at byte " + std::to_string(last) + ": ";
  for (std::size_t n = last; n < bytes.size(); ++n) {
    SCOPED_TRACE(n);
    WriteBytes(cut, bytes, n);
    std::vector<std::string> notes;
    const FeatureLog log = LoadFeatureLog(cut, true, &notes);
    ASSERT_EQ(log.frames.size(), 2u);
    ExpectSameFrame(log.frames[1], frames[1]);
    ASSERT_EQ(notes.size(), 1u);
    EXPECT_THAT(notes[0], HasSubstr(cut + ": " + where));
    EXPECT_THAT(LoadError(cut, false), HasSubstr(cut + ": " + where));
  }
}

TEST(FeatureLog, StaleCountIsANote) {
  // A writer killed between the record and the count update: the record is complete.
  const std::string path = Path("stale.trfl");
  WriteLog(path, {TestFrame(0, 5, 2), TestFrame(1, 5, 2)});
  std::vector<std::uint8_t> bytes = ReadBytes(path);
  const std::uint64_t one = 1;
  std::memcpy(bytes.data() + offsetof(FeatureLogHeader, record_count), &one, sizeof(one));
  ResignHeader(bytes);
  WriteBytes(path, bytes, bytes.size());
  std::vector<std::string> notes;
  EXPECT_EQ(LoadFeatureLog(path, false, &notes).frames.size(), 2u);
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_THAT(notes[0], HasSubstr("counts 1 records, the file holds 2"));
}

TEST(FeatureLog, FlippedBytesAreNamedByRecordAndOffset) {
  const std::string path = Path("flip.trfl"), bad = Path("flipped.trfl");
  WriteLog(path, {TestFrame(0, 10, 4), TestFrame(1, 12, 5), TestFrame(2, 9, 3)});
  const std::vector<std::uint8_t> bytes = ReadBytes(path);
  const std::size_t r1 = sizeof(FeatureLogHeader) + FeatureRecordBytes(10, 4);
  const std::size_t r1_end = r1 + FeatureRecordBytes(12, 5);
  const std::string where = bad + ": record 1 at byte " + std::to_string(r1) + ": ";
  for (std::size_t i = r1; i < r1_end; ++i) {
    SCOPED_TRACE(i);
    std::vector<std::uint8_t> b = bytes;
    b[i] ^= 0x10;
    WriteBytes(bad, b, b.size());
    const std::string error = LoadError(bad, true);  // damage is never a tolerated tail
    EXPECT_THAT(error, HasSubstr(where));
    if (i >= r1 + sizeof(FeatureRecordHeader))
      EXPECT_THAT(error, HasSubstr("payload CRC mismatch"));
    else if (i >= r1 + 4)
      EXPECT_THAT(error, HasSubstr("record header CRC mismatch"));
    else
      EXPECT_THAT(error, HasSubstr("bad record magic"));
  }
  // Any byte of the file header.
  for (std::size_t i = 0; i < sizeof(FeatureLogHeader); ++i) {
    SCOPED_TRACE(i);
    std::vector<std::uint8_t> b = bytes;
    b[i] ^= 0x01;
    WriteBytes(bad, b, b.size());
    const std::string error = LoadError(bad);
    EXPECT_THAT(error, HasSubstr(bad + ": "));
    if (i < 8)
      EXPECT_THAT(error, HasSubstr("bad magic"));
    else if (i == offsetof(FeatureLogHeader, version))
      EXPECT_THAT(error, HasSubstr("bad version 0"));  // 1 ^ 1
    else if (i > offsetof(FeatureLogHeader, version) + 3)
      EXPECT_THAT(error, HasSubstr("header CRC mismatch"));
    else
      EXPECT_THAT(error, HasSubstr("unsupported version"));
  }
}

TEST(FeatureLog, BadMagicVersionAndShortFiles) {
  const std::string path = Path("hdr.trfl"), bad = Path("hdr-bad.trfl");
  WriteLog(path, {TestFrame(0, 4, 2)});
  std::vector<std::uint8_t> bytes = ReadBytes(path);

  std::vector<std::uint8_t> b = bytes;
  std::memcpy(b.data(), "TRBMODEL", 8);
  WriteBytes(bad, b, b.size());
  EXPECT_THAT(LoadError(bad), HasSubstr(bad + ": not a tribors feature log (bad magic)"));

  b = bytes;
  const std::uint32_t v2 = 2;
  std::memcpy(b.data() + offsetof(FeatureLogHeader, version), &v2, sizeof(v2));
  ResignHeader(b);
  WriteBytes(bad, b, b.size());
  EXPECT_THAT(LoadError(bad), HasSubstr(bad + ": unsupported version 2 (this build reads 1)"));

  WriteBytes(bad, bytes, 100);
  EXPECT_THAT(LoadError(bad), HasSubstr("truncated header (100 bytes"));
  WriteBytes(bad, bytes, 0);
  EXPECT_THAT(LoadError(bad), HasSubstr(bad + ": empty file"));
  EXPECT_THAT(LoadError(Path("does-not-exist.trfl")), HasSubstr("does-not-exist.trfl"));
  // Bytes after the last record that do not start a record.
  b = bytes;
  b.push_back('x');
  WriteBytes(bad, b, b.size());
  EXPECT_THAT(LoadError(bad),
              HasSubstr("record 1 at byte " + std::to_string(bytes.size()) + ": bad record magic"));
}

TEST(FeatureLog, InconsistentContentsAreRejectedWithValidCrcs) {
  const std::string path = Path("content.trfl"), bad = Path("content-bad.trfl");
  WriteLog(path, {TestFrame(0, 5, 3), TestFrame(1, 6, 3)});
  const std::vector<std::uint8_t> bytes = ReadBytes(path);
  const std::size_t r1 = sizeof(FeatureLogHeader) + FeatureRecordBytes(5, 3);
  const std::size_t matches = r1 + sizeof(FeatureRecordHeader) + 6 * sizeof(FeatureLogSegment);
  const std::string where = bad + ": record 1 at byte " + std::to_string(r1) + ": ";
  auto with_match = [&](int i, std::uint32_t edge, std::uint32_t segment) {
    std::vector<std::uint8_t> b = bytes;
    const FeatureLogMatch m{edge, segment};
    std::memcpy(b.data() + matches + i * sizeof(m), &m, sizeof(m));
    Resign(b, r1);
    WriteBytes(bad, b, b.size());
    return LoadError(bad, true);
  };
  EXPECT_THAT(with_match(1, 4, 6),
              HasSubstr(where + "match 1: segment index 6 out of range (6 segments)"));
  EXPECT_THAT(with_match(0, kMaxLoggedEdgeId, 0), HasSubstr(where + "match 0: edge id"));
  const FeatureFrame f = TestFrame(1, 6, 3);
  EXPECT_THAT(with_match(2, f.matches[0].edge, 0), HasSubstr("edge 1 matched twice"));
  EXPECT_THAT(with_match(2, 99, f.matches[0].segment), HasSubstr("matched twice"));

  // A non-finite pose.
  std::vector<std::uint8_t> b = bytes;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::memcpy(b.data() + r1 + offsetof(FeatureRecordHeader, t) + 8, &nan, sizeof(nan));
  Resign(b, r1);
  WriteBytes(bad, b, b.size());
  EXPECT_THAT(LoadError(bad), HasSubstr(where + "pose is not finite"));

  // Finite but no verified match's: the part behind the camera, a score outside [0, 1], an end
  // point near 1e30 (refine took them into a model).
  auto patched = [&](std::size_t offset, const void* value, std::size_t size) {
    std::vector<std::uint8_t> c = bytes;
    std::memcpy(c.data() + r1 + offset, value, size);
    Resign(c, r1);
    WriteBytes(bad, c, c.size());
    return LoadError(bad);
  };
  const double behind = -0.5;
  EXPECT_THAT(patched(offsetof(FeatureRecordHeader, t) + 16, &behind, sizeof behind),
              HasSubstr(where + "pose puts the part behind the camera (tz <= 0)"));
  const float low = -1e30f;
  EXPECT_THAT(patched(offsetof(FeatureRecordHeader, score), &low, sizeof low),
              HasSubstr(where + "score is not in [0, 1]"));
  const float far = 1e30f;
  EXPECT_THAT(patched(sizeof(FeatureRecordHeader), &far, sizeof far),
              HasSubstr(where + "segment 0 has an end point beyond 1e6 px"));

  // Reserved fields that are not zero, CRCs made over them: refused, in a record and in the
  // header (they were read as if zero).
  const std::uint32_t one = 1;
  EXPECT_THAT(patched(offsetof(FeatureRecordHeader, reserved), &one, sizeof one),
              HasSubstr(where + "reserved word is not zero"));
  for (const std::size_t at :
       {offsetof(FeatureLogHeader, reserved0) + 3, offsetof(FeatureLogHeader, reserved1)}) {
    b = bytes;
    b[at] = 0x5a;
    ResignHeader(b);
    WriteBytes(bad, b, b.size());
    EXPECT_THAT(LoadError(bad), HasSubstr(bad + ": header: reserved")) << at;
  }
  // A model name with an escape sequence or a newline (it reached the terminal raw), or not
  // UTF-8.
  for (const char* name : {"evil\x1b[31mRED", "two\nlines", "bad\xff"}) {
    b = bytes;
    std::memset(b.data() + offsetof(FeatureLogHeader, model_name), 0,
                sizeof(FeatureLogHeader::model_name));
    std::memcpy(b.data() + offsetof(FeatureLogHeader, model_name), name, std::strlen(name));
    ResignHeader(b);
    WriteBytes(bad, b, b.size());
    EXPECT_THAT(LoadError(bad), HasSubstr(bad + ": header: model name is not printable UTF-8"))
        << name;
  }

  // A segment count that does not fit the record size.
  b = bytes;
  const std::uint32_t seven = 7;
  std::memcpy(b.data() + r1 + offsetof(FeatureRecordHeader, segment_count), &seven, 4);
  Resign(b, r1);
  WriteBytes(bad, b, b.size());
  EXPECT_THAT(LoadError(bad), HasSubstr(where + "record size"));
}

TEST(FeatureLog, WriterRefusesWhatTheReaderWouldReject) {
  const std::string path = Path("refuse.trfl");
  FeatureLogWriter w(path, TestInfo());
  w.Append(TestFrame(0, 4, 2));
  FeatureFrame too_many = TestFrame(1, kMaxLoggedSegments + 1, 2);
  EXPECT_THROW(w.Append(too_many), InputError);
  FeatureFrame out_of_range = TestFrame(2, 4, 2);
  out_of_range.matches[1].segment = 4;
  try {
    w.Append(out_of_range);
    ADD_FAILURE() << "bad frame written";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path + ": frame 2"));
    EXPECT_THAT(e.what(), HasSubstr("segment index 4 out of range"));
  }
  FeatureFrame not_rotation = TestFrame(3, 4, 2);
  not_rotation.camera_from_model.R(0, 0) += 0.01;
  EXPECT_THROW(w.Append(not_rotation), InputError);
  EXPECT_EQ(w.count(), 1u);
  w.Append(TestFrame(4, 4, 2));
  w.Close();
  std::vector<std::string> notes;
  const FeatureLog log = LoadFeatureLog(path, false, &notes);
  ASSERT_EQ(log.frames.size(), 2u);
  EXPECT_EQ(log.frames[1].frame_id, 4u);
  EXPECT_TRUE(notes.empty());
  EXPECT_THROW(FeatureLogWriter("/nonexistent-dir/x.trfl", TestInfo()), InputError);
}

}  // namespace
}  // namespace tribors::tools
