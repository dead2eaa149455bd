// The `tribors` command line contract: every kind of bad input gives a one-line message naming
// the file/option/value and a non-zero exit; good input gives the documented output.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "tests/support/run_command.hpp"
#include "tests/support/test_paths.hpp"

namespace {

using CliRun = tribors::test::CommandRun;
using tribors::test::Tribors;

int Lines(const std::string& s) {
  int n = 0;
  for (char c : s)
    n += (c == '\n');
  return n;
}

void ExpectOneLineError(const CliRun& r, const std::string& must_name) {
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(Lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find(must_name), std::string::npos) << "stderr: " << r.err;
}

TEST(Cli, HelpListsTheSubcommands) {
  const CliRun r = Tribors("--help");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* cmd : {"cad", "render", "lines"})
    EXPECT_NE(r.out.find(cmd), std::string::npos) << cmd;
}

TEST(Cli, UnknownSubcommandAndOptionAreUsageErrors) {
  ExpectOneLineError(Tribors("frobnicate"), "frobnicate");
  ExpectOneLineError(Tribors("lines --no-such-option x.pgm"), "--no-such-option");
}

TEST(Cli, MissingAndUndecodableImages) {
  ExpectOneLineError(Tribors("lines --json /nonexistent/frame.pgm"), "/nonexistent/frame.pgm");
  const std::string junk = tribors::test::TempDir() + "/junk.pgm";
  std::ofstream(junk) << "P5\n640 480\n255\nshort";
  ExpectOneLineError(Tribors("lines --json " + junk), junk);
}

TEST(Cli, LinesJsonContract) {
  const std::string a = tribors::test::VispPath("mbt/cube/image0000.pgm");
  const std::string b = tribors::test::VispPath("mbt/cube/image0001.pgm");
  const CliRun r = Tribors("lines --json " + a + " " + b);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::istringstream in(r.out);
  std::string line;
  std::vector<nlohmann::json> objs;
  while (std::getline(in, line))
    objs.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(objs.size(), 2u);
  EXPECT_EQ(objs[0]["image"], a);
  EXPECT_EQ(objs[1]["image"], b);
  for (const auto& o : objs) {
    ASSERT_TRUE(o["segments"].is_array());
    EXPECT_GT(o["segments"].size(), 20u);
    for (const auto& s : o["segments"]) {
      ASSERT_EQ(s.size(), 4u);
      for (int i = 0; i < 4; ++i) {
        EXPECT_GE(s[i].get<double>(), -0.5);
        EXPECT_LE(s[i].get<double>(), (i % 2 == 0 ? 639.5 : 479.5));
      }
    }
    EXPECT_GE(o["time_ms"].get<double>(), 0.0);
  }
}

TEST(Cli, CadErrorsNameFileAndLine) {
  const std::string bad = tribors::test::TempDir() + "/bad.cao";
  std::ofstream(bad) << "V1\n3\n0 0 0\n1 0 0\n";  // three points announced, two given
  const CliRun r = Tribors("cad info " + bad);
  ExpectOneLineError(r, bad + ":");
  ExpectOneLineError(Tribors("cad info /nonexistent/part.stl"), "/nonexistent/part.stl");
  ExpectOneLineError(Tribors("cad info " + tribors::test::SourceDir() + "/README.md"), "README.md");
}

TEST(Cli, RenderValidatesOptions) {
  const std::string part = tribors::test::SourceDir() + "/config/parts/bracket.cao";
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string out = tribors::test::TempDir() + "/render";
  ExpectOneLineError(Tribors("render " + part + " --camera " + cam + " -o " + out +
                             " --views 2 --distance 0.5:0.2"),
                     "0.5:0.2");
  ExpectOneLineError(Tribors("render " + part + " --camera /nonexistent.yaml -o " + out),
                     "/nonexistent.yaml");
}

TEST(Cli, RenderThenLinesOnTheSamplePart) {
  const std::string part = tribors::test::SourceDir() + "/config/parts/bracket.cao";
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string out = tribors::test::TempDir() + "/render_ok";
  const CliRun r = Tribors("render " + part + " --camera " + cam + " -o " + out +
                           " --views 2 --seed 3 --format png");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const CliRun l =
      Tribors("lines --json " + out + "/render_00000.png --overlay " + out + "/ov.png");
  ASSERT_EQ(l.exit_code, 0) << l.err;
  const auto o = nlohmann::json::parse(l.out.substr(0, l.out.find('\n')));
  EXPECT_GE(o["segments"].size(), 6u);  // the bracket shows at least 6 straight edges
  EXPECT_TRUE(std::ifstream(out + "/ov.png").good());
}

}  // namespace

