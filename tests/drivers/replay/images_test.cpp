// ImagesSource and the strict PGM reader: a printf pattern over the ViSP cube sequence, a
// directory, 16-bit files, malformed files as frame-level errors.
#include "drivers/camera/images_source.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <vector>

#include "drivers/camera/pgm.hpp"
#include "drivers/camera/uri.hpp"
#include "tests/support/test_paths.hpp"

namespace tribors::camera {
namespace {

namespace fs = std::filesystem;

std::vector<std::uint8_t> ReadFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<std::uint8_t>((std::istreambuf_iterator<char>(f)),
                                   std::istreambuf_iterator<char>());
}

void WriteFile(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f << bytes;
}

TEST(Pgm, ParsesStrictP5AndRejectsTheRest) {
  char why[128];
  PgmInfo info;
  const std::string ok = std::string("P5\n# comment\n3 2\n255\n") + std::string(6, '\x07');
  ASSERT_EQ(ParsePgm(reinterpret_cast<const std::uint8_t*>(ok.data()), ok.size(), &info, why,
                     sizeof(why)),
            0)
      << why;
  EXPECT_EQ(info.width, 3);
  EXPECT_EQ(info.height, 2);
  EXPECT_EQ(info.maxval, 255);
  EXPECT_EQ(info.data_offset, ok.size() - 6);
  const std::string wide = std::string("P5 2 1 65535\n") + std::string(4, '\x01');
  ASSERT_EQ(ParsePgm(reinterpret_cast<const std::uint8_t*>(wide.data()), wide.size(), &info, why,
                     sizeof(why)),
            0);
  EXPECT_EQ(info.bytes_per_sample(), 2);

  struct Bad {
    std::string bytes;
    const char* part;
  };
  const std::vector<Bad> bad = {
      {"P2\n3 2\n255\n", "magic P5"},
      {"P6\n3 2\n255\n" + std::string(18, 'x'), "magic P5"},
      {"P5\n0 2\n255\n", "width"},
      {"P5\n3\n", "height"},
      {"P5\n3 2\n70000\n", "maxval"},
      {"P5\n3 2\n255", "one whitespace"},
      {"P5\n3 2\n255\n" + std::string(5, 'x'), "truncated: 5 of 6"},
      {"P5\n3 2\n255\n" + std::string(7, 'x'), "1 trailing bytes"},
  };
  for (const Bad& b : bad) {
    EXPECT_EQ(ParsePgm(reinterpret_cast<const std::uint8_t*>(b.bytes.data()), b.bytes.size(), &info,
                       why, sizeof(why)),
              -EINVAL)
        << b.bytes;
    EXPECT_NE(std::string(why).find(b.part), std::string::npos) << why;
  }
}

TEST(Pgm, WriteThenReadIsExact) {
  const std::string path = tribors::test::TempDir() + "/w8.pgm";
  std::uint8_t px[2][5] = {{1, 2, 3, 99, 99}, {4, 5, 6, 99, 99}};
  ASSERT_EQ(WritePgm(path.c_str(), &px[0][0], 3, 2, 5, 1), 0);
  std::uint8_t buffer[256];
  PgmInfo info;
  std::size_t size = 0;
  char why[128];
  ASSERT_EQ(ReadPgmFile(path.c_str(), buffer, sizeof(buffer), &size, &info, why, sizeof(why)), 0)
      << why;
  EXPECT_EQ(info.width, 3);
  const std::uint8_t expected[6] = {1, 2, 3, 4, 5, 6};
  EXPECT_EQ(std::memcmp(buffer + info.data_offset, expected, 6), 0);
  EXPECT_EQ(ReadPgmFile(path.c_str(), buffer, 8, &size, &info, why, sizeof(why)), -EFBIG);
}

TEST(Images, PrintfPatternOverTheVispCubeSequence) {
  ASSERT_TRUE(tribors::test::HaveVisp())
      << "visp-images-data is not installed (tools/setup-debian.sh)";
  const std::string pattern = tribors::test::VispPath("mbt/cube/image%04d.pgm");
  std::string error;
  auto source = CreateFrameSource("images:" + pattern + "?start=0", &error);
  ASSERT_NE(source, nullptr) << error;
  ASSERT_EQ(source->open(), 0) << source->reason();
  EXPECT_EQ(source->info().native_width, 640);
  EXPECT_EQ(source->info().native_height, 480);
  EXPECT_GT(static_cast<ImagesSource*>(source.get())->size(), 100u);
  StreamConfig config;
  ASSERT_EQ(source->configure(config, nullptr), 0);
  ASSERT_EQ(source->start(), 0);
  OwnedFrame frame(source->frame_bytes());
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(source->grab(frame.slot(), 1000), 0) << source->reason();
    EXPECT_EQ(frame.slot().frame_id, static_cast<std::uint64_t>(i));
    char name[64];
    std::snprintf(name, sizeof(name), "mbt/cube/image%04d.pgm", i);
    const auto file = ReadFile(tribors::test::VispPath(name));
    ASSERT_EQ(file.size(), 15u + 640u * 480u);
    EXPECT_EQ(std::memcmp(frame.slot().data, file.data() + 15, 640 * 480), 0) << name;
  }
}

