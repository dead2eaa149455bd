#pragma once
/// Synthetic grey images of a model's faces with ground truth (tools/render, `tribors render`).
///
/// A Renderer is built once for a model and a camera and then renders any number of images; it
/// owns its buffers (z-buffer, per-sample ids, accumulation, shadow maps, background, output) and
/// reuses them, so after the first image only small temporaries remain per call (OpenCV's
/// drawing and blur scratch). Not thread-safe: use one Renderer per thread.
///
/// Image formation, per image:
///  * geometry: the model's triangles (Wireframe::triangles, filled by Finalize()) and an optional
///    ground plane, z-buffered on perspective-correct 1/z with fixed-point (1/256 px) edge
///    functions, a top-left fill rule and span-wise row walking, after near-plane (1 mm) and
///    guard-band clipping, through the ideal pinhole of the camera; with lens distortion the
///    ideal image (on a canvas covering the undistorted field of view) is resampled through
///    maps precomputed at construction (cv::remap, bilinear).
///  * anti-aliasing: `samples` sub-pixel positions per pixel (1, 4, 8 or 16; the standard
///    Direct3D patterns, so that near-axis edges get `samples` + 1 coverage levels), one raster
///    pass each, box-filtered. Each distinct triangle covering samples of a pixel is shaded once,
///    at its first sample, and weighted by its coverage (like MSAA).
///  * shading: radiance = albedo * (ambient + sum_k I_k max(0, n.L_k) s_k)
///                        + sum_k I_k ks (n.H_k)^shininess s_k
///    two-sided (n faces the camera); Blinn-Phong with Schlick's approximation of the power;
///    s_k in [0, 1] from a per-light shadow map (orthographic for directional lights, perspective
///    for point lights, fitted to the model's bounding sphere at about twice its image size) with
///    normal offset, face-id self-shadow exclusion and 2x2 percentage-closer filtering; the
///    ground plane receives shadows but casts none; a point light inside the model's bounding
///    sphere casts no shadow. Point lights fall off as 1/d^2, normalized to I at the model's
///    centre. grey = 255 * radiance, clamped at 255.
///  * surface: per-face albedo variation and an optional procedural texture (4-octave periodic
///    value noise in each face's plane, randomly rotated and shifted per face and image);
///  * background: uniform grey (+ optional gradient) or random clutter (background.hpp), which
///    the model is composited over with its coverage;
///  * sensor: Gaussian blur, then noise of variance noise_sigma^2 + noise_gain * grey (a 64k-entry
///    inverse-normal table indexed by 16 random bits), rounding and saturation to 8 bits.
/// Everything random is drawn from SceneParams::seed through tools/render/random.hpp, in separate
/// streams (lights, faces, background, noise: switching clutter on does not move the lights), so
/// a seed gives bit-identical images, also between g++ and clang builds on the same libraries.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"
#include "core/wireframe/visibility.hpp"
#include "core/wireframe/wireframe.hpp"

namespace tribors::tools {

constexpr int kMaxLights = 8;

struct Light {
  enum class Kind : std::uint8_t { kDirectional, kPoint };
  /// The frame `direction`/`position` are given in: the camera's (x right, y down, z forward) or
  /// the model's.
  enum class Frame : std::uint8_t { kCamera, kModel };
  Kind kind = Kind::kDirectional;
  Frame frame = Frame::kCamera;
  Eigen::Vector3d direction{-0.3, -0.5, -1.0};  ///< directional: towards the light (any length > 0)
  Eigen::Vector3d position{0.0, 0.0, 0.0};      ///< [m] point light
  double intensity = 0.8;  ///< irradiance on a surface facing the light (1 = full white)
  bool cast_shadows = true;
};

struct SceneParams {
  std::uint64_t seed = 1;  ///< every random choice of the image derives from it

  // Lights.
  std::vector<Light> lights;  ///< used when not empty (at most kMaxLights)
  int random_lights = 1;      ///< otherwise: this many random lights from the seed (1..kMaxLights)
  double ambient = 0.2;       ///< [0, 1] ambient irradiance

