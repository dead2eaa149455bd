#pragma once
/// Field-by-field comparison of two recognition results (header-only), for tests that check
/// that two ways of recognizing a frame agree bit for bit, or, for a recognizer that bins a
/// blown-up frame, to rounding.

#include <gtest/gtest.h>

#include <string>

#include "core/recognizer.hpp"

namespace tribors::test {

/// `b` bit for bit `a`; or, with `binning` k > 1, `b` from a recognizer that bins the frame of
/// `a` blown up k x k: pose and covariance within `tolerance` (relative for the covariance),
/// residual and vertex sigma k x a's, and the float shares and contrast within 1e-4 (rounding).
inline void ExpectSameResult(const Result& a, const Result& b, int frame, int binning = 1,
                             double tolerance = 0) {
  SCOPED_TRACE("frame " + std::to_string(frame));
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.reason, b.reason);
  EXPECT_EQ(a.object, b.object);
  EXPECT_EQ(a.view_class, b.view_class);
  if (binning == 1 && tolerance == 0) {
    EXPECT_EQ(a.camera_from_model.R, b.camera_from_model.R);
    EXPECT_EQ(a.camera_from_model.t, b.camera_from_model.t);
    EXPECT_EQ(a.covariance, b.covariance);
  } else {
    EXPECT_LE((a.camera_from_model.R - b.camera_from_model.R).norm(), tolerance);
    EXPECT_LE((a.camera_from_model.t - b.camera_from_model.t).norm(), tolerance);
    EXPECT_LE((a.covariance - b.covariance).norm(), tolerance * (1 + a.covariance.norm()));
  }
  const double rounding = tolerance > 0 ? 1e-4 : 0;  // EXPECT_NEAR within 0: equal
  EXPECT_NEAR(a.score, b.score, rounding);
  EXPECT_NEAR(a.evidence, b.evidence, rounding);
  EXPECT_EQ(a.lines_matched, b.lines_matched);
  const auto k = static_cast<float>(binning);
  EXPECT_NEAR(k * a.vertex_sigma_px, b.vertex_sigma_px, rounding);
  EXPECT_NEAR(a.edge_contrast, b.edge_contrast, rounding);
  EXPECT_NEAR(k * a.residual_px, b.residual_px, rounding);
  EXPECT_EQ(a.hypotheses, b.hypotheses);
  EXPECT_EQ(a.duplicate_starts, b.duplicate_starts);
  EXPECT_EQ(a.segments, b.segments);
}

}  // namespace tribors::test
