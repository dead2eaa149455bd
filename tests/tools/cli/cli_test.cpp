// The `tribors` command line contract: every kind of bad input gives a one-line message naming
// the file/option/value and a non-zero exit; good input gives the documented output.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "core/model/model_view.hpp"
#include "core/model/model_writer.hpp"
#include "drivers/camera/recording.hpp"
#include "tests/support/cell_fixture.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/common/loaded_file.hpp"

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

// A CAD file named in another encoding ("cub\xe9.cao", Latin-1) ended `cad info --json` (and
// `train`, after the whole training) in json type_error 316; the name now shows with U+FFFD.
TEST(Cli, FileNamesThatAreNotUtf8ReachTheJsonOutput) {
  const std::string part = tribors::test::TempDir() + "/cub\xe9.cao";
  std::filesystem::copy_file(tribors::test::VispPath("mbt/cube.cao"), part,
                             std::filesystem::copy_options::overwrite_existing);
  const CliRun r = Tribors("cad info --json '" + part + "'");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("cub\xef\xbf\xbd.cao"), std::string::npos) << r.out;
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

// `train --binning 2` compiles a model for the calibration's frames binned by 2, and `detect`
// with that calibration bins the full frames to recognize them.
TEST(Cli, TrainWithBinningAndDetectOnTheFullFrames) {
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string cube = tribors::test::VispPath("mbt/cube.cao");
  const std::string model = tribors::test::TempDir() + "/binned.trbm";
  const CliRun t = Tribors("train " + cube + " -o " + model + " --camera " + cam +
                           " --binning 2 --distance 0.4:0.65 --views 80 --renders 8 -q");
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("trained cube for 640x480 frames binned by 2 to 320x240"), std::string::npos)
      << t.out;
  const CliRun info = Tribors("model info --json " + model);
  ASSERT_EQ(info.exit_code, 0) << info.err;
  const nlohmann::json c = nlohmann::json::parse(info.out)["camera"];
  EXPECT_EQ(c["width"], 320);
  EXPECT_EQ(c["height"], 240);
  EXPECT_NEAR(c["fx"].get<double>(), 547.7367575 / 2, 1e-6);
  EXPECT_NEAR(c["cx"].get<double>(), (338.7036994 + 0.5) / 2 - 0.5, 1e-6);
  const CliRun d = Tribors("detect --model " + model + " --camera " + cam + " " +
                           tribors::test::VispPath("mbt/cube/image0000.pgm"));
  ASSERT_EQ(d.exit_code, 0) << d.err;
  const nlohmann::json r = nlohmann::json::parse(d.out);
  EXPECT_EQ(r["status"], "match") << d.out;
  ExpectOneLineError(Tribors("train " + cube + " -o x.trbm --camera " + cam + " --binning 5"),
                     "--binning: expected 1..4");
  ExpectOneLineError(Tribors("train " + cube + " -o x.trbm --camera " + cam + " --binning 0"),
                     "--binning");
}

// No command writes over what it reads: an output that is one of the inputs (a memory-mapped
// model or recording ended in SIGBUS and was truncated; a calibration, CAD file, image or log
// was replaced) is refused before anything is opened, naming the option and the file, and the
// input is left as it was. Overlays that would overwrite an input image or each other too.
TEST(Cli, OutputsThatAreInputsAreRefusedAndTheInputsKept) {
  namespace fs = std::filesystem;
  const std::string dir = tribors::test::TempDir() + "/out_in";
  fs::create_directories(dir + "/a");
  fs::create_directories(dir + "/b");
  const std::string cam = dir + "/cam.yaml", model = dir + "/m.trbm", img = dir + "/img.pgm";
  const std::string cao = dir + "/cube.cao", rec = dir + "/run.trrec";
  fs::copy_file(tribors::test::DataPath("visp-cube/camera.yaml"), cam);
  fs::copy_file(tribors::test::CachedCubeModel(), model);
  fs::copy_file(tribors::test::CubeFramePath(0), img);
  fs::copy_file(tribors::test::CubeFramePath(0), dir + "/a/f.pgm");
  fs::copy_file(tribors::test::CubeFramePath(0), dir + "/b/f.pgm");
  fs::copy_file(tribors::test::VispPath("mbt/cube.cao"), cao);
  fs::copy_file(tribors::test::CubeRecording(0, 3), rec);
  const auto sizes = [&] {
    std::vector<std::uintmax_t> v;
    for (const std::string& f : {cam, model, img, cao, rec})
      v.push_back(fs::file_size(f));
    return v;
  };
  const std::vector<std::uintmax_t> before = sizes();
  const std::string detect = "detect --model " + model + " --camera " + cam + " ";
  struct Case {
    std::string args, must_name;
    int exit_code;
  };
  const Case cases[] = {
      {detect + "--features " + model + " " + img, "--features", 2},
      {detect + "--features " + cam + " " + img, "--features", 2},
      {detect + "--features " + img + " " + img, "--features", 2},
      {detect + "--overlay " + dir + "/ov " + dir + "/a/f.pgm " + dir + "/b/f.pgm", "would both",
       2},
      {"train " + cao + " -o " + cao + " --camera " + cam, "-o", 2},
      {"train " + cao + " -o " + cam + " --camera " + cam, "-o", 2},
      {"refine --model " + model + " --features " + model + " -o " + model, "-o", 2},
      {"lines " + img + " --overlay " + img, "--overlay", 2},
      {"eval --model " + model + " --camera " + cam + " --contact-sheet " + img + " " + img,
       "--contact-sheet", 2},
      {"capture --camera replay:" + rec + " --frames 2 -o " + rec, "-o", 3},
      {"calibrate " + img + " --target chessboard --grid 9x6 --spacing 0.025 -o " + img, "-o", 2},
      {"calibrate-cell " + img + " --camera " + cam + " --grid 9x6 --spacing 0.025 -o " + cam, "-o",
       2},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args);
    const CliRun r = Tribors(c.args);
    ExpectOneLineError(r, c.must_name);
    EXPECT_EQ(r.exit_code, c.exit_code) << r.err;
  }
  EXPECT_EQ(sizes(), before);
  EXPECT_FALSE(fs::exists(dir + "/ov/f.png"));
}

