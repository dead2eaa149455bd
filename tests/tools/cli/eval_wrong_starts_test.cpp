// `tribors eval --wrong-starts`: 22 wrong-but-close starts verified around every reference pose;
// the accepted ones are graded, those more than --max-error-px off are listed.
#include <gtest/gtest.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/support/run_command.hpp"
#include "tests/support/test_paths.hpp"

namespace {

using CliRun = tribors::test::CommandRun;
using tribors::test::Tribors;

class CliEvalWrongStarts : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_ = tribors::test::TempDir() + "/cube_wrong_starts.trbm";
    const CliRun t = Tribors("train " + tribors::test::VispPath("mbt/cube.cao") + " -o " + model_ +
                             " --camera " + cam() + " --distance 0.4:0.8 --views 60 --renders 6" +
                             " --seed 5 --quiet");
    ASSERT_EQ(t.exit_code, 0) << t.err;
  }
  static std::string cam() { return tribors::test::DataPath("visp-cube/camera.yaml"); }
  static std::string truth() { return tribors::test::DataPath("visp-cube/reference_poses.txt"); }
  static std::string images() {
    std::string s;
    for (const char* f : {"mbt/cube/image0010.pgm", "mbt/cube/image0100.pgm",
                          "mbt/cube/image0150.pgm", "mbt/cube/image0176.pgm"})
      s.append(" ").append(tribors::test::VispPath(f));
    return s;
  }
  static std::string model_;
};
std::string CliEvalWrongStarts::model_;

TEST_F(CliEvalWrongStarts, CountsAndGradesTheStarts) {
  const CliRun r = Tribors("eval --json --wrong-starts --budget-ms 0 --model " + model_ +
                           " --camera " + cam() + " --truth " + truth() + images());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const auto& w = j["wrong_starts"];
  ASSERT_TRUE(w.is_object()) << r.out;
  EXPECT_EQ(w["tried"], 4 * 22);
  const int accepted = w["accepted"], wrong = w["wrong"], back = w["refined_back"];
  EXPECT_EQ(back + wrong, accepted);
  EXPECT_LE(accepted, 4 * 22);
  EXPECT_GT(back, 0);  // some starts (the depth moves) refine back onto the cube
  EXPECT_DOUBLE_EQ(w["wrong_share"].get<double>(), wrong / 88.0);
  ASSERT_EQ(w["accepted_wrong"].size(), static_cast<std::size_t>(wrong));
  for (const auto& a : w["accepted_wrong"]) {
    EXPECT_GT(a["max_reprojection_px"].get<double>(), 5.0);
    EXPECT_TRUE(a["start"].is_string());
    EXPECT_EQ(a["status"], "match");
    EXPECT_GE(a["lines_matched"].get<int>(), 3);
    EXPECT_GE(a["evidence"].get<double>(), 0.6);
    EXPECT_EQ(
        a["pose_line"].get<std::string>().rfind(std::to_string(a["frame"].get<int>()) + " ", 0),
        0u);
  }
  std::printf("%d of 88 wrong starts accepted: %d refined back, %d wrong\n", accepted, back, wrong);

  const CliRun table = Tribors("eval --wrong-starts --budget-ms 0 --model " + model_ +
                               " --camera " + cam() + " --truth " + truth() + images());
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(
      table.out.find("wrong starts     88 verified: " + std::to_string(back) +
                     " refined back onto the object, " + std::to_string(wrong) + " accepted wrong"),
      std::string::npos)
      << table.out;

  const CliRun plain = Tribors("eval --json --budget-ms 0 --model " + model_ + " --camera " +
                               cam() + " --truth " + truth() + images());
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_FALSE(nlohmann::json::parse(plain.out).contains("wrong_starts"));
}

