// The synthetic renderer: determinism, photometry (Lambert, shadows), geometry (edge positions,
// distortion, clipping) and its ground truth.
#include "tools/render/renderer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <vector>

#include "tools/common/step_contrast.hpp"
#include "tools/render/random.hpp"

namespace tribors::tools {
namespace {

constexpr double kGreyTol = 1.0;    // [grey levels] rounding of the 8-bit output
constexpr double kEdgeTolPx = 0.5;  // [px] step position along a row (the brief's tolerance)
constexpr double kGtTolPx = 1e-6;   // [px] ground truth vs projected vertices

/// Axis-aligned box centred at the origin with half sizes h (model frame).
Wireframe Box(const Eigen::Vector3d& h) {
  Wireframe w;
  for (int i = 0; i < 8; ++i)
    w.vertices.emplace_back((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(),
                            (i & 4) ? h.z() : -h.z());
  const std::uint32_t faces[6][4] = {{0, 2, 6, 4}, {1, 5, 7, 3}, {0, 4, 5, 1},
                                     {2, 3, 7, 6}, {0, 1, 3, 2}, {4, 6, 7, 5}};
  for (const auto& f : faces)
    w.faces.push_back({{f[0], f[1], f[2], f[3]}, "", {}});
  std::string error;
  EXPECT_TRUE(w.Finalize(&error)) << error;
  return w;
}

Camera TestCamera(Distortion d = {}) {
  return Camera(640, 480, 500, 500, 320, 240, d);
}

/// A clean scene: one light, no texture/clutter/blur/noise, fixed albedo.
SceneParams CleanScene(const Light& light) {
  SceneParams s;
  s.lights = {light};
  s.ambient = 0.2;
  s.albedo = 0.8;
  s.albedo_variation = 0;
  s.specular = 0;
  s.clutter = false;
  s.background = 0.2;
  s.background_gradient = 0;
  s.blur_sigma_px = 0;
  s.noise_sigma = 0;
  s.noise_gain = 0;
  return s;
}

Light Directional(const Eigen::Vector3d& towards_light, double intensity,
                  Light::Frame frame = Light::Frame::kCamera) {
  Light l;
  l.kind = Light::Kind::kDirectional;
  l.frame = frame;
  l.direction = towards_light;
  l.intensity = intensity;
  return l;
}

Pose Frontal(double distance) {
  Pose p;
  p.t = {0, 0, distance};
  return p;
}

/// Sub-pixel position of a dark->bright (or bright->dark) step along row y between x0 and x1,
/// from the area under the normalized profile (exact for a box-filtered ideal step).
double StepPosition(const cv::Mat& img, int y, int x0, int x1, double dark, double bright) {
  double covered = 0;
  for (int x = x0; x <= x1; ++x)
    covered += (img.at<std::uint8_t>(y, x) - dark) / (bright - dark);
  // Rising step at e: pixels x > e are bright; sum over [x0, x1] = x1 + 0.5 - e.
  return x1 + 0.5 - covered;
}

TEST(RendererTest, SameSeedGivesBitIdenticalImagesDifferentSeedDiffers) {
  const Wireframe box = Box({0.05, 0.04, 0.03});
  const Camera cam = TestCamera();
  const Pose pose = Pose::LookAt({0.25, -0.2, 0.3}, {0, 0, 0}, {0, 0, 1});
  SceneParams scene;  // defaults: AA, shadows, clutter, noise
  scene.texture = true;
  scene.random_lights = 3;
  scene.seed = 42;
  Renderer a(box, cam), b(box, cam);
  const cv::Mat first = a.Render(pose, scene).clone();
  const cv::Mat again = a.Render(pose, scene).clone();  // reused buffers
  const cv::Mat other = b.Render(pose, scene).clone();  // another renderer
  ASSERT_EQ(first.type(), CV_8UC1);
  ASSERT_EQ(first.size(), cv::Size(640, 480));
  EXPECT_EQ(cv::norm(first, again, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(first, other, cv::NORM_INF), 0);
  scene.seed = 43;
  const cv::Mat different = a.Render(pose, scene);
  EXPECT_GT(cv::countNonZero(first != different), 640 * 480 / 4);
}

TEST(RendererTest, FrontalCubeHasTheLambertGreyAndItsEdgeAtTheProjectedPosition) {
  const Wireframe cube = Box({0.05, 0.05, 0.05});
  const Camera cam = TestCamera();
  Renderer r(cube, cam);
  const double albedo = 0.8, ambient = 0.2, intensity = 0.6, bg = 0.2;
  // Light straight from the camera: n.L = 1 on the front face.
  cv::Mat img = r.Render(Frontal(0.5), CleanScene(Directional({0, 0, -1}, intensity))).clone();
  const double inside = 255 * albedo * (ambient + intensity), outside = 255 * bg;
  EXPECT_NEAR(img.at<std::uint8_t>(240, 320), inside, kGreyTol);
  EXPECT_NEAR(img.at<std::uint8_t>(240, 100), outside, kGreyTol);
  EXPECT_NEAR(img.at<std::uint8_t>(240, 320) - img.at<std::uint8_t>(240, 100),
              255 * (albedo * (ambient + intensity) - bg), 2 * kGreyTol);
  // The front face (z = 0.45 m) spans x = 320 -+ 500 * 0.05 / 0.45.
  const double half = 500 * 0.05 / 0.45;
  for (int y : {200, 240, 281}) {
    EXPECT_NEAR(StepPosition(img, y, 255, 275, outside, inside), 320 - half, kEdgeTolPx) << y;
    // Falling step on the right: count the dark share instead.
    double dark = 0;
    for (int x = 365; x <= 385; ++x)
      dark += (inside - img.at<std::uint8_t>(y, x)) / (inside - outside);
    EXPECT_NEAR(385 + 0.5 - dark, 320 + half, kEdgeTolPx) << y;
  }
  // Lambert's cosine: the light 60 degrees off the normal halves the diffuse term.
  const double a = 60 * std::numbers::pi / 180;
  img = r.Render(Frontal(0.5), CleanScene(Directional({std::sin(a), 0, -std::cos(a)}, intensity)));
  EXPECT_NEAR(img.at<std::uint8_t>(240, 320), 255 * albedo * (ambient + 0.5 * intensity), kGreyTol);
  // A point light behind the camera at the same distance scale: same grey at the centre (its
  // fall-off is normalized at the model's centre; the front face is 0.05 m nearer).
  Light point;
  point.kind = Light::Kind::kPoint;
  point.position = {0, 0, -0.5};
  point.intensity = intensity;
  img = r.Render(Frontal(0.5), CleanScene(point));
  const double falloff = (1.0 * 1.0) / (0.95 * 0.95);
  EXPECT_NEAR(img.at<std::uint8_t>(240, 320), 255 * albedo * (ambient + intensity * falloff),
              kGreyTol);
}

TEST(RendererTest, AntiAliasingGivesIntermediateGreysOnTheBoundary) {
  const Wireframe cube = Box({0.05, 0.05, 0.05});
  Renderer r(cube, TestCamera());
  SceneParams s = CleanScene(Directional({0, 0, -1}, 0.6));
  s.samples = 16;
  const cv::Mat img = r.Render(Pose::FromRvecT({0, 0, 0.3}, {0, 0, 0.5}), s);
  int intermediate = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const int v = img.at<std::uint8_t>(y, x);
      intermediate += v > 60 && v < 155;
    }
  // A rotated square of side ~111 px has a boundary of ~444 px, each crossing partial pixels.
  EXPECT_GT(intermediate, 300);
  s.samples = 1;
  const cv::Mat aliased = r.Render(Pose::FromRvecT({0, 0, 0.3}, {0, 0, 0.5}), s);
  int partial = 0;
  for (int y = 0; y < aliased.rows; ++y)
    for (int x = 0; x < aliased.cols; ++x) {
      const int v = aliased.at<std::uint8_t>(y, x);
      partial += v > 60 && v < 155;
    }
  EXPECT_EQ(partial, 0);
}

TEST(RendererTest, BoxAboveAGroundPlaneCastsItsShadowWhereTheLightPoints) {
  // Box 0.1 m, its centre at the origin; ground plane z = -0.15; camera 1 m above, looking down.
  const Wireframe box = Box({0.05, 0.05, 0.05});
  const Camera cam = TestCamera();
  const Pose pose = Pose::LookAt({0, 0, 1}, {0, 0, 0}, {0, 1, 0});
  const Eigen::Vector3d towards_light(0.5, 0, 1);  // model frame: the shadow falls towards -x
  SceneParams s = CleanScene(Directional(towards_light, 0.6, Light::Frame::kModel));
  s.ground = Eigen::Vector4d(0, 0, 1, 0.15);
  s.ground_albedo = 0.5;
  Renderer r(box, cam);
  const cv::Mat img = r.Render(pose, s);
  auto grey_at = [&](const Eigen::Vector3d& model_point) {
    const Eigen::Vector2d px = cam.Project(pose.apply(model_point));
    return static_cast<double>(img.at<std::uint8_t>(static_cast<int>(std::lround(px.y())),
                                                    static_cast<int>(std::lround(px.x()))));
  };
  const double ndl = 1 / towards_light.norm();  // ground and top face normals are +z
  const double shadowed = 255 * 0.5 * 0.2, lit = 255 * 0.5 * (0.2 + 0.6 * ndl);
  // Shadow of the box on z = -0.15: x in [-0.15, 0.0], y in [-0.05, 0.05]; the box itself hides
  // x > -0.06 from the camera.
  EXPECT_NEAR(grey_at({-0.12, 0.0, -0.15}), shadowed, kGreyTol);
  EXPECT_NEAR(grey_at({-0.10, 0.03, -0.15}), shadowed, kGreyTol);
  EXPECT_NEAR(grey_at({0.12, 0.0, -0.15}), lit, kGreyTol);    // the lit side
  EXPECT_NEAR(grey_at({-0.12, 0.09, -0.15}), lit, kGreyTol);  // beside the shadow
  EXPECT_NEAR(grey_at({-0.20, 0.0, -0.15}), lit, kGreyTol);   // beyond it
  EXPECT_NEAR(grey_at({0.0, 0.0, 0.05}), 255 * 0.8 * (0.2 + 0.6 * ndl), kGreyTol);  // top face
  // A point light (perspective shadow map): the spot behind the box's centre is dark, a spot
  // aside gets the fall-off-scaled Lambert term.
  {
    Light point;
    point.kind = Light::Kind::kPoint;
    point.frame = Light::Frame::kModel;
    point.position = {0.3, 0, 0.45};
    point.intensity = 0.6;
    SceneParams p = s;
    p.lights = {point};
    const cv::Mat lit_by_point = r.Render(pose, p).clone();
    auto at = [&](const Eigen::Vector3d& x) {
      const Eigen::Vector2d px = cam.Project(pose.apply(x));
      return static_cast<double>(lit_by_point.at<std::uint8_t>(
          static_cast<int>(std::lround(px.y())), static_cast<int>(std::lround(px.x()))));
    };
    EXPECT_NEAR(at({-0.10, 0.0, -0.15}), shadowed, kGreyTol);  // light -> box centre -> ground
    const Eigen::Vector3d q(0.12, 0.0, -0.15), to_light = point.position - q;
    const double falloff = point.position.squaredNorm() / to_light.squaredNorm();
    EXPECT_NEAR(at(q), 255 * 0.5 * (0.2 + 0.6 * falloff * to_light.normalized().z()), kGreyTol);
  }
  // Without shadows the shadowed spot is lit.
  s.shadows = false;
  const cv::Mat no_shadow = r.Render(pose, s).clone();
  const Eigen::Vector2d px = cam.Project(pose.apply(Eigen::Vector3d(-0.12, 0.0, -0.15)));
  EXPECT_NEAR(no_shadow.at<std::uint8_t>(static_cast<int>(std::lround(px.y())),
                                         static_cast<int>(std::lround(px.x()))),
              lit, kGreyTol);
}

TEST(RendererTest, GroundTruthEdgesAreTheProjectedModelEdgesAndLieOnImageSteps) {
  const Wireframe box = Box({0.05, 0.04, 0.03});
  const Camera cam = TestCamera();
  const Pose pose = Pose::LookAt({0.3, -0.25, 0.35}, {0, 0, 0}, {0, 0, 1});
  Renderer r(box, cam);
  SceneParams s = CleanScene(Directional({-0.3, -0.5, -1}, 0.7));
  s.background = 0.05;  // darker than any face (ambient alone gives 0.16)
  const cv::Mat img = r.Render(pose, s).clone();
  const auto pieces = r.VisibleEdges(pose);
  ASSERT_EQ(pieces.size(), 9u);  // a box seen from a corner: 6 silhouette + 3 crease edges
  int silhouettes = 0;
  for (const VisiblePiece& p : pieces) {
    ASSERT_LT(p.edge, box.edges.size());
    const WireEdge& e = box.edges[p.edge];
    EXPECT_NEAR(p.s0, 0, 1e-9);
    EXPECT_NEAR(p.s1, 1, 1e-9);
    const Eigen::Vector2d a = cam.Project(pose.apply(box.vertices[e.a]));
    const Eigen::Vector2d b = cam.Project(pose.apply(box.vertices[e.b]));
    EXPECT_LT((p.p0 - a).norm(), kGtTolPx);
    EXPECT_LT((p.p1 - b).norm(), kGtTolPx);
    silhouettes += p.kind == EdgeKind::kSilhouette;
    // A silhouette edge separates the box from the background: the image differs across it.
    if (p.kind == EdgeKind::kSilhouette) {
      const Eigen::Vector2d mid = 0.5 * (a + b), d = (b - a).normalized(), n(-d.y(), d.x());
      const Eigen::Vector2d q0 = mid + 3 * n, q1 = mid - 3 * n;
      const int g0 = img.at<std::uint8_t>(static_cast<int>(q0.y()), static_cast<int>(q0.x()));
      const int g1 = img.at<std::uint8_t>(static_cast<int>(q1.y()), static_cast<int>(q1.x()));
      EXPECT_GT(std::abs(g0 - g1), 10) << "edge " << p.edge;
    }
  }
  EXPECT_EQ(silhouettes, 6);
  EXPECT_STREQ(EdgeKindName(EdgeKind::kCrease), "crease");
}

TEST(RendererTest, DistortedCameraPutsTheEdgeWhereTheDistortedProjectionIs) {
  const Wireframe cube = Box({0.05, 0.05, 0.05});
  Distortion d;
  d.k1 = -0.4;
  d.k2 = 0.05;
  const Camera cam = TestCamera(d);
  Renderer r(cube, cam);
  const Pose pose{Eigen::Matrix3d::Identity(), {0.08, 0.0, 0.5}};  // off-centre: visible bending
  const cv::Mat img = r.Render(pose, CleanScene(Directional({0, 0, -1}, 0.6))).clone();
  const double inside = 255 * 0.8 * 0.8, outside = 255 * 0.2;
  // The front face's right edge at the height of the principal point.
  const Eigen::Vector2d e = cam.Project(pose.apply(Eigen::Vector3d(0.05, 0.0, -0.05)));
  ASSERT_NEAR(e.y(), 240, 1e-9);
  const int x0 = static_cast<int>(e.x()) - 10, x1 = static_cast<int>(e.x()) + 10;
  double dark = 0;
  for (int x = x0; x <= x1; ++x)
    dark += (inside - img.at<std::uint8_t>(240, x)) / (inside - outside);
  EXPECT_NEAR(x1 + 0.5 - dark, e.x(), kEdgeTolPx);
  // Without distortion modelling the edge would be several pixels away.
  const Eigen::Vector2d ideal = cam.ProjectIdeal(pose.apply(Eigen::Vector3d(0.05, 0.0, -0.05)));
  EXPECT_GT(std::abs(ideal.x() - e.x()), 3.0);
}

TEST(RendererTest, GroundPlaneThroughTheNearPlaneIsClippedToAHorizon) {
  // Camera 0.15 m above the ground, looking horizontally: the ground reaches behind the camera.
  const Wireframe box = Box({0.05, 0.05, 0.05});
  const Camera cam = TestCamera();
  const Pose pose = Pose::LookAt({0, -1, 0}, {0, 0, 0}, {0, 0, 1});
  SceneParams s = CleanScene(Directional({0, 0, 1}, 0.6, Light::Frame::kModel));
  s.ground = Eigen::Vector4d(0, 0, 1, 0.15);
  s.shadows = true;
  Renderer r(box, cam);
  const cv::Mat img = r.Render(pose, s);
  const double ground = 255 * 0.5 * 0.8, bg = 255 * 0.2;
  EXPECT_NEAR(img.at<std::uint8_t>(470, 20), ground, kGreyTol);  // near ground, bottom left
  EXPECT_NEAR(img.at<std::uint8_t>(10, 20), bg, kGreyTol);       // sky
  EXPECT_NEAR(img.at<std::uint8_t>(240, 320), 255 * 0.8 * 0.2, kGreyTol);  // box front: ambient
}

TEST(RendererTest, ClutterNoiseAndBlurChangeTheImageAsAsked) {
  const Wireframe box = Box({0.05, 0.05, 0.05});
  Renderer r(box, TestCamera());
  SceneParams s = CleanScene(Directional({0, 0, -1}, 0.6));
  const cv::Mat clean = r.Render(Frontal(0.5), s).clone();
  s.noise_sigma = 4;
  const cv::Mat noisy = r.Render(Frontal(0.5), s).clone();
  cv::Scalar mean, sd;
  cv::meanStdDev(cv::Mat(noisy, cv::Rect(0, 0, 200, 480)), mean, sd);
  EXPECT_NEAR(sd[0], 4.0, 0.4);  // background region: additive noise only
  EXPECT_NEAR(mean[0], 51, 0.5);
  s.noise_sigma = 0;
  s.clutter = true;
  const cv::Mat cluttered = r.Render(Frontal(0.5), s).clone();
  // The object is unchanged, the background is not uniform any more.
  EXPECT_EQ(cluttered.at<std::uint8_t>(240, 320), clean.at<std::uint8_t>(240, 320));
  cv::meanStdDev(cv::Mat(cluttered, cv::Rect(0, 0, 200, 480)), mean, sd);
  EXPECT_GT(sd[0], 10);
  s.clutter = false;
  s.blur_sigma_px = 2;
  const cv::Mat blurred = r.Render(Frontal(0.5), s);
  const int x = 264;  // next to the left edge (x = 264.4)
  EXPECT_GT(blurred.at<std::uint8_t>(240, x - 2), clean.at<std::uint8_t>(240, x - 2));
}

TEST(RendererTest, ArbitraryPosesInsideAndAroundTheModelAreSafe) {
  // Cameras inside the box, grazing it, behind it and far away, looking anywhere; with a
  // ground plane, point lights and distortion (near-plane and guard-band clipping paths).
  const Wireframe box = Box({0.05, 0.04, 0.03});
  Distortion d;
  d.k1 = -0.3;
  Renderer r(box, TestCamera(d));
  SceneParams s;
  s.ground = Eigen::Vector4d(0, 0, 1, 0.03);
  s.random_lights = 4;
  s.samples = 4;
  std::uint64_t state = 99;
  auto uniform = [&](double a, double b) {
    return a + (b - a) * static_cast<double>(SplitMix64(state) >> 11) * 0x1.0p-53;
  };
  for (int i = 0; i < 40; ++i) {
    const double dist = std::exp(uniform(std::log(1e-3), std::log(3.0)));
    const Eigen::Vector3d dir = Eigen::Vector3d(uniform(-1, 1), uniform(-1, 1), uniform(-1, 1));
    const Eigen::Vector3d look(uniform(-1, 1), uniform(-1, 1), uniform(-1, 1));
    const Pose pose = Pose::LookAt(dir.normalized() * dist, look * 0.1, {0, 0, 1});
    s.seed = i;
    const cv::Mat& img = r.Render(pose, s);
    ASSERT_EQ(img.size(), cv::Size(640, 480));
    (void)r.VisibleEdges(pose);
  }
}

/// Whether image point x lies inside the convex quad (either orientation).
bool InQuad(const Renderer::Quad& q, const Eigen::Vector2d& x) {
  int sign = 0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d a = q[static_cast<std::size_t>(i)],
                          b = q[static_cast<std::size_t>((i + 1) % 4)];
    const double c = (b - a).x() * (x - a).y() - (b - a).y() * (x - a).x();
    const int sc = c > 0 ? 1 : -1;
    if (sign == 0) sign = sc;
    if (sc != sign) return false;
  }
  return true;
}

TEST(RendererTest, OccludersCoverPartOfTheModelAndLeaveTheGroundTruth) {
  const Wireframe box = Box({0.05, 0.04, 0.03});
  const Camera cam = TestCamera();
  const Pose pose = Pose::LookAt({0.3, -0.25, 0.35}, {0, 0, 0}, {0, 0, 1});
  Renderer r(box, cam);
  SceneParams s = CleanScene(Directional({-0.3, -0.5, -1}, 0.7));
  const cv::Mat plain = r.Render(pose, s).clone();
  EXPECT_TRUE(r.occluders().empty());
  EXPECT_EQ(r.OccludedEdges(pose).size(), r.VisibleEdges(pose).size());
  s.occluders = 3;
  s.occluder_size = 0.5;
  int split_or_shortened = 0;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    s.seed = seed;
    const cv::Mat occluded = r.Render(pose, s).clone();
    ASSERT_EQ(r.occluders().size(), 3u);
    EXPECT_GT(cv::norm(occluded, plain, cv::NORM_L1), 0.0);
    EXPECT_EQ(cv::norm(occluded, r.Render(pose, s), cv::NORM_L1), 0.0);  // deterministic
    double visible = 0, left = 0;
    for (const VisiblePiece& p : r.VisibleEdges(pose))
      visible += (p.p1 - p.p0).norm();
    const std::span<const VisiblePiece> occ = r.OccludedEdges(pose);
    const std::vector<VisiblePiece> pieces(occ.begin(), occ.end());
    for (const VisiblePiece& p : pieces) {
      left += (p.p1 - p.p0).norm();
      // What is left lies outside every occluder, and s0/s1 still give its image end points.
      for (double t : {0.1, 0.5, 0.9})
        for (const Renderer::Quad& q : r.occluders())
          EXPECT_FALSE(InQuad(q, p.p0 + t * (p.p1 - p.p0))) << "seed " << seed;
      const WireEdge& e = box.edges[p.edge];
      const Eigen::Vector3d A = pose.apply(box.vertices[e.a]), B = pose.apply(box.vertices[e.b]);
      EXPECT_LT((cam.Project(A + p.s0 * (B - A)) - p.p0).norm(), 1e-3);
      EXPECT_LT((cam.Project(A + p.s1 * (B - A)) - p.p1).norm(), 1e-3);
    }
    EXPECT_LE(left, visible + 1e-9);
    split_or_shortened += left < visible - 1.0;
  }
  EXPECT_GE(split_or_shortened, 4);  // occluders centred near the outline do cover edges
  s.occluders = 17;
  EXPECT_THROW(r.Render(pose, s), std::invalid_argument);
}

TEST(RendererTest, SceneImageIsTheSceneBeforeOccludersBlurAndNoise) {
  const Wireframe cube = Box({0.05, 0.05, 0.05});
  const Camera cam = TestCamera();
  Renderer r(cube, cam);
  EXPECT_TRUE(r.SceneImage().empty());
  const double albedo = 0.8, ambient = 0.2, intensity = 0.6, bg = 0.2;
  SceneParams s = CleanScene(Directional({0, 0, -1}, intensity));
  const cv::Mat clean = r.Render(Frontal(0.5), s).clone();
  ASSERT_EQ(r.SceneImage().type(), CV_32FC1);
  cv::Mat scene;
  r.SceneImage().convertTo(scene, CV_8UC1);
  EXPECT_EQ(cv::norm(scene, clean, cv::NORM_INF), 0);  // no occluder, blur or noise: the image
  // The front face's edges step by the Lambert grey minus the background's.
  const double step = 255 * (albedo * (ambient + intensity) - bg);
  const std::vector<VisiblePiece> pieces(r.VisibleEdges(Frontal(0.5)).begin(),
                                         r.VisibleEdges(Frontal(0.5)).end());
  ASSERT_EQ(pieces.size(), 4u);
  for (const VisiblePiece& p : pieces)
    EXPECT_NEAR(StepContrast(scene, p.p0, p.p1), step, 2 * kGreyTol) << "edge " << p.edge;
  // Occluders, blur and noise change the image, not the scene.
  s.occluders = 2;
  s.occluder_size = 0.6;
  s.blur_sigma_px = 0.8;
  s.noise_sigma = 3;
  const cv::Mat occluded = r.Render(Frontal(0.5), s).clone();
  EXPECT_GT(cv::norm(occluded, clean, cv::NORM_L1), 640.0 * 480);
  cv::Mat scene2;
  r.SceneImage().convertTo(scene2, CV_8UC1);
  EXPECT_EQ(cv::norm(scene2, scene, cv::NORM_INF), 0);
  for (const VisiblePiece& p : r.OccludedEdges(Frontal(0.5))) {
    if ((p.p1 - p.p0).norm() < 7) continue;  // too short to measure
    EXPECT_NEAR(StepContrast(scene2, p.p0, p.p1), step, 2 * kGreyTol) << "edge " << p.edge;
  }
}

TEST(RendererTest, InvalidSceneAndCameraThrow) {
  const Wireframe box = Box({0.05, 0.05, 0.05});
  Renderer r(box, TestCamera());
  SceneParams s;
  s.samples = 3;
  EXPECT_THROW(r.Render(Frontal(0.5), s), std::invalid_argument);
  s = SceneParams{};
  s.ambient = 1.5;
  std::string why;
  EXPECT_FALSE(s.IsValid(&why));
  EXPECT_NE(why.find("ambient"), std::string::npos);
  EXPECT_THROW(Renderer(box, Camera(0, 480, 500, 500, 320, 240)), std::invalid_argument);
}

}  // namespace
}  // namespace tribors::tools