// A FIFO (or a directory) given where a file is read: a one-line error naming it, exit 3; the
// FIFO's open used to wait for a writer, so the command hung (`timeout` would exit 124).
TEST(Cli, InputsThatAreNotRegularFilesAreRefusedNotWaitedOn) {
  const std::string dir = tribors::test::TempDir() + "/fifos";
  std::filesystem::create_directories(dir);
  const std::string fifo = dir + "/fifo", fifo_cao = dir + "/fifo.cao";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  ASSERT_EQ(mkfifo(fifo_cao.c_str(), 0600), 0);
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string model = tribors::test::CachedCubeModel();
  const std::string img = tribors::test::CubeFramePath(0);
  for (const std::string& args :
       {"model info " + fifo, "detect --model " + fifo + " --camera " + cam + " " + img,
        "eval --model " + model + " --camera " + cam + " --truth " + fifo + " " + img,
        "detect --model " + model + " --camera " + cam + " --verify-from " + fifo + " " + img,
        "features info " + fifo, "recording info " + fifo, "cad info " + fifo_cao,
        "cad info " + dir}) {
    SCOPED_TRACE(args);
    const CliRun r =
        tribors::test::RunCommand("timeout 20 " + std::string(TRIBORS_CLI) + " " + args);
    EXPECT_EQ(r.exit_code, 3) << r.err;
    ExpectOneLineError(r, dir);
    // In the same words for every input (model info, features info and recording info said
    // "not a regular file").
    if (args != "cad info " + dir) {
      EXPECT_NE(r.err.find("is a FIFO (named pipe), expected a regular file"), std::string::npos)
          << r.err;
    }
  }
}

// An output that cannot be one is refused before the work (training, evaluation, the target
// search), exit 2: its directory missing, a directory, a device. /dev/full used to take the
// calibration and report success; a model written over a directory left PATH.tmp behind.
TEST(Cli, OutputsThatCannotBeWrittenAreRefusedBeforeTheWork) {
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string model = tribors::test::CachedCubeModel();
  const std::string img = tribors::test::CubeFramePath(0);
  const std::string dir = tribors::test::TempDir() + "/outputs";
  std::filesystem::create_directories(dir);
  const std::string cao = tribors::test::VispPath("mbt/cube.cao");
  struct Case {
    std::string args, must_name;
  };
  const Case cases[] = {
      {"train " + cao + " -o /nonexistent/m.trbm --camera " + cam, "its directory /nonexistent"},
      {"train " + cao + " -o " + dir + " --camera " + cam, "is a directory"},
      {"train " + cao + " -o /dev/full --camera " + cam, "is a device"},
      {"calibrate " + img + " --target chessboard --grid 9x6 --spacing 0.025 -o /dev/full",
       "is a device"},
      {"eval --model " + model + " --camera " + cam + " --contact-sheet /nonexistent/s.png " + img,
       "its directory /nonexistent"},
      {"refine --model " + model + " --features " + model + " -o /nonexistent/r.trbm",
       "its directory /nonexistent"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args);
    const CliRun r = Tribors(c.args);
    ExpectOneLineError(r, c.must_name);
    EXPECT_EQ(r.exit_code, 2) << r.err;
  }
  for (const auto& e : std::filesystem::directory_iterator(tribors::test::TempDir()))
    EXPECT_EQ(e.path().filename().string().rfind("outputs.tmp", 0), std::string::npos) << e.path();
}