namespace {

TEST(Cli, TrainModelInfoDetectContract) {
  const std::string cube = tribors::test::VispPath("mbt/cube.cao");
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string model = tribors::test::TempDir() + "/cube.trbm";
  const CliRun t = Tribors("train " + cube + " -o " + model + " --camera " + cam +
                           " --distance 0.4:0.65 --views 40 --renders 6 --seed 3 --quiet");
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("view classes"), std::string::npos);

  const CliRun info = Tribors("model info --json " + model);
  ASSERT_EQ(info.exit_code, 0) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  EXPECT_EQ(j["objects"][0]["name"], "cube");
  EXPECT_EQ(j["objects"][0]["symmetry"], "cube");
  EXPECT_GT(j["objects"][0]["view_classes"].size(), 2u);
  EXPECT_EQ(j["metadata"]["seed"], 3);

  const std::string a = tribors::test::VispPath("mbt/cube/image0000.pgm");
  const CliRun d = Tribors("detect --model " + model + " --camera " + cam + " " + a + " " + a);
  ASSERT_EQ(d.exit_code, 0) << d.err;
  std::istringstream in(d.out);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    const auto o = nlohmann::json::parse(line);
    EXPECT_EQ(o["image"], a);
    ASSERT_TRUE(o["status"] == "match" || o["status"] == "reject") << line;
    if (o["status"] == "match") {
      EXPECT_EQ(o["object"], "cube");
      EXPECT_EQ(o["pose"]["R"].size(), 9u);
      EXPECT_EQ(o["pose"]["t"].size(), 3u);
      EXPECT_GT(o["lines_matched"].get<int>(), 3);
    } else {
      EXPECT_TRUE(o["reason"].is_string());
    }
    EXPECT_GE(o["time_ms"].get<double>(), 0.0);
    ++n;
  }
  EXPECT_EQ(n, 2);
}

TEST(Cli, ModelAndDetectInputErrors) {
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  // Not a model file.
  ExpectOneLineError(Tribors("model info " + cam), cam);
  // A truncated model file.
  const std::string bad = tribors::test::TempDir() + "/truncated.trbm";
  std::ofstream(bad) << "TRBMODEL";
  ExpectOneLineError(Tribors("model info " + bad), "truncated");
  ExpectOneLineError(Tribors("train /nonexistent.cao -o x.trbm --camera " + cam),
                     "/nonexistent.cao");
  ExpectOneLineError(Tribors("train " + tribors::test::VispPath("mbt/cube.cao") +
                             " -o x.trbm --camera " + cam + " --views 3"),
                     "--views");
}

}  // namespace

namespace {

TEST(Cli, CaptureRecordingInfoAndExport) {
  const std::string rec = tribors::test::TempDir() + "/run.trrec";
  const std::string uri = "images:" + tribors::test::VispPath("mbt/cube/image%04d.pgm");
  const CliRun c = Tribors("capture --camera '" + uri + "' --frames 12 -o " + rec);
  ASSERT_EQ(c.exit_code, 0) << c.err;
  const CliRun i = Tribors("recording info " + rec);
  ASSERT_EQ(i.exit_code, 0) << i.err;
  EXPECT_NE(i.out.find("640x480"), std::string::npos) << i.out;
  EXPECT_NE(i.out.find("good:        12"), std::string::npos) << i.out;
  const std::string dir = tribors::test::TempDir() + "/exported";
  ASSERT_EQ(Tribors("recording export " + rec + " -o " + dir).exit_code, 0);
  EXPECT_TRUE(std::ifstream(dir + "/frame000011.pgm").good());
  ExpectOneLineError(Tribors("capture --camera bogus:xyz --frames 3 -o " + rec), "bogus");
  ExpectOneLineError(Tribors("recording info /nonexistent.trrec"), "/nonexistent.trrec");
}

}  // namespace
