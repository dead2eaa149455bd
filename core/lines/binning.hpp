#pragma once
/// Software binning of 8-bit frames: the k x k box average a camera's binning gives. A frame of a
/// high-resolution sensor is recognized at the resolution its model was trained for (a 2448 x 2048
/// sensor binned by 2 gives 1224 x 1024), where the extractor's and the verifier's pixel scales
/// were tuned and every frame costs a quarter of the pixels.

#include "core/image.hpp"

namespace tribors {

inline constexpr int kMaxBinning = 4;

/// A side of `side` px binned by k: whole blocks only (a remainder of fewer than k px is dropped).
[[nodiscard]] constexpr int BinnedSide(int side, int k) {
  return k > 0 ? side / k : 0;
}

/// out(x, y) = the mean of in over columns k x .. k x + k - 1 and rows k y .. k y + k - 1,
/// rounded half up. `out` must be BinnedSide(in.width, k) x BinnedSide(in.height, k) and not
/// overlap `in`; k in 1..kMaxBinning. False (nothing written) otherwise. Allocation-free.
bool BinImage(const ImageView& in, int k, const MutableImageView& out);

}  // namespace tribors