// Values that used to pass: a render count that allocated gigabytes (2e9: bad_alloc), an
// export past the recording's end ("exported 0 frames", exit 0) or with a negative count (all
// frames), NaN acceptance overrides (the model's value, silently), a poses file that grades no
// image ("0 graded", exit 0).
TEST(Cli, OutOfRangeValuesThatUsedToPassAreRefused) {
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string model = tribors::test::CachedCubeModel();
  const std::string img = tribors::test::CubeFramePath(0);
  const std::string rec = tribors::test::CubeRecording(0, 3);
  const std::string out = tribors::test::TempDir() + "/oor";
  const std::string truth = out + "_truth.txt";
  std::ofstream(truth) << "100 0 0 0.5 0 0 0\n";
  std::ofstream(tribors::test::TempDir() + "/poses.txt") << "0 0 0 0.5 0 0 0\n";
  const std::string cao = tribors::test::VispPath("mbt/cube.cao");
  const std::string render = "render " + cao + " --camera " + cam + " -o " + out;
  const std::string train = "train " + cao + " --camera " + cam + " -o " + out;
  struct Case {
    std::string args, must_name;
    int exit_code;
  };
  const Case cases[] = {
      {"render " + tribors::test::VispPath("mbt/cube.cao") + " --camera " + cam + " -o " + out +
           " --views 2000000000",
       "--views", 2},
      {"recording export " + rec + " -o " + out + " --first 3", "--first", 3},
      {"recording export " + rec + " -o " + out + " --count -5", "--count", 3},
      {"recording export " + rec + " -o " + out + " --count 0", "--count", 3},
      {"detect --model " + model + " --camera " + cam + " --min-matched nan " + img,
       "--min-matched", 2},
      {"detect --model " + model + " --camera " + cam + " --min-explained 1.5 " + img,
       "--min-explained", 2},
      {"detect --model " + model + " --camera " + cam + " --max-residual inf " + img,
       "--max-residual", 2},
      {"eval --model " + model + " --camera " + cam + " --truth " + truth + " " + img,
       "no reference pose", 3},
      {"calibrate " + img + " " + img + " --target chessboard --grid 9x6 --spacing 0.025 -o " +
           out + ".yaml",
       "each image once", 2},
      {"detect --model " + model + " --camera " + tribors::test::TempDir() + " " + img,
       "is a directory", 3},
      // eval: options left to the recognizer (length_error, or exit 3 blaming the model), inf,
      // an image twice, a sheet no format fits (after all the frames), options of the other mode.
      {"eval --triplet-rates --model " + model + " --camera " + cam + " --search-segments -1 " +
           img,
       "--search-segments", 2},
      {"eval --model " + model + " --camera " + cam + " --max-hypotheses 200000 " + img,
       "--max-hypotheses", 2},
      {"eval --model " + model + " --camera " + cam + " --budget-ms inf " + img, "--budget-ms", 2},
      {"eval --model " + model + " --camera " + cam + " --max-error-px inf " + img,
       "--max-error-px", 2},
      {"eval --model " + model + " --camera " + cam + " " + img + " " + img, "each image once", 2},
      {"eval --model " + model + " --camera " + cam + " --contact-sheet " + out + ".txt " + img,
       "a .png (or .jpg) file", 2},
      {"eval --model " + model + " --camera " + cam + " --faint-grey 10 " + img,
       "--faint-grey with --verify-truth", 2},
      {"eval --model " + model + " --camera " + cam + " --triplet-k 2 " + img,
       "--triplet-k with --triplet-rates", 2},
      // render/train: seeds that wrapped to 2^64 - 1, distances that made the poses NaN, the
      // poses file rewritten (renumbered) as the output's poses.txt, --up ignored with --poses.
      {render + " --views 1 --seed -1", "--seed: expected a whole number", 2},
      {train + ".trbm --seed 18446744073709551616", "--seed: expected a whole number", 2},
      {render + " --views 1 --distance 1e-300:1e-300",
       "--distance: expected MIN:MAX metres within 0.0001:1000000", 2},
      {"render " + cao + " --camera " + cam + " -o " + tribors::test::TempDir() + " --poses " +
           tribors::test::TempDir() + "/poses.txt",
       "a directory where the renders do not overwrite --poses", 2},
      {render + " --poses " + truth + " --up x", "--poses: cannot be combined", 2},
      {"model info " + model + " --top -5", "--top: expected a count in 0..1000", 2},
      // Ranges the model format cannot hold: train wrote a model every reader refused.
      {train + ".trbm --azimuth 800:820",
       "--azimuth: expected a range of at most 360 degrees within -720:720", 2},
      {render + " --views 1 --roll 1000:1010",
       "--roll: expected a range of at most 360 degrees within -720:720", 2},
      // An --overlay that cannot be a directory (refused after the calibration was written),
      // an image or a log twice (counted twice: a fake gain in precision, twice the frames).
      {"calibrate " + img + " --target chessboard --grid 9x6 --spacing 0.025 -o " + out +
           "_cal.yaml --overlay " + truth,
       "is not a directory", 2},
      {"calibrate-cell " + img + " " + img + " --camera " + cam + " --grid 9x6 --spacing 0.025",
       "each image once", 2},
      {"features info " + truth + " " + truth, "each log once", 2},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args);
    const CliRun r = Tribors(c.args);
    ExpectOneLineError(r, c.must_name);
    EXPECT_EQ(r.exit_code, c.exit_code) << r.err;
  }
  // A refused export leaves no directory behind (it created -o first), a refused calibration
  // no file.
  EXPECT_FALSE(std::filesystem::exists(out)) << out;
  EXPECT_FALSE(std::filesystem::exists(out + "_cal.yaml"));
  // --first + --count past the int64 range: the frames from --first to the end.
  const std::string tail = out + "_tail";
  const CliRun big =
      Tribors("recording export " + rec + " -o " + tail + " --first 1 --count 9223372036854775807");
  EXPECT_EQ(big.exit_code, 0) << big.err;
  EXPECT_NE(big.out.find("exported 2 frames"), std::string::npos) << big.out;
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
  // A part too far away to show an edge: no triplet anywhere, so no model is written (exit 1).
  const std::string far = tribors::test::TempDir() + "/far.trbm";
  const CliRun r = Tribors("train " + tribors::test::VispPath("mbt/cube.cao") + " -o " + far +
                           " --camera " + cam + " --distance 40:50 --views 10 --renders 3 -q");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("tribors: " + far + ": not written: no view class kept a triplet"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("--distance 40:50 m"), std::string::npos) << r.err;
  EXPECT_FALSE(std::ifstream(far).good());
}

}  // namespace

