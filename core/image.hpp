#pragma once
/// Non-owning views of 8-bit grey images. The hot path passes these around; nobody copies pixels.

#include <cstddef>
#include <cstdint>

namespace tribors {

/// A read-only 8-bit grey image. `stride` is in bytes between row starts and may exceed `width`.
/// Pixel (x, y) is at data[y * stride + x]; the centre of the top-left pixel is (0, 0).
struct ImageView {
  const std::uint8_t* data = nullptr;
  int width = 0;              ///< [px]
  int height = 0;             ///< [px]
  std::ptrdiff_t stride = 0;  ///< [bytes] between the starts of consecutive rows

  [[nodiscard]] bool empty() const { return data == nullptr || width <= 0 || height <= 0; }
  [[nodiscard]] const std::uint8_t* row(int y) const { return data + y * stride; }
  [[nodiscard]] std::uint8_t at(int x, int y) const { return data[y * stride + x]; }
};

/// A writable 8-bit grey image view (same layout as ImageView).
struct MutableImageView {
  std::uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  std::ptrdiff_t stride = 0;

  [[nodiscard]] std::uint8_t* row(int y) const { return data + y * stride; }
  [[nodiscard]] ImageView view() const { return {data, width, height, stride}; }
};

}  // namespace tribors