// --verify-truth verifies from each reference pose itself: every miss is the search's (the true
// pose verifies) or the verifier's, and each frame says which.
TEST_F(CliEvalWrongStarts, VerifyTruthSplitsTheMisses) {
  const CliRun r = Tribors("eval --json --verify-truth --budget-ms 0 --model " + model_ +
                           " --camera " + cam() + " --truth " + truth() + images());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const auto& v = j["verify_truth"];
  ASSERT_TRUE(v.is_object()) << r.out;
  const int graded = j["graded"], correct = j["correct"];
  EXPECT_EQ(v["graded"], graded);
  const int verified = v["verified"], search = v["misses_search"], verifier = v["misses_verifier"];
  EXPECT_EQ(search + verifier, graded - correct);
  int verified_frames = 0, search_frames = 0;
  for (const auto& f : j["per_frame"]) {
    ASSERT_TRUE(f["at_truth"].is_object()) << f;
    const bool at_truth = f["at_truth"]["correct"];
    verified_frames += at_truth;
    search_frames += at_truth && !f["correct"].get<bool>();
    if (at_truth) {
      EXPECT_EQ(f["at_truth"]["status"], "match") << f;
      EXPECT_GE(f["at_truth"]["lines_matched"].get<int>(), 3) << f;
      EXPECT_EQ(f["at_truth"]["pose"]["t"].size(), 3u) << f;
    } else if (f["at_truth"]["status"] == "reject") {
      EXPECT_TRUE(f["at_truth"]["reason"].is_string()) << f;
    }
  }
  EXPECT_EQ(verified_frames, verified);
  EXPECT_EQ(search_frames, search);
  // The split by faint edges at the true pose adds up to the totals, frame by frame.
  ASSERT_EQ(v["by_faint_edges"].size(), 3u) << v;
  int group_graded = 0, group_correct = 0, group_verified = 0;
  for (const auto& g : v["by_faint_edges"]) {
    group_graded += g["graded"].get<int>();
    group_correct += g["correct"].get<int>();
    group_verified += g["verified"].get<int>();
  }
  EXPECT_EQ(group_graded, graded);
  EXPECT_EQ(group_correct, correct);
  EXPECT_EQ(group_verified, verified);
  for (const auto& f : j["per_frame"]) {
    const int edges = f["at_truth"]["edges"], faint = f["at_truth"]["faint_edges"];
    EXPECT_GE(edges, 4) << f;  // the real cube shows at least a face at every reference pose
    EXPECT_LE(edges, 9) << f;
    EXPECT_GE(faint, 0) << f;
    EXPECT_LE(faint, edges) << f;
  }
  // The correct matches' vertex_sigma_px against their error: both summaries are there.
  EXPECT_GT(j["vertex_sigma_px"]["p50"].get<double>(), 0.0) << r.out;
  EXPECT_GE(j["vertex_sigma_px"]["p90"].get<double>(), j["vertex_sigma_px"]["p50"].get<double>());
  EXPECT_GT(j["error_over_sigma"]["p50"].get<double>(), 0.0) << r.out;
  EXPECT_LT(j["error_over_sigma"]["p50"].get<double>(), 20.0) << r.out;
  // The matches' edge_contrast: the summary is that of the per-frame values.
  std::vector<double> contrasts;
  for (const auto& f : j["per_frame"])
    if (f["status"] == "match") contrasts.push_back(f["edge_contrast"].get<double>());
  ASSERT_FALSE(contrasts.empty()) << r.out;
  EXPECT_NEAR(j["edge_contrast"]["min"].get<double>(),
              *std::min_element(contrasts.begin(), contrasts.end()), 0.006);  // JSON: 1/100
  EXPECT_GT(j["edge_contrast"]["min"].get<double>(), 0.0) << r.out;
  EXPECT_GE(j["edge_contrast"]["p10"].get<double>(), j["edge_contrast"]["min"].get<double>());
  EXPECT_GE(j["edge_contrast"]["p50"].get<double>(), j["edge_contrast"]["p10"].get<double>());
  // The real cube frames: the verifier accepts the reference pose of at least 3 of the 4.
  EXPECT_GE(verified, 3) << r.out;
  std::printf("at the reference pose %d of %d verified; misses: %d search, %d verifier\n", verified,
              graded, search, verifier);

  const CliRun table = Tribors("eval --verify-truth --budget-ms 0 --model " + model_ +
                               " --camera " + cam() + " --truth " + truth() + images());
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("at true pose     " + std::to_string(verified) + " / " +
                           std::to_string(graded) +
                           " verified correct; misses: " + std::to_string(search) + " search"),
            std::string::npos)
      << table.out;
  EXPECT_NE(table.out.find("  pose sigma       p50 "), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("  edge contrast    min "), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("  by faint edges   "), std::string::npos) << table.out;
  const CliRun bad_grey = Tribors("eval --verify-truth --faint-grey -1 --model " + model_ +
                                  " --camera " + cam() + " --truth " + truth() + images());
  EXPECT_EQ(bad_grey.exit_code, 2);
  EXPECT_NE(bad_grey.err.find("--faint-grey"), std::string::npos) << bad_grey.err;
  const CliRun plain = Tribors("eval --json --budget-ms 0 --model " + model_ + " --camera " +
                               cam() + " --truth " + truth() + images());
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_FALSE(nlohmann::json::parse(plain.out).contains("verify_truth"));
  const CliRun no_truth =
      Tribors("eval --verify-truth --model " + model_ + " --camera " + cam() + images());
  EXPECT_NE(no_truth.exit_code, 0);
  EXPECT_NE(no_truth.err.find("--verify-truth"), std::string::npos) << no_truth.err;
  EXPECT_NE(no_truth.err.find("--truth"), std::string::npos) << no_truth.err;
}