namespace {

// Timestamps that go back and frame ids that repeat are named (their duration was printed as
// -2.000 s, 0.00 fps).
TEST(Cli, RecordingInfoNamesAClockThatGoesBackAndRepeatedFrameIds) {
  const std::string rec = tribors::test::TempDir() + "/backwards.trrec";
  tribors::camera::RecordingWriter w;
  ASSERT_EQ(w.open(rec, 4, 2, tribors::camera::PixelFormat::kGrey8, {}), 0) << w.reason();
  const std::uint8_t pixels[8] = {};
  for (int i = 0; i < 3; ++i)
    ASSERT_EQ(w.write(pixels, 4, 7, 3000000000LL - i * 1000000000LL), 0) << w.reason();
  ASSERT_EQ(w.close(), 0);
  const CliRun r = Tribors("recording info " + rec);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("clock:       2 timestamp(s) not after the frame before, the first at "
                       "frame 1 (no duration)"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("frame ids:   2 repeated or going back, the first at frame 1"),
            std::string::npos)
      << r.out;
  EXPECT_EQ(r.out.find("duration:"), std::string::npos) << r.out;
}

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

namespace {

/// Exactly `code`, one line on stderr that contains `must_name`.
void ExpectExit(const CliRun& r, int code, const std::string& must_name) {
  EXPECT_EQ(r.exit_code, code) << r.err;
  EXPECT_EQ(Lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find(must_name), std::string::npos) << "stderr: " << r.err;
}

std::vector<nlohmann::json> JsonLines(const std::string& out) {
  std::istringstream in(out);
  std::vector<nlohmann::json> objs;
  for (std::string line; std::getline(in, line);)
    objs.push_back(nlohmann::json::parse(line));
  return objs;
}

/// A 320x240 grey PGM (the calibration and the model are 640x480).
std::string SmallPgm() {
  const std::string path = tribors::test::TempDir() + "/small_320x240.pgm";
  std::ofstream(path, std::ios::binary) << "P5\n320 240\n255\n" << std::string(320 * 240, '\x80');
  return path;
}

/// PNG signature followed by garbage.
std::string CorruptPng() {
  const std::string path = tribors::test::TempDir() + "/corrupt.png";
  std::ofstream(path, std::ios::binary) << "\x89PNG\r\n\x1a\n" << std::string(64, 'x');
  return path;
}

// README: exit 2 for a bad command line, 3 for a bad input file (`tribors: ` + one line).
TEST(Cli, ExitCodesTwoForTheCommandLineThreeForBadFiles) {
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string part = tribors::test::SourceDir() + "/config/parts/bracket.cao";
  // Command line: 2.
  ExpectExit(Tribors("frobnicate"), 2, "tribors: unknown subcommand 'frobnicate' (see --help)");
  ExpectExit(Tribors("lines --no-such-option x.pgm"), 2, "--no-such-option");
  ExpectExit(Tribors("detect --camera " + cam + " x.pgm"), 2, "tribors: --model is required");
  ExpectExit(Tribors("lines --min-length abc x.pgm"), 2, "tribors: --min-length: Value abc");
  ExpectExit(Tribors("render " + part + " --camera " + cam + " -o " + tribors::test::TempDir() +
                     "/r --views 2 --distance 0.5:0.2"),
             2, "--distance: expected MIN:MAX metres with A <= B, got '0.5:0.2'");
  ExpectExit(Tribors("detect --model m.trbm --camera " + cam + " --batch-triplets 0 x.pgm"), 2,
             "tribors: --batch-triplets: expected a count in 1..1000, got '0'");
  ExpectExit(Tribors("eval --model m.trbm --camera " + cam + " --batch-triplets 1001 x.pgm"), 2,
             "tribors: --batch-triplets: expected a count in 1..1000, got '1001'");
  ExpectExit(Tribors("eval --model m.trbm --camera " + cam + " --stall-hypotheses -1 x.pgm"), 2,
             "tribors: --stall-hypotheses: expected a count in 0..100000 (0 = off), got '-1'");
  // Not blamed on the model file (eval did that before it checked the option itself).
  ExpectExit(Tribors("eval --model m.trbm --camera " + cam + " --budget-ms -1 x.pgm"), 2,
             "tribors: --budget-ms: expected a time in 0..1000000 ms (0 = none), got '-1'");
  // Numbers are echoed as given, not as std::to_string formats them ('2.500000', '-0.500000').
  ExpectExit(Tribors("detect --model m.trbm --camera " + cam + " --min-matched 2.5 x.pgm"), 2,
             "tribors: --min-matched: expected a whole edge count 0..1000, got '2.5'");
  ExpectExit(Tribors("eval --model m.trbm --camera " + cam + " --max-error-px -0.5 x.pgm"), 2,
             "tribors: --max-error-px: expected pixels in (0, 10000], got '-0.5'");
  ExpectExit(Tribors("detect --model m.trbm --camera " + cam + " --search-segments 2 x.pgm"), 2,
             "tribors: --search-segments: expected a count in 3..1024, got '2'");
  ExpectExit(Tribors("eval --model m.trbm --camera " + cam + " --search-segments 1025 x.pgm"), 2,
             "tribors: --search-segments: expected a count in 3..1024, got '1025'");
  ExpectExit(Tribors("detect --model m.trbm --camera " + cam + " --start-tilts 9 x.pgm"), 2,
             "tribors: --start-tilts: expected a count in 0..8, got '9'");
  ExpectExit(Tribors("eval --model m.trbm --camera " + cam + " --start-tilts -1 x.pgm"), 2,
             "tribors: --start-tilts: expected a count in 0..8, got '-1'");
  ExpectExit(Tribors("detect --model m.trbm --camera " + cam + " --region 1,2,3 x.pgm"), 2,
             "tribors: --region: expected X,Y,W,H in pixels (four integers, x and y >= 0, width "
             "and height >= 16, e.g. 100,80,400,300), got '1,2,3'");
  ExpectExit(Tribors("eval --model m.trbm --camera " + cam + " --region 0,0,8,100 x.pgm"), 2,
             "tribors: --region: expected X,Y,W,H in pixels");
  // Inside the calibration's frame, checked once it is read (before any image).
  ExpectExit(Tribors("detect --model m.trbm --camera " + cam + " --region 600,0,100,480 x.pgm"), 2,
             "tribors: --region: expected a rectangle inside the calibration's 640x480 frame, got "
             "'600,0,100,480'");
  ExpectExit(Tribors("calibrate x.pgm --target circles --grid 6x6 --spacing 0 -o c.yaml"), 2,
             "tribors: --spacing: expected the point spacing, > 0");
  // calibrate: images that do not show the target often enough are bad input, 3.
  const std::string grid = tribors::test::VispPath("calibration/grid36-01.pgm");
  const std::string grid2 = tribors::test::VispPath("calibration/grid36-02.pgm");
  ExpectExit(Tribors("calibrate " + grid + " " + grid2 +
                     " --target circles --grid 6x6 --spacing "
                     "0.03 -o " +
                     tribors::test::TempDir() + "/exit_c.yaml"),
             3, "tribors: the 6x6 circles was found in 2 of 2 images");
  // calibrate-cell: a board whose origin cannot be told is a bad option (2); images without the
  // board are bad input (3).
  ExpectExit(Tribors("calibrate-cell x.pgm --camera " + cam + " --grid 8x6 --spacing 0.025"), 2,
             "tribors: --grid: expected cols + rows odd");
  ExpectExit(Tribors("calibrate-cell " + grid + " --camera " + cam + " --grid 9x6 --spacing 0.025"),
             3, "tribors: no image gives the 9x6 chessboard's pose (" + grid);
  // Input files: 3, the message starts with the file's name.
  ExpectExit(Tribors("lines --json /nonexistent/frame.pgm"), 3,
             "tribors: /nonexistent/frame.pgm: no such image file");
  const std::string junk = tribors::test::TempDir() + "/exit_junk.pgm";
  std::ofstream(junk) << "P5\n640 480\n255\nshort";
  ExpectExit(Tribors("lines --json " + junk), 3, "tribors: " + junk + ": not a readable image");
  // A corrupt PNG: the same message and exit code, after libpng's own lines on stderr (OpenCV's
  // PNG decoder lets libpng print them; they cannot be silenced without closing stderr).
  const std::string png = CorruptPng();
  const CliRun p = Tribors("lines --json " + png);
  EXPECT_EQ(p.exit_code, 3) << p.err;
  EXPECT_NE(p.err.find("\ntribors: " + png + ": not a readable image (expected PGM/PNG/JPEG...)\n"),
            std::string::npos)
      << p.err;
  ExpectExit(Tribors("model info " + cam), 3,
             "tribors: " + cam + ": not a tribors model file (bad magic)");
  const std::string bad_cao = tribors::test::TempDir() + "/exit_bad.cao";
  std::ofstream(bad_cao) << "V1\n3\n0 0 0\n1 0 0\n";
  ExpectExit(Tribors("cad info " + bad_cao), 3, "tribors: " + bad_cao + ":4: ");
  const std::string foreign = tribors::test::TempDir() + "/foreign.trrec";
  std::ofstream(foreign, std::ios::binary) << std::string(300, 'x');
  ExpectExit(Tribors("recording info " + foreign), 3, "not a tribors recording");
  // `capture` checks its options when it runs: bad values are input errors (3).
  const std::string rec = tribors::test::TempDir() + "/exit.trrec";
  ExpectExit(Tribors("capture --camera bogus:xyz --frames 3 -o " + rec), 3,
             "tribors: --camera: camera URI 'bogus:xyz': unknown scheme 'bogus'");
  ExpectExit(Tribors("capture --camera images:/x/%04d.pgm --frames 0 -o " + rec), 3,
             "tribors: --frames: expected a frame count in 1..1000000000000");
}

/// A 4x3 recording of `frames` frames in TempDir()/name (Grey8 values 10 + k, or Grey16); with
/// `corrupt`, one payload byte of every record flipped (each frame fails its CRC).
std::string SmallRecording(
    const std::string& name, int frames, bool corrupt,
    tribors::camera::PixelFormat format = tribors::camera::PixelFormat::kGrey8) {
  const std::string path = tribors::test::TempDir() + "/" + name;
  tribors::camera::RecordingWriter w;
  tribors::camera::RecordingMetadata meta{};
  meta.frame_rate_hz = 10;
  EXPECT_EQ(w.open(path, 4, 3, format, meta), 0) << w.reason();
  const int bpp = format == tribors::camera::PixelFormat::kGrey16 ? 2 : 1;
  for (int k = 0; k < frames; ++k) {
    std::vector<std::uint8_t> px(static_cast<std::size_t>(4 * 3 * bpp),
                                 static_cast<std::uint8_t>(10 + k));
    EXPECT_EQ(w.write(px.data(), 4 * bpp, static_cast<std::uint64_t>(k), k * 100000000LL), 0);
  }
  EXPECT_EQ(w.close(), 0);
  if (corrupt) {
    const auto size = static_cast<long>(std::filesystem::file_size(path));
    const long record = (size - 256) / frames;
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    for (int k = 0; k < frames; ++k) {
      const long at = 256 + k * record + 32;  // record k: 32-byte header, then the payload
      f.seekg(at);
      const char c = static_cast<char>(f.get() ^ 0x5A);
      f.seekp(at);
      f.put(c);
    }
  }
  return path;
}

// Outputs that hung or were read back: a FIFO as capture's -o, lines' --overlay or a frame file
// of recording export (each open waited for a reader); capture -o among the .pgm files its
// images: camera reads (overwritten, then read as a bad frame); lines --overlay with a name no
// image format fits or a NaN --min-length (refused after the first result / as exit 3).
TEST(Cli, OutputsThatWouldHangOrBeReadBackAreRefused) {
  const std::string dir = tribors::test::TempDir() + "/hang";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir + "/seq");
  for (int i = 0; i < 3; ++i)
    std::filesystem::copy_file(tribors::test::CubeFramePath(i),
                               dir + "/seq/image000" + std::to_string(i) + ".pgm");
  ASSERT_EQ(mkfifo((dir + "/fifo.trrec").c_str(), 0600), 0);
  ASSERT_EQ(mkfifo((dir + "/fifo.png").c_str(), 0600), 0);
  const std::string img = tribors::test::CubeFramePath(0);
  struct Case {
    std::string args, must_name;
    int exit_code;
  };
  const Case cases[] = {
      {"capture --camera images:" + dir + "/seq --frames 3 -o " + dir + "/seq/image0002.pgm",
       "the camera reads it (among the images camera's .pgm files", 3},
      {"capture --camera images:" + dir + "/seq --frames 3 -o " + dir + "/fifo.trrec", "is a FIFO",
       3},
      {"lines " + img + " --overlay " + dir + "/fifo.png", "is a FIFO", 2},
      {"lines " + img + " --overlay " + dir + "/x.xyz", "a .png, .jpg, .ppm or .bmp file", 2},
      {"lines " + img + " --min-length nan", "--min-length: expected pixels in [2, 10000]", 2},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args);
    const CliRun r = Tribors(c.args);
    ExpectOneLineError(r, c.must_name);
    EXPECT_EQ(r.exit_code, c.exit_code) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;  // refused before any result
  }
  const std::string image2 = dir + "/seq/image0002.pgm";
  EXPECT_EQ(std::filesystem::file_size(image2), std::filesystem::file_size(img));
  // recording export into a directory whose frame file is a FIFO.
  const std::string rec = tribors::test::CubeRecording(0, 3);
  std::filesystem::create_directories(dir + "/export");
  ASSERT_EQ(mkfifo((dir + "/export/frame000000.pgm").c_str(), 0600), 0);
  const CliRun e = Tribors("recording export " + rec + " -o " + dir + "/export");
  ExpectOneLineError(e, "frame000000.pgm: is a FIFO");
  EXPECT_EQ(e.exit_code, 3) << e.err;
}