TEST(Images, PatternStartsAtOneWhenZeroIsMissing) {
  const std::string dir = tribors::test::TempDir() + "/from_one";
  fs::create_directories(dir);
  std::uint8_t px[4] = {1, 2, 3, 4};
  for (int i = 1; i <= 3; ++i) {
    px[0] = static_cast<std::uint8_t>(i);
    const std::string p = dir + "/f" + std::to_string(i) + ".pgm";
    ASSERT_EQ(WritePgm(p.c_str(), px, 2, 2, 2, 1), 0);
  }
  ImagesSource source(dir + "/f%d.pgm", {});
  ASSERT_EQ(source.open(), 0) << source.reason();
  EXPECT_EQ(source.size(), 3u);
  ASSERT_EQ(source.start(), 0);
  OwnedFrame frame(4);
  for (int i = 1; i <= 3; ++i) {
    ASSERT_EQ(source.grab(frame.slot(), 100), 0);
    EXPECT_EQ(frame.slot().frame_id, static_cast<std::uint64_t>(i));
    EXPECT_EQ(frame.slot().data[0], i);
  }
  EXPECT_EQ(source.grab(frame.slot(), 100), -ENODATA);
}

TEST(Images, DirectoryIsSortedSkipsOtherFilesAndReportsBadImages) {
  const std::string dir = tribors::test::TempDir() + "/seqdir";
  fs::create_directories(dir);
  std::uint8_t px[6];
  for (int i = 0; i < 4; ++i) {
    std::memset(px, 10 * i, sizeof(px));
    const std::string p = dir + "/img_" + std::to_string(i) + ".pgm";
    ASSERT_EQ(WritePgm(p.c_str(), px, 3, 2, 3, 1), 0);
  }
  WriteFile(dir + "/notes.txt", "not an image");
  WriteFile(dir + "/img_1.pgm", "P5\n3 2\n255\n\x01\x02");  // truncated
  std::memset(px, 7, sizeof(px));
  ASSERT_EQ(WritePgm((dir + "/img_2.pgm").c_str(), px, 2, 3, 2, 1), 0);  // wrong size

  std::string error;
  auto source = CreateFrameSource("images:" + dir + "?loop=1", &error);
  ASSERT_NE(source, nullptr) << error;
  ASSERT_EQ(source->open(), 0) << source->reason();
  ASSERT_EQ(source->start(), 0);
  OwnedFrame frame(6);
  std::vector<int> codes;
  for (int i = 0; i < 8; ++i) {
    codes.push_back(source->grab(frame.slot(), 100));
    if (codes.back() == 0) {
      EXPECT_EQ(frame.slot().data[0], 10 * (i % 4)) << i;
    }
    if (i == 1) {
      EXPECT_NE(std::string(source->reason()).find("img_1.pgm: PGM data truncated"),
                std::string::npos)
          << source->reason();
    }
    if (i == 2) {
      EXPECT_NE(std::string(source->reason()).find("image is 2x3, the sequence is 3x2"),
                std::string::npos)
          << source->reason();
    }
  }
  EXPECT_EQ(codes, (std::vector<int>{0, -EBADMSG, -EBADMSG, 0, 0, -EBADMSG, -EBADMSG, 0}));
  EXPECT_EQ(source->stats().bad, 4u);
}

