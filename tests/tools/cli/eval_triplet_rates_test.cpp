// `tribors eval --triplet-rates --json`: one JSON object with a row per model; plain `tribors
// eval` keeps its single-model contract.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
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

void ExpectShare(const nlohmann::json& v, const std::string& what) {
  ASSERT_TRUE(v.is_number()) << what;
  EXPECT_GE(v.get<double>(), 0.0) << what;
  EXPECT_LE(v.get<double>(), 1.0) << what;
}

TEST(CliEvalTripletRates, JsonShapeForTwoModels) {
  const std::string cube = tribors::test::VispPath("mbt/cube.cao");
  const std::string cam = tribors::test::DataPath("visp-cube/camera.yaml");
  const std::string truth = tribors::test::DataPath("visp-cube/reference_poses.txt");
  const std::string model = tribors::test::TempDir() + "/cube_rates.trbm";
  const CliRun t = Tribors("train " + cube + " -o " + model + " --camera " + cam +
                           " --distance 0.4:0.65 --views 40 --renders 6 --seed 3 --quiet");
  ASSERT_EQ(t.exit_code, 0) << t.err;
  std::string images;
  for (const char* f :
       {"mbt/cube/image0000.pgm", "mbt/cube/image0060.pgm", "mbt/cube/image0120.pgm"})
    images.append(" ").append(tribors::test::VispPath(f));

  const CliRun r = Tribors("eval --triplet-rates --json --model " + model + " --model " + model +
                           " --camera " + cam + " --truth " + truth + images);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;  // exactly one object
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_TRUE(j.is_object());
  ASSERT_TRUE(j["models"].is_array());
  ASSERT_EQ(j["models"].size(), 2u);
  EXPECT_EQ(j["triplet_k"], 4);
  for (const auto& m : j["models"]) {
    EXPECT_EQ(m["model"], model);
    ExpectShare(m["triplet_share"], "triplet_share");
    ExpectShare(m["triplet_share_nearest_class"], "triplet_share_nearest_class");
    ExpectShare(m["verified_share"], "verified_share");
    EXPECT_GE(m["hypotheses_median"].get<double>(), 0.0);
    EXPECT_GE(m["time_ms_median"].get<double>(), 0.0);
    EXPECT_EQ(m["frames"], 3);
    EXPECT_EQ(m["graded"], 3);
    EXPECT_GE(m["correct"].get<int>(), 0);
    EXPECT_LE(m["correct"].get<int>(), 3);
    EXPECT_GT(m["triplets"].get<int>(), 0);
    ASSERT_TRUE(m["per_class"].is_array());
    EXPECT_GT(m["per_class"].size(), 1u);
    for (const auto& c : m["per_class"]) {
      // null: no image is nearest this class, or the class has no triplets
      if (!c["share_nearest"].is_null()) ExpectShare(c["share_nearest"], "share_nearest");
      ExpectShare(c["share_all"], "share_all");
    }
    ASSERT_EQ(m["per_image"].size(), 3u);
    for (const auto& p : m["per_image"]) {
      ExpectShare(p["share"], "share");
      if (!p["share_nearest"].is_null()) ExpectShare(p["share_nearest"], "share_nearest");
      EXPECT_FALSE(p["nearest_classes"].empty());
    }
  }
  // The same model twice: the trials are deterministic and nothing carries over between models.
  EXPECT_EQ(j["models"][0]["triplet_share"], j["models"][1]["triplet_share"]);
  EXPECT_EQ(j["models"][0]["per_image"][0]["led"], j["models"][1]["per_image"][0]["led"]);

  // The table for people names both models and the shares.
  const CliRun h = Tribors("eval --triplet-rates --verbose --triplet-k 2 --model " + model +
                           " --camera " + cam + " --truth " + truth + images);
  ASSERT_EQ(h.exit_code, 0) << h.err;
  EXPECT_NE(h.out.find("triplet share (nearest class)"), std::string::npos) << h.out;

  // Without --triplet-rates `eval` takes one model and keeps its JSON.
  const CliRun e =
      Tribors("eval --json --model " + model + " --camera " + cam + " --truth " + truth + images);
  ASSERT_EQ(e.exit_code, 0) << e.err;
  const auto ej = nlohmann::json::parse(e.out);
  EXPECT_EQ(ej["model"], model);
  EXPECT_EQ(ej["frames"], 3);
  EXPECT_FALSE(ej.contains("models"));
  const CliRun two =
      Tribors("eval --json --model " + model + " --model " + model + " --camera " + cam + images);
  EXPECT_NE(two.exit_code, 0);
  EXPECT_NE(two.err.find("--model"), std::string::npos) << two.err;
  const CliRun badk =
      Tribors("eval --triplet-rates --triplet-k 0 --model " + model + " --camera " + cam + images);
  EXPECT_NE(badk.exit_code, 0);
  EXPECT_NE(badk.err.find("--triplet-k"), std::string::npos) << badk.err;
}

}  // namespace