// detect's outputs, checked before the first image: a FIFO as --features or as an overlay
// (the open hung), an overlay that is a directory (the run ended there, the rest of the images
// unrecognized), --features named like an overlay (the log written over with a PNG), an image
// twice with --features (counted twice in refine), a fractional --min-matched.
TEST(Cli, DetectOutputsAreCheckedBeforeTheFirstImage) {
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string model = tribors::test::CachedCubeModel();
  const std::string img = tribors::test::CubeFramePath(0);
  const std::string dir = tribors::test::TempDir() + "/detect-out";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir + "/ov/image0001.png");
  ASSERT_EQ(mkfifo((dir + "/fifo.trfl").c_str(), 0600), 0);
  const std::string detect = "detect --model " + model + " --camera " + cam + " ";
  struct Case {
    std::string args, must_name;
  };
  const Case cases[] = {
      {detect + "--features " + dir + "/fifo.trfl " + img, "is a FIFO"},
      {detect + "--overlay " + dir + "/ov " + img + " " + tribors::test::CubeFramePath(1),
       "image0001.png is a directory"},
      {detect + "--overlay " + dir + "/ov2 --features " + dir + "/ov2/image0000.png " + img,
       "--features: expected a file that is not one of the overlays"},
      {detect + "--features " + dir + "/twice.trfl " + img + " " + img,
       "each image once with --features"},
      {detect + "--min-matched 2.5 " + img, "--min-matched: expected a whole edge count"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args);
    const CliRun r = Tribors(c.args);
    ExpectOneLineError(r, c.must_name);
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
  // Without --features the same image twice is fine (nothing counts it twice).
  EXPECT_EQ(Tribors(detect + img + " " + img).exit_code, 0);
}