/// The first frame of the images: camera on `path`, 8-bit, `bytes` long (the image's size).
std::vector<std::uint8_t> FirstGrey8Frame(const std::string& path, std::size_t bytes) {
  ImagesSource source(path, {});
  EXPECT_EQ(source.open(), 0) << source.reason();
  EXPECT_EQ(source.start(), 0) << source.reason();
  OwnedFrame frame(bytes);
  EXPECT_EQ(source.grab(frame.slot(), 100), 0) << source.reason();
  return {frame.slot().data, frame.slot().data + bytes};
}

TEST(Images, SixteenBitFilesAreScaledOrDeliveredAsGrey16) {
  const std::string path = tribors::test::TempDir() + "/deep.pgm";
  // maxval 4095 (12 bits), big-endian samples 0, 16, 4095.
  WriteFile(path, std::string("P5\n3 1\n4095\n") + std::string("\x00\x00\x00\x10\x0f\xff", 6));
  EXPECT_EQ(FirstGrey8Frame(path, 3), (std::vector<std::uint8_t>{0, 1, 255}));  // 16 >> 4 = 1
  {
    ImagesSource source(path, {});
    ASSERT_EQ(source.open(), 0);
    StreamConfig config;
    config.pixel_format = PixelFormat::kGrey16;
    ASSERT_EQ(source.configure(config, nullptr), 0);
    ASSERT_EQ(source.start(), 0);
    OwnedFrame frame(6);
    ASSERT_EQ(source.grab(frame.slot(), 100), 0);
    EXPECT_EQ(frame.slot().format, PixelFormat::kGrey16);
    std::uint16_t v[3];
    std::memcpy(v, frame.slot().data, 6);
    EXPECT_EQ(v[0], 0);
    EXPECT_EQ(v[1], 16 << 4);
    EXPECT_EQ(v[2], 0xFFF0);
  }
}

// An 8-bit PGM of maxval 15 (4 bits) came out as 0..15 of 255 (17 times too dark); its samples
// go to the top of the byte as those of a 12-bit PGM do (maxval 100: 7 bits, one place up). A
// sample above maxval saturates.
TEST(Images, EightBitFilesOfASmallMaxvalAreScaledLikeDeepOnes) {
  const std::string path = tribors::test::TempDir() + "/shallow.pgm";
  WriteFile(path, std::string("P5\n4 1\n15\n") + std::string("\x00\x01\x0f\x14", 4));
  // 20 > maxval 15 saturates.
  EXPECT_EQ(FirstGrey8Frame(path, 4), (std::vector<std::uint8_t>{0, 16, 240, 255}));
  const std::string seven = tribors::test::TempDir() + "/seven.pgm";
  WriteFile(seven, std::string("P5\n2 1\n100\n") + std::string("\x32\x64", 2));
  EXPECT_EQ(FirstGrey8Frame(seven, 2), (std::vector<std::uint8_t>{100, 200}));
}

TEST(Images, RatePacesTheSequence) {
  const std::string dir = tribors::test::TempDir() + "/rate";
  fs::create_directories(dir);
  std::uint8_t px[1] = {0};
  for (int i = 0; i < 5; ++i)
    ASSERT_EQ(WritePgm((dir + "/" + std::to_string(i) + ".pgm").c_str(), px, 1, 1, 1, 1), 0);
  ImagesSource source(dir, {50.0, false, -1});  // 20 ms per frame
  ASSERT_EQ(source.open(), 0);
  ASSERT_EQ(source.start(), 0);
  OwnedFrame frame(1);
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 5; ++i)
    ASSERT_EQ(source.grab(frame.slot(), 1000), 0);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GE(s, 0.080 - 0.002);
  EXPECT_LT(s, 0.080 + 0.5);
}