TEST_F(CliEvalWrongStarts, NeedsReferencePoses) {
  const CliRun r =
      Tribors("eval --wrong-starts --model " + model_ + " --camera " + cam() + images());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("--wrong-starts"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--truth"), std::string::npos) << r.err;
  const CliRun rates = Tribors("eval --wrong-starts --triplet-rates --model " + model_ +
                               " --camera " + cam() + " --truth " + truth() + images());
  EXPECT_NE(rates.exit_code, 0);
  EXPECT_NE(rates.err.find("--wrong-starts"), std::string::npos) << rates.err;
}

// Every frame's entry says how many hypotheses the search verified and, for a match, what the
// verifier measured; a negative that is matched is listed with the same figures, in the JSON and
// in the table. The cube frames passed as negatives too: each is a false accept exactly when it
// is a match as a positive.
TEST_F(CliEvalWrongStarts, ListsTheFalseAcceptsWithWhatTheVerifierMeasured) {
  const std::string common = " --budget-ms 0 --model " + model_ + " --camera " + cam() +
                             " --truth " + truth() + images() + " --negatives" + images();
  const CliRun r = Tribors("eval --json" + common);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  std::vector<std::string> matched;
  for (const auto& f : j["per_frame"]) {
    EXPECT_GE(f["hypotheses"].get<int>(), f["status"] == "match" ? 1 : 0) << f;
    if (f["status"] != "match") continue;
    matched.push_back(f["image"]);
    EXPECT_GE(f["evidence"].get<double>(), 0.7) << f;  // min_evidence
    EXPECT_LE(f["evidence"].get<double>(), 1.0) << f;
    EXPECT_LE(f["continuation"].get<double>(), f["evidence"].get<double>() - 0.3) << f;
    EXPECT_GE(f["lines_matched"].get<int>(), 3) << f;
  }
  ASSERT_FALSE(matched.empty()) << r.out;
  EXPECT_EQ(j["false_accepts"], static_cast<int>(matched.size()));
  ASSERT_EQ(j["negative_matches"].size(), matched.size());
  const CliRun table = Tribors("eval" + common);
  ASSERT_EQ(table.exit_code, 0) << table.err;
  for (std::size_t i = 0; i < matched.size(); ++i) {
    const auto& n = j["negative_matches"][i];
    EXPECT_EQ(n["image"], matched[i]);
    EXPECT_EQ(n["status"], "match");
    EXPECT_GE(n["hypotheses"].get<int>(), 1);
    EXPECT_NE(table.out.find("    false accept   " + matched[i] + ": evidence "), std::string::npos)
        << table.out;
  }
}

}  // namespace