// capture on a source whose every frame is bad: with loop=1 it spun forever at 100% CPU (bad
// frames did not count toward --max-errors), without loop it exited 0 having written nothing.
TEST(Cli, CaptureOfOnlyBadFramesFailsInsteadOfSpinningOrSucceeding) {
  const std::string bad = SmallRecording("allbad.trrec", 2, true);
  const std::string out = tribors::test::TempDir() + "/allbad-out.trrec";
  const CliRun looped = Tribors("capture --camera 'replay:" + bad +
                                "?pace=fast&loop=1' --frames 1 --max-errors 5 -q -o " + out);
  EXPECT_EQ(looped.exit_code, 1) << looped.err;
  EXPECT_NE(looped.out.find("(5 consecutive failures)"), std::string::npos) << looped.out;
  const CliRun once =
      Tribors("capture --camera 'replay:" + bad + "?pace=fast' --frames 1 -q -o " + out);
  EXPECT_EQ(once.exit_code, 1) << once.err;
  EXPECT_NE(once.out.find("no frame recorded"), std::string::npos) << once.out;
  // Good frames still record, with exit 0.
  const std::string good = SmallRecording("good.trrec", 3, false);
  EXPECT_EQ(
      Tribors("capture --camera 'replay:" + good + "?pace=fast' --frames 3 -q -o " + out).exit_code,
      0);
}