// Bad images take their slot of the rate, but only since the last start(): after bad files,
// stop() and start() the next good one comes in its slot, not 5 slots (500 ms) later.
TEST(Images, RateCountsFromTheLastStart) {
  const std::string dir = tribors::test::TempDir() + "/rate_restart";
  fs::create_directories(dir);
  std::uint8_t px[1] = {0};
  for (int i = 0; i < 10; ++i) {  // 1-5 bad (not P5), the others good
    const std::string path = dir + "/" + std::to_string(i) + ".pgm";
    if (i >= 1 && i <= 5) {
      std::FILE* f = std::fopen(path.c_str(), "wb");
      ASSERT_NE(f, nullptr);
      std::fputs("P2 1 1 255 0\n", f);
      std::fclose(f);
    } else {
      ASSERT_EQ(WritePgm(path.c_str(), px, 1, 1, 1, 1), 0);
    }
  }
  ImagesSource source(dir, {10.0, false, -1});  // 100 ms per image
  ASSERT_EQ(source.open(), 0);
  ASSERT_EQ(source.start(), 0);
  OwnedFrame frame(1);
  ASSERT_EQ(source.grab(frame.slot(), 1000), 0);
  for (int i = 0; i < 5; ++i)
    ASSERT_EQ(source.grab(frame.slot(), 1000), -EBADMSG);
  ASSERT_EQ(source.stop(), 0);
  ASSERT_EQ(source.start(), 0);  // from the first image again
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(source.grab(frame.slot(), 1000), 0);
  for (int i = 0; i < 5; ++i)
    ASSERT_EQ(source.grab(frame.slot(), 1000), -EBADMSG);
  // Image 6 is the 7th of this start: 6 slots (600 ms) after it; counting the first start's
  // bad images too it came 5 slots later (1.1 s).
  ASSERT_EQ(source.grab(frame.slot(), 2000), 0) << source.reason();
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GE(s, 0.600 - 0.002);
  EXPECT_LT(s, 1.0);
}

// A first image whose header (comments) is longer than grab()'s room for it fails open() with
// the reason; it used to open and then fail every frame.
TEST(Images, AHeaderLongerThanTheRoomForItFailsOpen) {
  const std::string dir = tribors::test::TempDir() + "/long_header";
  fs::create_directories(dir);
  std::FILE* f = std::fopen((dir + "/0.pgm").c_str(), "wb");
  ASSERT_NE(f, nullptr);
  std::fputs("P5\n", f);
  for (int i = 0; i < 100; ++i)
    std::fprintf(f, "# %s\n", std::string(60, 'c').c_str());
  std::fputs("1 1\n255\n", f);
  std::fputc(7, f);
  std::fclose(f);
  ImagesSource source(dir, {});
  EXPECT_EQ(source.open(), -EFBIG);
  EXPECT_NE(std::string(source.reason()).find("PGM header of"), std::string::npos)
      << source.reason();
}

