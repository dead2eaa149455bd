#pragma once
/// Aravis' in-process fake GigE Vision camera on 127.0.0.1 serving real ViSP cube frames (header-
/// only; the test links Aravis through tribors_camera). The image of a frame is chosen by its GVSP
/// frame id (cube frames 0, 10, 20, 30 in turn), so every delivered frame can be checked.

#include <arv.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "drivers/camera/pgm.hpp"
#include "tests/support/test_paths.hpp"

namespace tribors::test {

inline constexpr int kW = 640;
inline constexpr int kH = 480;
inline constexpr int kImages = 4;

struct Pattern {
  std::vector<std::vector<std::uint8_t>> images;  // 8-bit, kW x kH
  // For the payload size of the fill buffer. Set after the fake camera's thread has started and
  // read by Fill() on that thread: atomic (the handover through Aravis' GMutex is invisible to
  // ThreadSanitizer).
  std::atomic<ArvFakeCamera*> camera{nullptr};
};

// The expected 8-bit frame for a GVSP frame id.
inline const std::vector<std::uint8_t>& Expected(const Pattern& p, std::uint64_t frame_id) {
  return p.images[frame_id % p.images.size()];
}

inline void Fill(ArvBuffer* buffer, void* data, guint32, guint32, ArvPixelFormat format) {
  const auto* p = static_cast<const Pattern*>(data);
  // arv_buffer_get_data() reports the received size (0 while filling): the buffer holds the
  // fake camera's payload.
  auto* out = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
  ArvFakeCamera* const camera = p->camera.load(std::memory_order_acquire);
  const std::size_t size = camera ? arv_fake_camera_get_payload(camera) : 0;
  const int w = arv_buffer_get_image_width(buffer);
  const int h = arv_buffer_get_image_height(buffer);
  if (out == nullptr || w != kW || h != kH) return;
  const auto& img = Expected(*p, arv_buffer_get_frame_id(buffer));
  if (format == ARV_PIXEL_FORMAT_MONO_16) {
    if (size < static_cast<std::size_t>(kW) * kH * 2) return;
    for (int i = 0; i < kW * kH; ++i) {
      out[2 * i] = static_cast<std::uint8_t>(i & 0xFF);  // low byte: noise the scaling drops
      out[2 * i + 1] = img[i];
    }
  } else if (size >= static_cast<std::size_t>(kW) * kH) {
    std::memcpy(out, img.data(), static_cast<std::size_t>(kW) * kH);
  }
}

/// Cube frame index*10 of visp-images-data, 8-bit, kW x kH (empty when unreadable).
inline std::vector<std::uint8_t> LoadCube(int index) {
  char name[64];
  std::snprintf(name, sizeof(name), "mbt/cube/image%04d.pgm", index * 10);
  const std::string path = VispPath(name);
  std::vector<std::uint8_t> file(kW * kH + 4096);
  camera::PgmInfo info;
  std::size_t size = 0;
  char why[128] = {};
  if (camera::ReadPgmFile(path.c_str(), file.data(), file.size(), &size, &info, why, sizeof(why)) !=
          0 ||
      info.width != kW || info.height != kH)
    return {};
  return std::vector<std::uint8_t>(file.begin() + info.data_offset,
                                   file.begin() + info.data_offset + kW * kH);
}

/// The kImages cube frames a Pattern serves (each empty when unreadable).
inline std::vector<std::vector<std::uint8_t>> CubeImages() {
  std::vector<std::vector<std::uint8_t>> images;
  for (int i = 0; i < kImages; ++i)
    images.push_back(LoadCube(i));
  return images;
}

class FakeCamera {
 public:
  FakeCamera(const std::string& serial, Pattern* pattern, double lost_ratio = 0.0) {
    fake_ = arv_gv_fake_camera_new("127.0.0.1", serial.c_str());
    ArvFakeCamera* const camera = arv_gv_fake_camera_get_fake_camera(fake_);
    pattern->camera.store(camera, std::memory_order_release);
    arv_fake_camera_set_fill_pattern(camera, &Fill, pattern);
    if (lost_ratio > 0.0) g_object_set(fake_, "gvsp-lost-ratio", lost_ratio, nullptr);
  }
  ~FakeCamera() { g_object_unref(fake_); }  // pattern->camera dangles until the next camera
  bool running() const { return arv_gv_fake_camera_is_running(fake_); }

 private:
  ArvGvFakeCamera* fake_;
};

}  // namespace tribors::test