TEST(Cli, CaptureOptionsAreCheckedAndGrey16IsKeptWhenAsked) {
  const std::string good =
      SmallRecording("g16.trrec", 2, false, tribors::camera::PixelFormat::kGrey16);
  const std::string out = tribors::test::TempDir() + "/g16-out.trrec";
  const std::string cam =
      "capture --camera 'replay:" + good + "?pace=fast' --frames 2 -q -o " + out;
  ExpectExit(Tribors(cam + " --timeout-ms 0"), 3,
             "tribors: --timeout-ms: 0: expected 1..600000 [ms]");
  ExpectExit(Tribors(cam + " --max-errors -1"), 3,
             "tribors: --max-errors: -1: expected 1..1000000");
  ExpectExit(Tribors(cam + " --pixel-format grey12"), 3,
             "tribors: --pixel-format: 'grey12': expected grey8 or grey16");
  ExpectExit(
      Tribors(cam + " --trigger line99999999999"), 3,
      "tribors: --trigger: 'line99999999999': expected free, software or lineN (e.g. line0)");
  ASSERT_EQ(Tribors(cam + " --pixel-format grey16").exit_code, 0);
  const CliRun i16 = Tribors("recording info " + out);
  EXPECT_NE(i16.out.find("grey16"), std::string::npos) << i16.out;
  ASSERT_EQ(Tribors(cam).exit_code, 0);  // the default converts
  const CliRun i8 = Tribors("recording info " + out);
  EXPECT_NE(i8.out.find("grey8"), std::string::npos) << i8.out;
}

// A calibration of another camera than the model was trained for (here fx doubled): detect ran
// and rejected every frame without a word. It still runs (a refined calibration of the same
// camera differs a little), but says so.
TEST(Cli, DetectWarnsWhenTheCalibrationIsFarFromTheModelsCamera) {
  const std::string model = tribors::test::CachedCubeModel();
  const std::string good = tribors::test::VispPath("mbt/cube/image0000.pgm");
  const std::string far = tribors::test::TempDir() + "/far_camera.yaml";
  std::ofstream(far) << "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n"
                        "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                        "   data: [ 1095.5, 0., 338.7, 0., 1084.1, 234.5, 0., 0., 1. ]\n"
                        "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n"
                        "   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n";
  const CliRun r = Tribors("detect --model " + model + " --camera " + far + " " + good);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(Lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("tribors: warning: " + model +
                       ": the calibration's focal length (fx 1095.5, fy 1084.1"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("train the model with this calibration (" + far + ")"), std::string::npos)
      << r.err;
  const CliRun same = Tribors("detect --model " + model + " --camera " +
                              tribors::test::DataPath("visp-cube/camera.yaml") + " " + good);
  EXPECT_EQ(same.exit_code, 0) << same.err;
  EXPECT_EQ(same.err, "");
}

TEST(Cli, DetectReportsEachBadImageOnItsOwnLineAndExitsThree) {
  const std::string model = tribors::test::CachedCubeModel();
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string small = SmallPgm(), png = CorruptPng();
  const std::string good = tribors::test::VispPath("mbt/cube/image0000.pgm");
  const CliRun r = Tribors("detect --model " + model + " --camera " + cam +
                           " /nonexistent/frame.pgm " + small + " " + png + " " + good);
  EXPECT_EQ(r.exit_code, 3) << r.err;
  const std::vector<nlohmann::json> lines = JsonLines(r.out);
  ASSERT_EQ(lines.size(), 4u) << r.out;
  const std::pair<std::string, std::string> errors[] = {
      {"/nonexistent/frame.pgm", "/nonexistent/frame.pgm: no such image file"},
      {small, small + ": image is 320x240, the calibration expects 640x480"},
      {png, png + ": not a readable image"}};
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(lines[i]["image"], errors[i].first);
    EXPECT_EQ(lines[i]["status"], "error") << lines[i];
    EXPECT_NE(lines[i]["error"].get<std::string>().find(errors[i].second), std::string::npos)
        << lines[i];
  }
  // The good image after them is still recognized.
  EXPECT_EQ(lines[3]["image"], good);
  EXPECT_TRUE(lines[3]["status"] == "match" || lines[3]["status"] == "reject") << lines[3];

  // A calibration whose image size is not the model's: nothing runs.
  const std::string cam320 = tribors::test::TempDir() + "/camera_320x240.yaml";
  std::ofstream(cam320) << "%YAML:1.0\n---\nimage_width: 320\nimage_height: 240\n"
                        << "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                        << "   data: [ 274., 0., 160., 0., 271., 117., 0., 0., 1. ]\n";
  const CliRun m = Tribors("detect --model " + model + " --camera " + cam320 + " " + good);
  ExpectExit(m, 3,
             "tribors: " + model + ": camera: image size 320x240 differs from the model's " +
                 "640x480 (nor is it 2 to 4 times it, for binning) (calibration " + cam320 + ")");
  EXPECT_TRUE(m.out.empty()) << m.out;
}

