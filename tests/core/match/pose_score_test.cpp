#include "core/match/pose_score.hpp"

#include <gtest/gtest.h>

#include "core/recognizer.hpp"

namespace tribors {
namespace {

TEST(AcceptedPoseScore, IsExplainedLengthTimesEdgesTimesEvidenceWithoutTheResidualTerm) {
  EXPECT_DOUBLE_EQ(AcceptedPoseScore(400, 3, 0.8, 1.2, 0), 960);
  EXPECT_DOUBLE_EQ(AcceptedPoseScore(400, 1, 0.8, 1.2, 0), 320);
  EXPECT_DOUBLE_EQ(AcceptedPoseScore(400, 1, 0.8, 0.0, 1.0), 320);
}

TEST(AcceptedPoseScore, HalvesAtAResidualOfScoreResidualPx) {
  EXPECT_DOUBLE_EQ(AcceptedPoseScore(400, 1, 0.8, 1.0, 1.0), 160);
  EXPECT_DOUBLE_EQ(AcceptedPoseScore(400, 1, 0.8, 2.0, 2.0), 160);
}

TEST(AcceptedPoseScore, FallsAsTheResidualGrows) {
  double previous = AcceptedPoseScore(300, 1, 0.9, 0, 1.0);
  for (double r = 0.1; r <= 3.0; r += 0.1) {
    const double s = AcceptedPoseScore(300, 1, 0.9, r, 1.0);
    EXPECT_LT(s, previous) << r;
    previous = s;
  }
}

// Render 165 of the seed-13 suite: a pose stretched over a clutter square next to the cube
// explained a little more segment length than the true pose (explained 0.52 at evidence 0.71
// and 1.40 px against 0.56 at 0.82 and 0.26 px): with the default residual term the true pose
// ranks first even when the stretched one explains a quarter more length; without it the
// stretched one wins.
TEST(AcceptedPoseScore, ATightPoseOutranksALongerLooseOne) {
  const double r = RecognizerOptions{}.score_residual_px;
  ASSERT_GT(r, 0);
  const double truth = 300, stretched = 1.25 * truth;
  EXPECT_GT(AcceptedPoseScore(truth, 1, 0.82, 0.26, r),
            AcceptedPoseScore(stretched, 1, 0.71, 1.40, r));
  EXPECT_LT(AcceptedPoseScore(truth, 1, 0.82, 0.26, 0),
            AcceptedPoseScore(stretched, 1, 0.71, 1.40, 0));
}

// Held-out render S18/19: a pose 14 px off, 4 edges explaining 288 px at evidence 0.86 and
// 0.66 px, outranked the true pose, 6 edges explaining 346 px at evidence 0.98 and 1.19 px (its
// two sliver edges scatter more): the edge count ranks the true pose first.
TEST(AcceptedPoseScore, MoreMatchedEdgesOutrankFewerTighterOnes) {
  const double r = RecognizerOptions{}.score_residual_px;
  EXPECT_GT(AcceptedPoseScore(346, 6, 0.975, 1.185, r), AcceptedPoseScore(288, 4, 0.86, 0.655, r));
  EXPECT_LT(AcceptedPoseScore(346, 1, 0.975, 1.185, r), AcceptedPoseScore(288, 1, 0.86, 0.655, r));
}

}  // namespace
}  // namespace tribors
