// Source URIs: the generic syntax, per-scheme options, and one clear message per bad URI.
#include "drivers/camera/uri.hpp"

#include <gtest/gtest.h>

#include <filesystem>

#include "drivers/camera/replay_source.hpp"
#include "tests/support/test_paths.hpp"

namespace tribors::camera {
namespace {

TEST(SourceUri, ParsesSchemeTargetAndOptions) {
  SourceUri u;
  std::string error;
  ASSERT_EQ(ParseSourceUri("replay:/data/run.trrec?pace=fast&loop=1", &u, &error), 0) << error;
  EXPECT_EQ(u.scheme, "replay");
  EXPECT_EQ(u.target, "/data/run.trrec");
  ASSERT_EQ(u.options.size(), 2u);
  EXPECT_EQ(*u.option("pace"), "fast");
  EXPECT_EQ(*u.option("loop"), "1");
  EXPECT_EQ(u.option("speed"), nullptr);

  ASSERT_EQ(ParseSourceUri("images:/seq/image%04d.pgm", &u, &error), 0);
  EXPECT_EQ(u.target, "/seq/image%04d.pgm");  // verbatim, no percent decoding
  ASSERT_EQ(ParseSourceUri("gige:192.168.1.20", &u, &error), 0);
  EXPECT_EQ(u.target, "192.168.1.20");
  ASSERT_EQ(ParseSourceUri("gige:Basler-acA1300-21745432:x", &u, &error), 0);
  EXPECT_EQ(u.target, "Basler-acA1300-21745432:x");
}

struct BadUri {
  const char* uri;
  const char* message_part;
};

class BadUris : public ::testing::TestWithParam<BadUri> {};

TEST_P(BadUris, AreRejectedWithAClearMessage) {
  std::string error;
  auto source = CreateFrameSource(GetParam().uri, &error);
  EXPECT_EQ(source, nullptr);
  EXPECT_NE(error.find(GetParam().message_part), std::string::npos) << error;
  // The message quotes the URI and is one line.
  std::string quoted(1, '\'');
  quoted.append(GetParam().uri);
  quoted.push_back('\'');
  EXPECT_NE(error.find(quoted), std::string::npos) << error;
  EXPECT_EQ(error.find('\n'), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(
    All, BadUris,
    ::testing::Values(
        BadUri{"", "empty"}, BadUri{"/data/run.trrec", "no scheme"},
        BadUri{"rtsp://cam/stream", "unknown scheme 'rtsp'"}, BadUri{"replay:", "missing target"},
        BadUri{"gige:", "serial, IP address or device id"}, BadUri{"v4l2:", "device node"},
        BadUri{"v4l2:video0", "under /dev/"}, BadUri{"replay:/r.trrec?", "empty option list"},
        BadUri{"replay:/r.trrec?pace", "malformed option 'pace'"},
        BadUri{"replay:/r.trrec?=fast", "malformed option"},
        BadUri{"replay:/r.trrec?pace=", "malformed option"},
        BadUri{"replay:/r.trrec?pace=fast&", "trailing '&'"},
        BadUri{"replay:/r.trrec?pace=fast&pace=recorded", "given twice"},
        BadUri{"replay:/r.trrec?pace=slow", "pace='slow': expected recorded or fast"},
        BadUri{"replay:/r.trrec?loop=2", "loop='2': expected 0 or 1"},
        BadUri{"replay:/r.trrec?speed=0", "speed='0'"},
        BadUri{"replay:/r.trrec?speed= 2", "speed=' 2': expected a factor"},
        BadUri{"replay:/r.trrec?speed=0x2", "speed='0x2'"},
        BadUri{"replay:/r.trrec?speed=+2", "speed='+2'"},
        BadUri{"replay:/r.trrec?speed=2 ", "speed='2 '"},
        BadUri{"replay:/r.trrec?speed=nan", "speed='nan'"},
        BadUri{"replay:/r.trrec?max_gap=-1", "max_gap='-1': expected seconds in [0, 1e6]"},
        BadUri{"images:/seq?rate=inf", "rate='inf'"},
        BadUri{"replay:/r.trrec?rate=5", "unknown option 'rate' for replay"},
        BadUri{"images:/seq?start=-1", "start='-1'"},
        BadUri{"images:/seq?rate=fast", "rate='fast'"},
        BadUri{"images:/seq?rate=1e-300", "rate='1e-300': expected frames per second in [0.001"},
        BadUri{"v4l2:/dev/video0?format=mjpeg", "format='mjpeg': expected auto, grey, y16 or yuyv"},
        BadUri{"gige:GV01?packet_size=12", "packet_size='12'"},
        BadUri{"gige:GV01?resend=maybe", "resend='maybe'"},
        BadUri{"gige:GV01?reconnect_ms=500&reconnect_max_ms=100", "reconnect_max_ms must be"}));

// A control character (a "\n" or "\u0000" in a config string) is refused where it is, and the
// message shows it escaped, so it stays one line. A NUL would otherwise cut the path short.
TEST(SourceUri, ControlCharactersAreRefusedAndShownEscaped) {
  const struct {
    std::string uri;
    const char* message;
  } cases[] = {
      {"replay:/data/a\nb.trrec",
       "camera URI 'replay:/data/a\\nb.trrec': control character '\\n' at byte 14"},
      {std::string("replay:/data/a.trrec\0junk", 25), "control character '\\x00' at byte 20"},
      {"gige:GV01?format=mono8\r", "control character '\\r' at byte 22"},
      {"images:/seq\t/x.pgm", "'images:/seq\\t/x.pgm': control character '\\t' at byte 11"},
      {"v4l2:/dev/video0\x7f", "control character '\\x7f' at byte 16"},
  };
  for (const auto& c : cases) {
    std::string error;
    EXPECT_EQ(CreateFrameSource(c.uri, &error), nullptr) << c.message;
    EXPECT_NE(error.find(c.message), std::string::npos) << error;
    EXPECT_EQ(error.find_first_of(std::string("\n\r\0", 3)), std::string::npos) << error;
  }
  // Bytes of UTF-8 text are printable: a path with them is taken as it is.
  std::string error;
  EXPECT_NE(CreateFrameSource("replay:/data/Prüfstand/a.trrec", &error), nullptr) << error;
}

// What a replay: or images: camera reads, for the checks that an output is none of it.
TEST(SourceUri, SourceReadsFileNamesTheRecordingTheImageAndTheSequencesFiles) {
  const std::string dir = tribors::test::TempDir() + "/reads";
  std::filesystem::create_directories(dir + "/seq");
  // "among ..." for a file the images: camera would read as a frame, "is ..." for its own file.
  auto reads = [](const std::string& uri, const std::string& path) {
    SourceUri u;
    std::string error;
    EXPECT_EQ(ParseSourceUri(uri, &u, &error), 0) << error;
    const SourceFileUse use = SourceReadsFile(u, path);
    EXPECT_EQ(static_cast<bool>(use), !use.what.empty());
    return use.kind == SourceFileUse::kNone    ? std::string()
           : use.kind == SourceFileUse::kReads ? "is " + use.what
                                               : "among " + use.what;
  };
  EXPECT_EQ(reads("replay:/d/run.trrec", "/d/x/../run.trrec"), "is the replay camera's recording");
  EXPECT_EQ(reads("replay:/d/run.trrec", "/d/other.trrec"), "");
  EXPECT_EQ(reads("images:/d/a.pgm", "/d/a.pgm"), "is the images camera's image");
  EXPECT_EQ(reads("images:" + dir + "/seq", dir + "/seq/new.pgm"),
            "among the images camera's .pgm files");
  EXPECT_EQ(reads("images:" + dir + "/seq", dir + "/seq/run.trrec"), "");
  EXPECT_EQ(reads("images:" + dir + "/seq/f%04d.pgm", dir + "/seq/f0001.pgm"),
            "among the images camera's .pgm files");
  EXPECT_EQ(reads("images:" + dir + "/seq/f%04d.pgm", dir + "/f0001.pgm"), "");
  EXPECT_EQ(reads("v4l2:/dev/video0", "/dev/video0"), "");
}

TEST(SourceUri, FactoryMakesTheRightKindUnopened) {
  std::string error;
  for (const char* uri : {"replay:/r.trrec?pace=fast&loop=1&speed=2", "images:/seq/%03d.pgm?rate=5",
                          "v4l2:/dev/video0?format=yuyv", "gige:GV01?packet_size=1400&resend=0"}) {
    auto source = CreateFrameSource(uri, &error);
    ASSERT_NE(source, nullptr) << uri << ": " << error;
    EXPECT_EQ(source->state(), SourceState::kClosed);
    EXPECT_EQ(source->info().uri, uri);
  }
  auto replay = CreateFrameSource("replay:/r.trrec?pace=fast", &error);
  EXPECT_EQ(replay->info().kind, "replay");
  EXPECT_EQ(CreateFrameSource("gige:x", nullptr)->info().kind, "gige");
}

}  // namespace
}  // namespace tribors::camera