TEST(Cli, EvalStopsAtABadTruthFileOrImage) {
  const std::string model = tribors::test::CachedCubeModel();
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string good = tribors::test::VispPath("mbt/cube/image0000.pgm");
  const std::string truth = tribors::test::TempDir() + "/bad_truth.txt";
  std::ofstream(truth) << "0 0 0 0.5 0 0 0\n1 0 0 0.5 0\n";
  ExpectExit(
      Tribors("eval --model " + model + " --camera " + cam + " --truth " + truth + " " + good), 3,
      "tribors: " + truth + ":2: expected `tx ty tz rx ry rz`");
  ExpectExit(
      Tribors("eval --model " + model + " --camera " + cam + " --truth /nonexistent/p.txt " + good),
      3, "tribors: /nonexistent/p.txt: cannot open the poses file");
  const std::string small = SmallPgm();
  ExpectExit(Tribors("eval --model " + model + " --camera " + cam + " " + good + " " + small), 3,
             "tribors: " + small + ": image is 320x240, the calibration expects 640x480");
  ExpectExit(Tribors("eval --model " + model + " --camera " + cam + " --symmetry sphere " + good),
             2, "tribors: --symmetry: expected auto, none or cube, got 'sphere'");
}

// With no correct match the pose-error medians are null (JSON) and n/a (table): they were 0.0,
// which reads as a perfect pose.
TEST(Cli, EvalWithNoCorrectMatchHasNoPoseErrorMedians) {
  const std::string args = "eval --model " + tribors::test::CachedCubeModel() + " --camera " +
                           tribors::test::DataPath("visp-cube/camera.yaml") + " --truth " +
                           tribors::test::DataPath("visp-cube/reference_poses.txt") + " " +
                           tribors::test::VispPath("mbt/cube/image0000.pgm") +
                           " --max-error-px 0.001";
  const CliRun j = Tribors(args + " --json");
  ASSERT_EQ(j.exit_code, 0) << j.err;
  const nlohmann::json d = nlohmann::json::parse(j.out);
  EXPECT_EQ(d["matched"], 1);
  EXPECT_EQ(d["correct"], 0);
  for (const char* key :
       {"rotation_deg_median", "translation_pct_median", "reprojection_px_median"})
    EXPECT_TRUE(d[key].is_null()) << key << ": " << d[key];
  EXPECT_TRUE(d["vertex_sigma_px"]["p50"].is_null());
  EXPECT_GT(d["latency_ms"]["p50"].get<double>(), 0.0);
  const CliRun t = Tribors(args);
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("correct = max vertex error <= 0.001 px"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("rotation median n/a deg, translation median n/a %, vertex median n/a px"),
            std::string::npos)
      << t.out;
}

// tribors reads no JSON file; the only JSON it parses is the metadata block inside a model (under
// the model's CRC). A block that is not JSON is shown as {} by `model info`.
TEST(Cli, ModelMetadataThatIsNotJsonIsShownEmpty) {
  const tribors::tools::LoadedFile file(tribors::test::CachedCubeModel());
  tribors::model::ModelView view;
  std::string error;
  ASSERT_TRUE(view.Open(file.bytes(), &error)) << error;
  tribors::model::ModelData data = tribors::model::ToModelData(view);
  data.metadata = "{\"tool\": not json";
  const tribors::model::SerializedModel bytes = tribors::model::Serialize(data);
  const std::string path = tribors::test::TempDir() + "/bad_metadata.trbm";
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size_bytes));
  const CliRun r = Tribors("model info --json " + path);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["metadata"], nlohmann::json::object());
  EXPECT_EQ(j["objects"][0]["name"], "cube");

  // JSON of other types than written: `model info` ended in `[json.exception.type_error.306]`
  // without naming anything. (Text that is not UTF-8 does not parse: shown as {}, above.)
  data.metadata = "{\"tool\": 5, \"source\": \"x\", \"seed\": [1]}";
  const tribors::model::SerializedModel odd = tribors::model::Serialize(data);
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(odd.data()),
             static_cast<std::streamsize>(odd.size_bytes));
  const CliRun plain = Tribors("model info " + path);
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_NE(plain.out.find("trained by 5 from ? (seed [1])"), std::string::npos) << plain.out;
  const CliRun js = Tribors("model info --json " + path);
  ASSERT_EQ(js.exit_code, 0) << js.err;
  EXPECT_EQ(nlohmann::json::parse(js.out)["metadata"]["tool"], 5);
}

}  // namespace
