#pragma once
/// Field-by-field comparison of two recognition results (header-only), for tests that check
/// that two ways of recognizing a frame agree bit for bit.

#include <gtest/gtest.h>

#include <string>

#include "core/recognizer.hpp"

namespace tribors::test {

inline void ExpectSameResult(const Result& a, const Result& b, int frame) {
  SCOPED_TRACE("frame " + std::to_string(frame));
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.reason, b.reason);
  EXPECT_EQ(a.object, b.object);
  EXPECT_EQ(a.view_class, b.view_class);
  EXPECT_EQ(a.camera_from_model.R, b.camera_from_model.R);
  EXPECT_EQ(a.camera_from_model.t, b.camera_from_model.t);
  EXPECT_EQ(a.covariance, b.covariance);
  EXPECT_EQ(a.score, b.score);
  EXPECT_EQ(a.evidence, b.evidence);
  EXPECT_EQ(a.lines_matched, b.lines_matched);
  EXPECT_EQ(a.vertex_sigma_px, b.vertex_sigma_px);
  EXPECT_EQ(a.edge_contrast, b.edge_contrast);
  EXPECT_EQ(a.residual_px, b.residual_px);
  EXPECT_EQ(a.hypotheses, b.hypotheses);
  EXPECT_EQ(a.duplicate_starts, b.duplicate_starts);
  EXPECT_EQ(a.segments, b.segments);
}

}  // namespace tribors::test
