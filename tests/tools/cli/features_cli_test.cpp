// `tribors detect --features` and `tribors features info` on real ViSP cube frames with a small
// model trained by the CLI: one logged frame per "match" line, stdout unchanged by logging.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/support/run_command.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/refine/feature_log.hpp"
#include "tools/train/model_builder.hpp"

namespace {

using ::testing::HasSubstr;

using CliRun = tribors::test::CommandRun;
using tribors::test::Tribors;

std::vector<nlohmann::json> JsonLines(const std::string& out) {
  std::istringstream in(out);
  std::string line;
  std::vector<nlohmann::json> objs;
  while (std::getline(in, line))
    objs.push_back(nlohmann::json::parse(line));
  return objs;
}

int Lines(const std::string& s) {
  int n = 0;
  for (char c : s)
    n += (c == '\n');
  return n;
}

/// The model trained once for all tests of this file (~10 s at --views 40 --renders 4).
const std::string& CubeModel() {
  static const std::string model = [] {
    const std::string path = tribors::test::TempDir() + "/cube.trbm";
    const CliRun t = Tribors("train " + tribors::test::VispPath("mbt/cube.cao") + " -o " + path +
                             " --camera " + tribors::test::DataPath("visp-cube/camera.yaml") +
                             " --distance 0.4:0.65 --views 40 --renders 4 --seed 3 --quiet");
    EXPECT_EQ(t.exit_code, 0) << t.err;
    return path;
  }();
  return model;
}

std::string Images() {
  std::string images;
  for (int i : {0, 1, 2, 40, 80, 120, 160, 200}) {
    char name[32];
    std::snprintf(name, sizeof(name), "mbt/cube/image%04d.pgm", i);
    images += ' ';  // not `" " + path`: g++ 12 -O3 reports a false -Wrestrict on that here
    images += tribors::test::VispPath(name);
  }
  return images;
}

TEST(FeaturesCli, DetectLogsEveryMatchAndKeepsStdout) {
  const std::string& model = CubeModel();
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string log = tribors::test::TempDir() + "/run.trfl";
  const std::string detect =
      "detect --budget-ms 0 --model " + model + " --camera " + cam + Images();

  const CliRun plain = Tribors(detect);
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  const CliRun logged = Tribors(detect + " --features " + log);
  ASSERT_EQ(logged.exit_code, 0) << logged.err;

  // Same JSON lines, apart from the measured times.
  std::vector<nlohmann::json> a = JsonLines(plain.out), b = JsonLines(logged.out);
  ASSERT_EQ(a.size(), 8u);
  ASSERT_EQ(b.size(), a.size());
  int matches = 0;
  std::map<int, int> per_class;
  std::vector<std::string> matched_images;
  for (std::size_t i = 0; i < a.size(); ++i) {
    a[i].erase("time_ms");
    b[i].erase("time_ms");
    EXPECT_EQ(a[i], b[i]) << i;
    if (b[i]["status"] == "match") {
      ++matches;
      ++per_class[b[i]["view_class"].get<int>()];
      matched_images.push_back(b[i]["image"]);
    }
  }
  ASSERT_GT(matches, 0) << "no frame matched; the test proves nothing";
  EXPECT_EQ(logged.err, "features: " + std::to_string(matches) + " frame" +
                            (matches == 1 ? "" : "s") + " -> " + log + "\n");

  // The log itself: one record per match line, in order, with the model's identity.
  std::vector<std::string> notes;
  const tribors::tools::FeatureLog fl = tribors::tools::LoadFeatureLog(log, false, &notes);
  EXPECT_TRUE(notes.empty());
  ASSERT_EQ(fl.frames.size(), static_cast<std::size_t>(matches));
  std::uint32_t crc = 0;
  std::uint64_t bytes = 0;
  tribors::tools::HashFile(model, &crc, &bytes);
  EXPECT_EQ(fl.info.model_crc, crc);
  EXPECT_EQ(fl.info.model_bytes, bytes);
  EXPECT_EQ(fl.info.model_name, "cube.trbm");
  EXPECT_EQ(fl.info.image_width, 640);
  EXPECT_EQ(fl.info.image_height, 480);
  for (std::size_t k = 0; k < fl.frames.size(); ++k) {
    const auto& f = fl.frames[k];
    EXPECT_EQ(f.image, matched_images[k]);
    // frame id = index in the argument list
    const nlohmann::json& line = b[f.frame_id];
    EXPECT_EQ(line["image"], f.image);
    EXPECT_EQ(line["view_class"].get<std::uint32_t>(), f.view_class);
    EXPECT_EQ(line["lines_matched"].get<std::size_t>(), f.matches.size());
    EXPECT_NEAR(line["pose"]["t"][2].get<double>(), f.camera_from_model.t[2], 1e-8);
    EXPECT_GE(f.segments.size(), f.matches.size());
    EXPECT_LE(f.segments.size(), static_cast<std::size_t>(tribors::tools::kMaxLoggedSegments));
    for (std::size_t i = 1; i < f.segments.size(); ++i) {  // longest first
      const auto len = [](const tribors::Line2& s) { return std::hypot(s.x2 - s.x1, s.y2 - s.y1); };
      EXPECT_GE(len(f.segments[i - 1]) + 1e-4, len(f.segments[i]));
    }
  }

  // features info --json reports them.
  const CliRun info = Tribors("features info --json " + log);
  ASSERT_EQ(info.exit_code, 0) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  EXPECT_EQ(j["frames"], matches);
  EXPECT_EQ(j["model"]["name"], "cube.trbm");
  EXPECT_EQ(j["model"]["crc32"], crc);
  EXPECT_EQ(j["model"]["bytes"], bytes);
  int listed = 0;
  for (const auto& c : j["view_classes"]) {
    EXPECT_EQ(c["frames"], per_class[c["view_class"].get<int>()]);
    listed += c["frames"].get<int>();
  }
  EXPECT_EQ(listed, matches);
  EXPECT_GT(j["mean_matches"].get<double>(), 3.0);
  EXPECT_GE(j["mean_segments"].get<double>(), j["mean_matches"].get<double>());

  // Two logs of the same model combine; the text form names the model. One log given twice is
  // refused, and a copy of it adds no frame: its frames were counted twice (each repeats a
  // frame of the first, record for record; AFrameInTwoLogsCountsOnce).
  const std::string copy = tribors::test::TempDir() + "/run-copy.trfl";
  std::filesystem::copy_file(log, copy, std::filesystem::copy_options::overwrite_existing);
  const CliRun twice = Tribors("features info " + log + " " + log);
  EXPECT_EQ(twice.exit_code, 2) << twice.err;
  EXPECT_THAT(twice.err, HasSubstr("each log once"));
  const CliRun two = Tribors("features info " + log + " " + copy);
  ASSERT_EQ(two.exit_code, 0) << two.err;
  EXPECT_THAT(two.out, HasSubstr("frames:   " + std::to_string(matches)));
  EXPECT_THAT(two.err, HasSubstr(copy + ": " + std::to_string(matches) + " frame(s) repeat"));
  EXPECT_THAT(two.out, HasSubstr("cube.trbm"));

  // A cut-off log: a note by default, an error with --strict.
  const std::string cut = tribors::test::TempDir() + "/cut.trfl";
  std::filesystem::copy_file(log, cut, std::filesystem::copy_options::overwrite_existing);
  std::filesystem::resize_file(cut, std::filesystem::file_size(log) - 10);
  const CliRun noted = Tribors("features info --json " + cut);
  ASSERT_EQ(noted.exit_code, 0) << noted.err;
  EXPECT_EQ(nlohmann::json::parse(noted.out)["frames"], matches - 1);
  EXPECT_THAT(noted.err, HasSubstr("note: " + cut + ": record " + std::to_string(matches - 1)));
  const CliRun strict = Tribors("features info --strict " + cut);
  EXPECT_EQ(strict.exit_code, 3);
  EXPECT_EQ(Lines(strict.err), 1) << strict.err;
  EXPECT_THAT(strict.err, HasSubstr(cut + ": record " + std::to_string(matches - 1) + " at byte"));
}

/// A feature log without frames, of a 640x480 model with CRC `crc` named `model_name`.
void WriteEmptyLog(const std::string& path, std::uint32_t crc, std::string model_name) {
  tribors::tools::FeatureLogInfo info;
  info.model_crc = crc;
  info.model_name = std::move(model_name);
  info.image_width = 640;
  info.image_height = 480;
  tribors::tools::FeatureLogWriter(path, info).Close();
}

// A copy of a log under another name passed the "each log once" check (same name or same file)
// and counted its frames twice: refine grew a class from 138 to 205 triplets on one log's frames.
TEST(FeaturesCli, RefineRefusesACopyOfALogGivenBesideIt) {
  const std::string a = tribors::test::TempDir() + "/copy-a.trfl";
  const std::string b = tribors::test::TempDir() + "/copy-b.trfl";
  WriteEmptyLog(a, 0x11111111u, "a.trbm");
  std::filesystem::copy_file(a, b, std::filesystem::copy_options::overwrite_existing);
  const CliRun r = Tribors("refine --model " + CubeModel() + " --features " + a + " " + b + " -o " +
                           tribors::test::TempDir() + "/copy-out.trbm");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(Lines(r.err), 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("it holds the same bytes as " + a));
}

// One image in two logs (detect --features run over it twice) is one frame: refine counted 15
// frames from logs of 5 and 10 images, 5 of them the same; features info too.
TEST(FeaturesCli, AFrameInTwoLogsCountsOnce) {
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string dir = tribors::test::TempDir();
  std::string few, many;
  for (int i = 0; i < 6; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "mbt/cube/image%04d.pgm", i);
    (i < 3 ? few : many) += ' ';
    (i < 3 ? few : many) += tribors::test::VispPath(name);
  }
  many = few + many;  // images 0-2 in both logs
  ASSERT_EQ(Tribors("detect --model " + CubeModel() + " --camera " + cam + " --features " + dir +
                    "/few.trfl" + few)
                .exit_code,
            0);
  ASSERT_EQ(Tribors("detect --model " + CubeModel() + " --camera " + cam + " --features " + dir +
                    "/many.trfl" + many)
                .exit_code,
            0);
  const std::string logs = dir + "/few.trfl " + dir + "/many.trfl";
  const std::size_t a = tribors::tools::LoadFeatureLog(dir + "/few.trfl").frames.size();
  const std::size_t b = tribors::tools::LoadFeatureLog(dir + "/many.trfl").frames.size();
  ASSERT_GE(a, 2u);
  const CliRun info = Tribors("features info --json " + logs);
  ASSERT_EQ(info.exit_code, 0) << info.err;
  EXPECT_EQ(nlohmann::json::parse(info.out)["frames"], b) << info.out;
  EXPECT_THAT(info.err, HasSubstr("many.trfl: " + std::to_string(a) +
                                  " frame(s) repeat earlier ones record for record"));
  const CliRun r = Tribors("refine --model " + CubeModel() + " --features " + logs + " -o " + dir +
                           "/twice.trbm --min-frames 1 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["frames"], b) << r.out;
}

// Logs without a frame refine nothing: exit 1 and no model (one identical to the input was
// written, exit 0).
TEST(FeaturesCli, RefineOfLogsWithoutFramesFailsAndWritesNothing) {
  std::uint32_t crc = 0;
  std::uint64_t bytes = 0;
  tribors::tools::HashFile(CubeModel(), &crc, &bytes);
  const std::string log = tribors::test::TempDir() + "/no-frames.trfl";
  WriteEmptyLog(log, crc, "cube.trbm");
  const std::string out = tribors::test::TempDir() + "/no-frames-out.trbm";
  std::filesystem::remove(out);
  const CliRun r = Tribors("refine --model " + CubeModel() + " --features " + log + " -o " + out);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("the feature logs hold no frame"));
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(FeaturesCli, LogsOfDifferentModelsAreAnError) {
  const std::string a = tribors::test::TempDir() + "/model-a.trfl";
  const std::string b = tribors::test::TempDir() + "/model-b.trfl";
  WriteEmptyLog(a, 0x11111111u, "a.trbm");
  WriteEmptyLog(b, 0x22222222u, "b.trbm");
  const CliRun r = Tribors("features info " + a + " " + b);
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(Lines(r.err), 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr(a));
  EXPECT_THAT(r.err, HasSubstr(b));
  EXPECT_THAT(r.err, HasSubstr("a.trbm"));
  EXPECT_THAT(r.err, HasSubstr("b.trbm"));
  // An empty log is valid: 0 frames.
  const CliRun e = Tribors("features info --json " + a);
  ASSERT_EQ(e.exit_code, 0) << e.err;
  EXPECT_EQ(nlohmann::json::parse(e.out)["frames"], 0);
  // Not a log.
  const CliRun bad = Tribors("features info " + tribors::test::DataPath("visp-cube/camera.yaml"));
  EXPECT_EQ(bad.exit_code, 3);
  EXPECT_THAT(bad.err, HasSubstr("camera.yaml: not a tribors feature log"));
}

TEST(FeaturesCli, DetectFeaturesToAnUnwritablePathIsAnError) {
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const CliRun r = Tribors("detect --model " + CubeModel() + " --camera " + cam +
                           " --features /nonexistent-dir/run.trfl " +
                           tribors::test::VispPath("mbt/cube/image0000.pgm"));
  EXPECT_EQ(r.exit_code, 2);  // checked with the options, as every output is
  EXPECT_EQ(Lines(r.err), 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("/nonexistent-dir/run.trfl"));
  EXPECT_TRUE(r.out.empty()) << r.out;
}

// `tribors refine` checks its options before it reads the model or a log: exit 2 naming them.
TEST(FeaturesCli, RefineRefusesBadOptionsBeforeReadingAnything) {
  const std::string log = tribors::test::TempDir() + "/opts.trfl";
  const std::string base = "refine --model /nonexistent/m.trbm --features " + log;
  struct Case {
    std::string args, says;
  };
  for (const Case& c :
       {Case{base + " -o out.trbm --blend 1.5", "--blend: expected a weight in [0, 1]"},
        Case{base + " -o out.trbm --min-frames 0", "--min-frames"},
        Case{base + " -o /nonexistent/m.trbm",
             "-o: expected a file other than the --model it refines"},
        Case{base + " --features " + log + " -o out.trbm", "--features: expected each log once"}}) {
    const CliRun r = Tribors(c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << ": " << r.err;
    EXPECT_EQ(Lines(r.err), 1) << r.err;
    EXPECT_THAT(r.err, HasSubstr(c.says)) << c.args;
  }
  // Then the files: a model that is not one is a bad input file (3).
  const CliRun m = Tribors("refine --model " + tribors::test::DataPath("visp-cube/camera.yaml") +
                           " --features " + log + " -o " + tribors::test::TempDir() + "/o.trbm");
  EXPECT_EQ(m.exit_code, 3) << m.err;
  EXPECT_THAT(m.err, HasSubstr("camera.yaml: "));
}

}  // namespace
