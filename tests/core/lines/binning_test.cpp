// BinImage: the k x k block mean, rounded half up, over whole blocks of any stride; refused
// sizes and factors write nothing.
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "core/lines/binning.hpp"

namespace tribors {
namespace {

TEST(Binning, BlockMeansRoundedHalfUpOverWholeBlocks) {
  // 7 x 5 pixels in rows of 9 bytes (2 bytes of padding that must not be read into the means).
  const int w = 7, h = 5, stride = 9;
  std::vector<std::uint8_t> in(static_cast<std::size_t>(stride * h), 255);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      in[static_cast<std::size_t>(y * stride + x)] = static_cast<std::uint8_t>(10 * x + y);
  const ImageView view{in.data(), w, h, stride};
  for (int k = 1; k <= kMaxBinning; ++k) {
    const int bw = BinnedSide(w, k), bh = BinnedSide(h, k);
    ASSERT_GT(bw, 0);
    std::vector<std::uint8_t> out(static_cast<std::size_t>(bw * bh), 0);
    ASSERT_TRUE(BinImage(view, k, {out.data(), bw, bh, bw})) << "k " << k;
    for (int y = 0; y < bh; ++y)
      for (int x = 0; x < bw; ++x) {
        int sum = 0;
        for (int dy = 0; dy < k; ++dy)
          for (int dx = 0; dx < k; ++dx)
            sum += 10 * (k * x + dx) + (k * y + dy);
        const int expected = (sum + k * k / 2) / (k * k);
        EXPECT_EQ(out[static_cast<std::size_t>(y * bw + x)], expected)
            << "k " << k << " at " << x << ", " << y;
      }
  }
  // 2 x 2 of 0, 0, 0, 1 is 0.25 -> 0; of 0, 1, 1, 0 is 0.5 -> 1 (half up); 255s stay 255.
  const std::uint8_t q[8] = {0, 0, 255, 255, 0, 1, 255, 255};
  std::uint8_t o[2] = {9, 9};
  ASSERT_TRUE(BinImage({q, 4, 2, 4}, 2, {o, 2, 1, 2}));
  EXPECT_EQ(o[0], 0);
  EXPECT_EQ(o[1], 255);
  const std::uint8_t half[4] = {0, 1, 1, 0};
  ASSERT_TRUE(BinImage({half, 2, 2, 2}, 2, {o, 1, 1, 1}));
  EXPECT_EQ(o[0], 1);
}

TEST(Binning, WrongSizesAndFactorsWriteNothing) {
  std::vector<std::uint8_t> in(64 * 48, 7), out(32 * 24, 0);
  const ImageView view{in.data(), 64, 48, 64};
  EXPECT_FALSE(BinImage(view, 0, {out.data(), 64, 48, 64}));
  EXPECT_FALSE(BinImage(view, kMaxBinning + 1, {out.data(), 12, 9, 12}));
  EXPECT_FALSE(BinImage(view, 2, {out.data(), 31, 24, 32}));  // not the binned width
  EXPECT_FALSE(BinImage(view, 2, {out.data(), 32, 24, 16}));  // stride below the width
  EXPECT_FALSE(BinImage(view, 2, {nullptr, 32, 24, 32}));     // no output
  EXPECT_FALSE(BinImage({nullptr, 64, 48, 64}, 2, {out.data(), 32, 24, 32}));
  EXPECT_FALSE(BinImage({in.data(), 1, 1, 1}, 2, {out.data(), 0, 0, 0}));  // no whole block
  for (std::uint8_t v : out)
    EXPECT_EQ(v, 0);
  EXPECT_TRUE(BinImage(view, 2, {out.data(), 32, 24, 32}));
  EXPECT_EQ(out[0], 7);
}

}  // namespace
}  // namespace tribors