// A sequence whose images mix 8 and 16 bits: the buffer was sized by the first image's depth,
// so a 16-bit image after an 8-bit first failed ("larger than the buffer") once the images were
// big enough (at 4 x 3 the header room hid it).
TEST(Images, ASequenceMayMixEightAndSixteenBitImages) {
  const std::string dir = tribors::test::TempDir() + "/mixed_depth";
  fs::create_directories(dir);
  std::vector<std::uint8_t> px8(100 * 100, 40);
  std::vector<std::uint8_t> px16(100 * 100 * 2);
  for (std::size_t i = 0; i < px16.size(); i += 2) {
    px16[i] = 0x00;  // little-endian 0xC800 (the writer stores big-endian)
    px16[i + 1] = 0xC8;
  }
  ASSERT_EQ(WritePgm((dir + "/a.pgm").c_str(), px8.data(), 100, 100, 100, 1), 0);
  ASSERT_EQ(WritePgm((dir + "/b.pgm").c_str(), px16.data(), 100, 100, 200, 2), 0);
  ImagesSource source(dir, {});
  ASSERT_EQ(source.open(), 0) << source.reason();
  StreamConfig config;
  ASSERT_EQ(source.configure(config, nullptr), 0) << source.reason();
  ASSERT_EQ(source.start(), 0) << source.reason();
  OwnedFrame frame(source.frame_bytes());
  ASSERT_EQ(source.grab(frame.slot(), 100), 0) << source.reason();
  EXPECT_EQ(frame.slot().data[0], 40);
  ASSERT_EQ(source.grab(frame.slot(), 100), 0) << source.reason();
  EXPECT_EQ(frame.slot().data[0], 0xC8);
}

// start= applies to a %d pattern; on a directory it was ignored silently.
TEST(Images, StartOnADirectoryIsRefused) {
  const std::string dir = tribors::test::TempDir() + "/start_dir";
  fs::create_directories(dir);
  const std::uint8_t px[1] = {9};
  ASSERT_EQ(WritePgm((dir + "/a.pgm").c_str(), px, 1, 1, 1, 1), 0);
  ImagesOptions o;
  o.start_index = 3;
  ImagesSource source(dir, o);
  EXPECT_EQ(source.open(), -EINVAL);
  EXPECT_NE(std::string(source.reason()).find("start=3 applies to a %d pattern only"),
            std::string::npos)
      << source.reason();
}

// A file larger than any PGM (a sparse file): it was read whole and ended in bad_alloc.
TEST(Images, AFileLargerThanAnyPgmIsRefusedBeforeItIsRead) {
  const std::string path = tribors::test::TempDir() + "/huge.pgm";
  {
    std::ofstream f(path, std::ios::binary);
    f << "P5\n1 1\n255\n";
  }
  if (::truncate(path.c_str(), static_cast<off_t>(9'000'000'000LL)) != 0)
    GTEST_SKIP() << "this file system takes no sparse 9 GB file";
  ImagesSource source(path, {});
  EXPECT_EQ(source.open(), -EFBIG);
  EXPECT_NE(std::string(source.reason()).find("more than a PGM of 65535 x 65535 16-bit pixels"),
            std::string::npos)
      << source.reason();
  std::remove(path.c_str());
}

TEST(Images, OpenErrorsNameTheTarget) {
  ImagesSource missing("/nonexistent/dir", {});
  EXPECT_EQ(missing.open(), -ENOENT);
  EXPECT_NE(std::string(missing.reason()).find("/nonexistent/dir"), std::string::npos);
  ImagesSource two("/tmp/a%d_%d.pgm", {});
  EXPECT_EQ(two.open(), -EINVAL);
  EXPECT_NE(std::string(two.reason()).find("exactly one integer conversion"), std::string::npos);
  ImagesSource none("/nonexistent/img%04d.pgm", {});
  EXPECT_EQ(none.open(), -ENOENT);
  EXPECT_NE(std::string(none.reason()).find("/nonexistent/img0000.pgm"), std::string::npos)
      << none.reason();
  const std::string empty = tribors::test::TempDir() + "/empty_dir";
  fs::create_directories(empty);
  ImagesSource nothing(empty, {});
  EXPECT_EQ(nothing.open(), -ENOENT);
  EXPECT_NE(std::string(nothing.reason()).find("no .pgm files"), std::string::npos);
  EXPECT_TRUE(IsIndexPattern("a%04d.pgm"));
  EXPECT_TRUE(IsIndexPattern("100%%_%d.pgm"));
  EXPECT_FALSE(IsIndexPattern("a%s.pgm"));
  EXPECT_FALSE(IsIndexPattern("plain.pgm"));
}

}  // namespace
}  // namespace tribors::camera