  // Surface.
  double albedo = 0.75;            ///< [0, 1] base albedo of the faces
  double albedo_variation = 0.15;  ///< [0, 1] relative per-face random change (uniform +-)
  double specular = 0.25;          ///< [0, 1] Blinn-Phong specular weight
  double shininess = 30;           ///< Blinn-Phong exponent (>= 1)
  bool texture = false;            ///< procedural albedo texture on the faces
  double texture_amplitude = 0.3;  ///< [0, 1] relative albedo change of the texture
  double texture_scale_m = 0;      ///< [m] finest texture feature; 0 = model diameter / 40

  /// Optional ground plane in the model frame: points x with n.x + d = 0, (n, d) = (x, y, z, w);
  /// it receives shadows, is not part of the ground truth and is rendered as a large square.
  std::optional<Eigen::Vector4d> ground;
  double ground_albedo = 0.5;

  // Shadows, anti-aliasing.
  bool shadows = true;
  int samples = 8;  ///< anti-aliasing samples per pixel: 1, 4, 8 or 16

  // Background.
  bool clutter = true;             ///< random distractor shapes and lines
  int clutter_items = 30;          ///< mean number of clutter shapes (0..1000)
  double background = 0.35;        ///< [0, 1] grey level without clutter
  double background_gradient = 0;  ///< [0, 1] amplitude of a random linear gradient (no clutter)

  // Occlusion: random flat quadrilaterals of random grey in front of the model, each centred
  // near the model's image outline so that it covers part of the model (partial occlusion).
  int occluders = 0;            ///< 0..16
  double occluder_size = 0.35;  ///< (0, 2] their size relative to the model's image radius

  // Sensor.
  double blur_sigma_px = 0.6;  ///< [px] Gaussian blur (0 = none)
  double noise_sigma = 2.0;    ///< [grey levels] additive Gaussian noise
  double noise_gain = 0.03;    ///< [grey levels] signal-dependent (shot) noise variance per level

  /// False and a reason naming the field when a value is out of range.
  [[nodiscard]] bool IsValid(std::string* error) const;
};

/// The visible-edge kind as written in ground-truth files: silhouette, crease, flat, wire.
const char* EdgeKindName(EdgeKind kind);

class Renderer {
 public:
  /// `model` is copied (its `triangles` must be filled, e.g. by Finalize(); a model without
  /// triangles renders as background only). Throws std::invalid_argument when the camera is not
  /// valid. With lens distortion, the undistortion maps are computed here (tens of ms).
  Renderer(const Wireframe& model, const Camera& camera);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Renders the model seen from `camera_from_model`. Returns a CV_8UC1 image of the camera's
  /// size, owned by the renderer and overwritten by the next call. Throws std::invalid_argument
  /// when `scene` is not valid.
  const cv::Mat& Render(const Pose& camera_from_model, const SceneParams& scene);

  /// Ground truth: the visible pieces of the model's edges (core Visibility, hidden lines removed
  /// against the model's own faces; the ground plane and clutter do not occlude). Valid until
  /// the next call. Occluders are not applied here: see OccludedEdges().
  std::span<const VisiblePiece> VisibleEdges(const Pose& camera_from_model,
                                             double min_length_px = 0.5);

  /// The occluders of the last Render() (image polygons, pixels; empty without occluders).
  using Quad = std::array<Eigen::Vector2d, 4>;
  [[nodiscard]] std::span<const Quad> occluders() const;

  /// VisibleEdges() with the parts covered by the last Render()'s occluders removed (a piece
  /// may split in two; s0/s1 stay exact along the model edge). Valid until the next call.
  std::span<const VisiblePiece> OccludedEdges(const Pose& camera_from_model,
                                              double min_length_px = 0.5);

  /// The last Render()'s scene before occluders, blur and noise (CV_32FC1 grey levels, not
  /// clamped; empty before the first Render()). Overwritten by the next call. Its steps across
  /// the ground-truth edges are what the lights, albedos, texture and background give them,
  /// whatever covers them: a condition of the scene, to set against `noise_sigma`.
  [[nodiscard]] const cv::Mat& SceneImage() const;

  [[nodiscard]] const Camera& camera() const;
  /// Centre [m] (of the bounding box) and radius [m] (largest vertex distance to the centre) of
  /// the model, in the model frame.
  [[nodiscard]] Eigen::Vector3d model_centre() const;
  [[nodiscard]] double model_radius() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tribors::tools
