#pragma once
/// A vector whose capacity is fixed when it is built. push_back() returns false when full instead
/// of growing, so code on the hot path can never allocate through it.

#include <cassert>
#include <cstddef>
#include <memory>
#include <span>

namespace tribors {

template <typename T>
class FixedVector {
 public:
  FixedVector() = default;
  explicit FixedVector(std::size_t capacity)
      : data_(std::make_unique<T[]>(capacity)), capacity_(capacity) {}

  FixedVector(FixedVector&&) noexcept = default;
  FixedVector& operator=(FixedVector&&) noexcept = default;
  FixedVector(const FixedVector&) = delete;
  FixedVector& operator=(const FixedVector&) = delete;

  /// False (nothing written) when full.
  [[nodiscard]] bool push_back(const T& v) {
    if (size_ == capacity_) return false;
    data_[size_++] = v;
    return true;
  }
  void clear() { size_ = 0; }
  /// Shrinks to n <= size().
  void truncate(std::size_t n) {
    assert(n <= size_);
    size_ = n;
  }
  /// Grows the logical size to n <= capacity() (elements keep whatever they held).
  void resize_within_capacity(std::size_t n) {
    assert(n <= capacity_);
    size_ = n;
  }
  void pop_back() {
    assert(size_ > 0);
    --size_;
  }

  [[nodiscard]] std::size_t size() const { return size_; }
  [[nodiscard]] std::size_t capacity() const { return capacity_; }
  [[nodiscard]] bool empty() const { return size_ == 0; }
  [[nodiscard]] bool full() const { return size_ == capacity_; }

  T& operator[](std::size_t i) {
    assert(i < size_);
    return data_[i];
  }
  const T& operator[](std::size_t i) const {
    assert(i < size_);
    return data_[i];
  }
  T& back() { return data_[size_ - 1]; }
  T* begin() { return data_.get(); }
  T* end() { return data_.get() + size_; }
  const T* begin() const { return data_.get(); }
  const T* end() const { return data_.get() + size_; }
  T* data() { return data_.get(); }
  const T* data() const { return data_.get(); }
  std::span<T> span() { return {data_.get(), size_}; }
  std::span<const T> span() const { return {data_.get(), size_}; }

 private:
  std::unique_ptr<T[]> data_;
  std::size_t capacity_ = 0;
  std::size_t size_ = 0;
};

}  // namespace tribors
