#include "core/lines/binning.hpp"

#include <cstdint>

namespace tribors {

namespace {

template <int K>
void BinRows(const ImageView& in, const MutableImageView& out) {
  constexpr unsigned kHalf = K * K / 2, kArea = K * K;
  for (int y = 0; y < out.height; ++y) {
    const std::uint8_t* rows[K];
    for (int r = 0; r < K; ++r)
      rows[r] = in.row(K * y + r);
    std::uint8_t* o = out.row(y);
    for (int x = 0; x < out.width; ++x) {
      unsigned sum = kHalf;
      for (int r = 0; r < K; ++r)
        for (int c = 0; c < K; ++c)
          sum += rows[r][K * x + c];
      o[x] = static_cast<std::uint8_t>(sum / kArea);
    }
  }
}

}  // namespace

bool BinImage(const ImageView& in, int k, const MutableImageView& out) {
  if (in.empty() || k < 1 || k > kMaxBinning || out.data == nullptr ||
      out.width != BinnedSide(in.width, k) || out.height != BinnedSide(in.height, k) ||
      out.width <= 0 || out.height <= 0 || out.stride < out.width || in.stride < in.width)
    return false;
  switch (k) {
    case 1:
      BinRows<1>(in, out);
      break;
    case 2:
      BinRows<2>(in, out);
      break;
    case 3:
      BinRows<3>(in, out);
      break;
    default:
      BinRows<4>(in, out);
      break;
  }
  return true;
}

}  // namespace tribors
