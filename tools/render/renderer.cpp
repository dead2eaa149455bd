#include "tools/render/renderer.hpp"

#include <algorithm>
#include <array>
#include <cfloat>
#include <climits>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "tools/render/background.hpp"
#include "tools/render/random.hpp"

namespace tribors::tools {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kSubBits = 8;  // fixed-point sub-pixel precision of the rasterizer: 1/256 px
constexpr std::int64_t kSubOne = std::int64_t{1} << kSubBits;
constexpr double kGuardPx = 4096;  // guard band around a raster target (keeps int64 exact)
constexpr double kNearM = 1e-3;    // [m] near clipping plane of the camera
constexpr int kTileBits = 9;       // texture tile of 512 x 512 texels
constexpr int kTileSize = 1 << kTileBits;
constexpr int kMaxPolygon =
    16;  // vertices of a clipped triangle (3 + 1 near + 4 guard, with slack)

/// A vertex in raster coordinates: samples sit at integer (x, y); q is affine in (x, y) and the
/// larger q is nearer (1/z for perspective rasters, -depth for orthographic ones).
struct Vtx {
  double x, y, q;
};

struct Box {
  int x0 = INT_MAX, y0 = INT_MAX, x1 = INT_MIN, y1 = INT_MIN;
  [[nodiscard]] bool empty() const { return x1 < x0 || y1 < y0; }
  void Add(int ax0, int ay0, int ax1, int ay1) {
    x0 = std::min(x0, ax0);
    y0 = std::min(y0, ay0);
    x1 = std::max(x1, ax1);
    y1 = std::max(y1, ay1);
  }
  void Add(const Box& b) {
    if (!b.empty()) Add(b.x0, b.y0, b.x1, b.y1);
  }
};

/// q: width x height floats; id: one int32 per pixel, `id_stride` elements apart (so that the
/// per-sample face ids of several passes can be interleaved pixel by pixel).
struct RasterTarget {
  float* q = nullptr;
  std::int32_t* id = nullptr;
  int width = 0, height = 0;
  int id_stride = 1;
};

std::int64_t FloorDiv(std::int64_t a, std::int64_t b) {  // b > 0
  std::int64_t d = a / b;
  if (a % b != 0 && a < 0) --d;
  return d;
}
std::int64_t CeilDiv(std::int64_t a, std::int64_t b) {  // b > 0
  std::int64_t d = a / b;
  if (a % b != 0 && a > 0) ++d;
  return d;
}

/// Z-buffered scan conversion of one triangle: every sample (integer x, y) inside it (top-left
/// rule on shared edges, exact in fixed point) whose q is larger than the stored one gets q and
/// `face`. Rows are walked span by span (the span ends come from the edge functions directly),
/// so the inner loop is a depth test and two stores. `box` grows by the touched samples.
void RasterTriangle(const Vtx& va, const Vtx& vb, const Vtx& vc, std::int32_t face,
                    const RasterTarget& t, Box& box) {
  const Vtx* v[3] = {&va, &vb, &vc};
  std::int64_t X[3], Y[3];
  for (int i = 0; i < 3; ++i) {
    X[i] = std::llround(v[i]->x * static_cast<double>(kSubOne));
    Y[i] = std::llround(v[i]->y * static_cast<double>(kSubOne));
  }
  std::int64_t area = (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0]);
  if (area == 0) return;
  if (area < 0) {
    std::swap(X[1], X[2]);
    std::swap(Y[1], Y[2]);
    std::swap(v[1], v[2]);
  }
  const std::int64_t min_x = std::min({X[0], X[1], X[2]}), max_x = std::max({X[0], X[1], X[2]});
  const std::int64_t min_y = std::min({Y[0], Y[1], Y[2]}), max_y = std::max({Y[0], Y[1], Y[2]});
  const int xmin = static_cast<int>(std::max<std::int64_t>(0, CeilDiv(min_x, kSubOne)));
  const int xmax = static_cast<int>(std::min<std::int64_t>(t.width - 1, FloorDiv(max_x, kSubOne)));
  const int ymin = static_cast<int>(std::max<std::int64_t>(0, CeilDiv(min_y, kSubOne)));
  const int ymax = static_cast<int>(std::min<std::int64_t>(t.height - 1, FloorDiv(max_y, kSubOne)));
  if (xmin > xmax || ymin > ymax) return;

  // q plane from the (unrounded) vertices.
  const double d1x = v[1]->x - v[0]->x, d1y = v[1]->y - v[0]->y, d1q = v[1]->q - v[0]->q;
  const double d2x = v[2]->x - v[0]->x, d2y = v[2]->y - v[0]->y, d2q = v[2]->q - v[0]->q;
  const double det = d1x * d2y - d1y * d2x;
  if (det == 0) return;
  const double qa = (d1q * d2y - d2q * d1y) / det;
  const double qb = (d2q * d1x - d1q * d2x) / det;
  const double qc = v[0]->q - qa * v[0]->x - qb * v[0]->y;

  // Edge functions E(p) = (Q - P) x (p - P) >= 0 inside, with the tie broken by a bias of -1 on
  // edges that are not "top-left" (so a sample on a shared edge belongs to exactly one side).
  std::int64_t row[3], step_x[3], step_y[3];
  for (int k = 0; k < 3; ++k) {
    const int p = k, q = (k + 1) % 3;
    const std::int64_t dx = X[q] - X[p], dy = Y[q] - Y[p];
    const std::int64_t bias = (dy > 0 || (dy == 0 && dx < 0)) ? 0 : -1;
    row[k] = dx * (ymin * kSubOne - Y[p]) - dy * (xmin * kSubOne - X[p]) + bias;
    step_x[k] = -dy * kSubOne;
    step_y[k] = dx * kSubOne;
  }
  const std::int64_t n = xmax - xmin;
  for (int y = ymin; y <= ymax; ++y) {
    std::int64_t lo = 0, hi = n;
    for (int k = 0; k < 3; ++k) {
      if (step_x[k] > 0) {
        lo = std::max(lo, CeilDiv(-row[k], step_x[k]));
      } else if (step_x[k] < 0) {
        hi = std::min(hi, FloorDiv(row[k], -step_x[k]));
      } else if (row[k] < 0) {
        hi = -1;
      }
      row[k] += step_y[k];
    }
    if (lo > hi) continue;
    const int x0 = xmin + static_cast<int>(lo), x1 = xmin + static_cast<int>(hi);
    float* zr = t.q + static_cast<std::ptrdiff_t>(y) * t.width;
    std::int32_t* ir = t.id + static_cast<std::ptrdiff_t>(y) * t.width * t.id_stride;
    const double qrow = qb * y + qc;
    for (int x = x0; x <= x1; ++x) {
      const float qv = static_cast<float>(qrow + qa * x);
      if (qv > zr[x]) {
        zr[x] = qv;
        ir[x * t.id_stride] = face;
      }
    }
    box.Add(x0, y, x1, y);
  }
}

/// Sutherland-Hodgman against one half plane `s * (coord - bound) >= 0` in raster space (q is
/// affine in raster space, so linear interpolation is exact).
int ClipRaster(const Vtx* in, int n, Vtx* out, int axis, double bound, double s) {
  int m = 0;
  for (int i = 0; i < n; ++i) {
    const Vtx& a = in[i];
    const Vtx& b = in[(i + 1) % n];
    const double da = s * ((axis == 0 ? a.x : a.y) - bound);
    const double db = s * ((axis == 0 ? b.x : b.y) - bound);
    if (da >= 0) out[m++] = a;
    if ((da >= 0) != (db >= 0)) {
      const double u = da / (da - db);
      out[m++] = {a.x + u * (b.x - a.x), a.y + u * (b.y - a.y), a.q + u * (b.q - a.q)};
    }
  }
  return m;
}

/// Clips a raster-space polygon to the guard band of a w x h target when needed.
int ClipGuard(Vtx* poly, int n, Vtx* scratch, int w, int h) {
  bool inside = true;
  for (int i = 0; i < n && inside; ++i)
    inside = poly[i].x > -kGuardPx && poly[i].x < w + kGuardPx && poly[i].y > -kGuardPx &&
             poly[i].y < h + kGuardPx;
  if (inside) return n;
  n = ClipRaster(poly, n, scratch, 0, -kGuardPx, 1);
  n = ClipRaster(scratch, n, poly, 0, w + kGuardPx, -1);
  n = ClipRaster(poly, n, scratch, 1, -kGuardPx, 1);
  n = ClipRaster(scratch, n, poly, 1, h + kGuardPx, -1);
  return n;
}

// Anti-aliasing sample positions within a pixel, in 1/16 px (Direct3D standard patterns).
constexpr std::array<std::array<int, 2>, 1> kPattern1 = {{{0, 0}}};
constexpr std::array<std::array<int, 2>, 4> kPattern4 = {{{-2, -6}, {6, -2}, {-6, 2}, {2, 6}}};
constexpr std::array<std::array<int, 2>, 8> kPattern8 = {
    {{1, -3}, {-1, 3}, {5, 1}, {-3, -5}, {-5, 5}, {-7, -1}, {3, 7}, {7, -7}}};
constexpr std::array<std::array<int, 2>, 16> kPattern16 = {{{1, 1},
                                                            {-1, -3},
                                                            {-3, 2},
                                                            {4, -1},
                                                            {-5, -2},
                                                            {2, 5},
                                                            {5, 3},
                                                            {3, -5},
                                                            {-2, 6},
                                                            {0, -7},
                                                            {-4, -6},
                                                            {-6, 4},
                                                            {-8, 0},
                                                            {7, -4},
                                                            {6, 7},
                                                            {-7, -8}}};

std::span<const std::array<int, 2>> SamplePattern(int samples) {
  switch (samples) {
    case 4:
      return kPattern4;
    case 8:
      return kPattern8;
    case 16:
      return kPattern16;
    default:
      return kPattern1;
  }
}

/// Inverse of the standard normal CDF (P. J. Acklam's rational approximation, |rel err| < 1.2e-9).
double InverseNormal(double p) {
  static constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,
                                 -2.759285104469687e+02, 1.383577518672690e+02,
                                 -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02,
                                 -1.556989798598866e+02, 6.680131188771972e+01,
                                 -1.328068155288572e+01};
  static constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01,
                                 -2.400758277161838e+00, -2.549732539343734e+00,
                                 4.374664141464968e+00,  2.938163982698783e+00};
  static constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01,
                                 2.445134137142996e+00, 3.754408661907416e+00};
  constexpr double lo = 0.02425;
  if (p < lo) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - lo) return -InverseNormal(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

/// 65536 equiprobable standard normal values: a 16-bit random index gives a normal sample.
const std::vector<float>& NormalTable() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (int i = 0; i < 65536; ++i)
      t[i] = static_cast<float>(InverseNormal((i + 0.5) / 65536.0));
    return t;
  }();
  return table;
}

/// Periodic value noise (4 octaves) normalized to [0, 1], fixed seed: one tile per process.
const std::vector<float>& TextureTile() {
  static const std::vector<float> tile = [] {
    std::vector<float> t(kTileSize * kTileSize, 0.0f);
    Rng rng(0x7E97u);
    double amplitude = 1.0;
    for (int cells = 8; cells <= 64; cells *= 2, amplitude *= 0.6) {
      std::vector<double> lattice(static_cast<std::size_t>(cells) * cells);
      for (auto& l : lattice)
        l = rng.Uniform();
      const double cell = static_cast<double>(kTileSize) / cells;
      for (int y = 0; y < kTileSize; ++y) {
        const double fy = y / cell;
        const int j0 = static_cast<int>(fy);
        const double ty = fy - j0, sy = ty * ty * (3 - 2 * ty);
        const int j1 = (j0 + 1) % cells;
        for (int x = 0; x < kTileSize; ++x) {
          const double fx = x / cell;
          const int i0 = static_cast<int>(fx);
          const double tx = fx - i0, sx = tx * tx * (3 - 2 * tx);
          const int i1 = (i0 + 1) % cells;
          const double v0 = lattice[j0 * cells + i0] * (1 - sx) + lattice[j0 * cells + i1] * sx;
          const double v1 = lattice[j1 * cells + i0] * (1 - sx) + lattice[j1 * cells + i1] * sx;
          t[y * kTileSize + x] += static_cast<float>(amplitude * (v0 * (1 - sy) + v1 * sy));
        }
      }
    }
    const auto [mn, mx] = std::minmax_element(t.begin(), t.end());
    const float lo = *mn, scale = 1.0f / std::max(1e-6f, *mx - *mn);
    for (auto& v : t)
      v = (v - lo) * scale;
    return t;
  }();
  return tile;
}

/// Newell normal of a polygon (zero when degenerate).
Eigen::Vector3d Newell(const std::vector<Eigen::Vector3d>& verts,
                       const std::vector<std::uint32_t>& poly) {
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector3d& a = verts[poly[i]];
    const Eigen::Vector3d& b = verts[poly[(i + 1) % poly.size()]];
    n += Eigen::Vector3d((a.y() - b.y()) * (a.z() + b.z()), (a.z() - b.z()) * (a.x() + b.x()),
                         (a.x() - b.x()) * (a.y() + b.y()));
  }
  return n;
}

}  // namespace

const char* EdgeKindName(EdgeKind kind) {
  switch (kind) {
    case EdgeKind::kSilhouette:
      return "silhouette";
    case EdgeKind::kCrease:
      return "crease";
    case EdgeKind::kFlat:
      return "flat";
    case EdgeKind::kWire:
      return "wire";
  }
  return "wire";
}

bool SceneParams::IsValid(std::string* error) const {
  auto fail = [error](const std::string& what) {
    if (error) *error = what;
    return false;
  };
  auto unit = [](double v) { return std::isfinite(v) && v >= 0 && v <= 1; };
  if (lights.size() > static_cast<std::size_t>(kMaxLights))
    return fail("lights: at most " + std::to_string(kMaxLights) + " lights");
  for (std::size_t i = 0; i < lights.size(); ++i) {
    const Light& l = lights[i];
    const std::string name = "lights[" + std::to_string(i) + "]";
    if (!(std::isfinite(l.intensity) && l.intensity >= 0 && l.intensity <= 100))
      return fail(name + ".intensity: expected 0..100");
    if (l.kind == Light::Kind::kDirectional &&
        !(l.direction.allFinite() && l.direction.norm() > 1e-12))
      return fail(name + ".direction: expected a finite non-zero vector");
    if (l.kind == Light::Kind::kPoint && !l.position.allFinite())
      return fail(name + ".position: expected finite coordinates");
  }
  if (lights.empty() && (random_lights < 1 || random_lights > kMaxLights))
    return fail("random_lights: expected 1.." + std::to_string(kMaxLights));
  if (!unit(ambient)) return fail("ambient: expected 0..1");
  if (!unit(albedo)) return fail("albedo: expected 0..1");
  if (!unit(albedo_variation)) return fail("albedo_variation: expected 0..1");
  if (!unit(specular)) return fail("specular: expected 0..1");
  if (!(std::isfinite(shininess) && shininess >= 1 && shininess <= 10000))
    return fail("shininess: expected 1..10000");
  if (!unit(texture_amplitude)) return fail("texture_amplitude: expected 0..1");
  if (!(std::isfinite(texture_scale_m) && texture_scale_m >= 0))
    return fail("texture_scale_m: expected >= 0 metres (0 = automatic)");
  if (ground && !(ground->allFinite() && ground->head<3>().norm() > 1e-12))
    return fail("ground: expected a plane (nx, ny, nz, d) with a non-zero normal");
  if (!unit(ground_albedo)) return fail("ground_albedo: expected 0..1");
  if (samples != 1 && samples != 4 && samples != 8 && samples != 16)
    return fail("samples: expected 1, 4, 8 or 16");
  if (clutter_items < 0 || clutter_items > 1000) return fail("clutter_items: expected 0..1000");
  if (occluders < 0 || occluders > 16) return fail("occluders: expected 0..16");
  if (!(std::isfinite(occluder_size) && occluder_size > 0 && occluder_size <= 2))
    return fail("occluder_size: expected (0, 2] (relative to the model's image radius)");
  if (!unit(background)) return fail("background: expected 0..1");
  if (!unit(background_gradient)) return fail("background_gradient: expected 0..1");
  if (!(std::isfinite(blur_sigma_px) && blur_sigma_px >= 0 && blur_sigma_px <= 20))
    return fail("blur_sigma_px: expected 0..20 pixels");
  if (!(std::isfinite(noise_sigma) && noise_sigma >= 0 && noise_sigma <= 100))
    return fail("noise_sigma: expected 0..100 grey levels");
  if (!(std::isfinite(noise_gain) && noise_gain >= 0 && noise_gain <= 100))
    return fail("noise_gain: expected 0..100 grey levels");
  return true;
}

struct Renderer::Impl {
  // A light resolved into the camera frame for one image.
  struct CamLight {
    bool point = false;
    float dir[3]{};  // directional: unit vector towards the light
    float pos[3]{};  // point: [m] position
    float intensity = 0;
    float d0_sq = 1;  // point: squared distance of the model centre (fall-off normalization)
    int shadow_map = -1;
  };
  // Per-face shading constants for one image (camera frame).
  struct FaceShade {
    float n[3]{};  // unit normal facing the camera
    float albedo = 0;
    float diffuse[kMaxLights]{};           // directional lights: I max(0, n.L)
    float tex_u[4]{}, tex_v[4]{};          // texture coordinates [texels] = tex . (P, 1)
    float shadow_offset[kMaxLights][3]{};  // normal offset in shadow-map coordinates
    bool textured = false;
  };
  // Plane n.P = d of a screen triangle in the camera frame, n pointing away from the camera
  // (d > 0 for a plane in front of it).
  struct FacePlane {
    float n[3]{};
    float d = 0;
  };
  struct ShadowMap {
    int size = 0;
    bool perspective = false;
    float m[3][4]{};     // camera point -> (u, v, depth) (orthographic) or light frame (x, y, z)
    float f = 0, c = 0;  // perspective: u = f x / z + c
    float eps = 0;       // orthographic: [m] depth tolerance; perspective: relative (times 1/z)
    float offset_m = 0;  // [m] normal offset of the looked-up point
    std::vector<float> q;
    std::vector<std::int32_t> id;
  };

  Camera camera;
  // Ideal (undistorted) canvas the scene is rasterized into; equals the image without distortion.
  int cw = 0, ch = 0;
  double cfx = 1, cfy = 1, ccx = 0, ccy = 0;
  bool distorted = false;
  cv::Mat map1, map2;  // image pixel -> canvas pixel (cv::remap fixed-point maps)

  // Model (model frame).
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<std::uint32_t, 3>> tri_vertices;
  std::vector<std::int32_t> tri_face;
  std::vector<Eigen::Vector3d> face_normal;  // unit, zero when degenerate
  std::vector<Eigen::Vector3d> face_point;
  std::size_t num_faces = 0;  // model faces; index num_faces is the ground plane
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius = 1e-3;
  double diameter = 2e-3;
  Visibility visibility;
  std::vector<VisiblePiece> pieces;
  std::vector<std::array<std::uint32_t, 2>> edge_vertices;  // per model edge: a, b

  // Per-image scratch, sized once and reused.
  std::vector<Eigen::Vector3d> cam_vertices;
  std::vector<std::array<Vtx, 3>> screen_tris;
  std::vector<std::int32_t> screen_face;
  std::vector<FaceShade> shade;
  std::array<CamLight, kMaxLights> lights{};
  int num_lights = 0;
  std::array<ShadowMap, kMaxLights> shadow_maps{};
  std::vector<FacePlane> planes;  // per screen triangle
  std::vector<float> zbuf;
  std::vector<std::int32_t> sample_ids;  // per pixel, one face id per AA sample (interleaved)
  cv::Mat accum;          // CV_32FC2 canvas: (sum of sample radiance [grey], covered samples)
  cv::Mat accum_img;      // accum remapped into the image (distortion only)
  cv::Mat background;     // CV_8UC1 image
  cv::Mat occluder_mask;  // CV_8UC1 coverage of one occluder
  std::vector<Renderer::Quad> quads;          // occluders of the last image
  std::vector<VisiblePiece> occluded_pieces;  // OccludedEdges() output
  cv::Mat image_f, blurred_f;                 // CV_32FC1 image
  cv::Mat scene_f;                            // CV_32FC1 image before occluders (SceneImage)
  cv::Mat out;                                // CV_8UC1 result

  Impl(const Wireframe& model, const Camera& cam) : camera(cam), visibility(model) {
    std::string why;
    if (!camera.IsValid(&why)) throw std::invalid_argument("camera: " + why);
    PrepareModel(model);
    PrepareCanvas();
    pieces.resize(visibility.MaxPieces());
    for (const WireEdge& e : model.edges)
      edge_vertices.push_back({e.a, e.b});
    zbuf.assign(static_cast<std::size_t>(cw) * ch, 0.0f);
    accum = cv::Mat::zeros(ch, cw, CV_32FC2);
    background.create(camera.height(), camera.width(), CV_8UC1);
    image_f.create(camera.height(), camera.width(), CV_32FC1);
    out.create(camera.height(), camera.width(), CV_8UC1);
  }

  void PrepareModel(const Wireframe& model) {
    vertices = model.vertices;
    std::size_t nf = model.faces.size();
    for (const auto& t : model.triangles)
      nf = std::max<std::size_t>(nf, t.face + 1);
    num_faces = nf;
    face_normal.assign(nf, Eigen::Vector3d::Zero());
    face_point.assign(nf, Eigen::Vector3d::Zero());
    std::vector<Eigen::Vector3d> tri_sum(nf, Eigen::Vector3d::Zero());
    for (const auto& t : model.triangles) {
      if (t.v[0] >= vertices.size() || t.v[1] >= vertices.size() || t.v[2] >= vertices.size())
        continue;
      tri_vertices.push_back(t.v);
      tri_face.push_back(static_cast<std::int32_t>(t.face));
      const Eigen::Vector3d& a = vertices[t.v[0]];
      tri_sum[t.face] += (vertices[t.v[1]] - a).cross(vertices[t.v[2]] - a);
      if (face_point[t.face].isZero()) face_point[t.face] = a;
    }
    for (std::size_t f = 0; f < nf; ++f) {
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      if (f < model.faces.size()) {
        const auto& poly = model.faces[f].vertices;
        const bool ok =
            std::all_of(poly.begin(), poly.end(), [&](auto i) { return i < vertices.size(); });
        if (ok && !poly.empty()) {
          // Polygon faces: Newell; triangle-set faces: the sum of their triangles (FaceNormal).
          if (model.faces[f].triangles.empty() && poly.size() >= 3) n = Newell(vertices, poly);
          Eigen::Vector3d c = Eigen::Vector3d::Zero();
          for (auto i : poly)
            c += vertices[i];
          face_point[f] = c / static_cast<double>(poly.size());
        }
      }
      // The triangles actually rendered decide when the polygon gives nothing usable.
      if (n.norm() < 1e-300 || (f < model.faces.size() && !model.faces[f].triangles.empty()))
        n = tri_sum[f];
      face_normal[f] = n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::Zero();
    }
    if (!vertices.empty()) {
      Eigen::Vector3d lo = vertices[0], hi = vertices[0];
      for (const auto& v : vertices) {
        lo = lo.cwiseMin(v);
        hi = hi.cwiseMax(v);
      }
      centre = 0.5 * (lo + hi);
      radius = 0;
      for (const auto& v : vertices)
        radius = std::max(radius, (v - centre).norm());
      radius = std::max(radius, 1e-6);
      diameter = (hi - lo).norm();
    }
    cam_vertices.resize(vertices.size());
    screen_tris.reserve(tri_vertices.size() * 4 + 16);
    screen_face.reserve(tri_vertices.size() * 4 + 16);
    shade.resize(num_faces + 1);
    planes.reserve(tri_vertices.size() * 4 + 16);
  }

  void PrepareCanvas() {
    const int w = camera.width(), h = camera.height();
    cfx = camera.fx();
    cfy = camera.fy();
    distorted = !camera.distortion().is_zero();
    if (!distorted) {
      cw = w;
      ch = h;
      ccx = camera.cx();
      ccy = camera.cy();
      return;
    }
    // The canvas covers the undistorted positions of the whole image (border sampled densely).
    double x0 = 0, y0 = 0, x1 = w - 1, y1 = h - 1;
    auto include = [&](double u, double v) {
      const Eigen::Vector2d p = camera.UndistortPixel({u, v});
      if (!p.allFinite()) return;
      x0 = std::min(x0, p.x());
      y0 = std::min(y0, p.y());
      x1 = std::max(x1, p.x());
      y1 = std::max(y1, p.y());
    };
    for (int u = 0; u < w; ++u) {
      include(u, 0);
      include(u, h - 1);
    }
    for (int v = 0; v < h; ++v) {
      include(0, v);
      include(w - 1, v);
    }
    x0 = std::max(x0, -1.0 * w);
    y0 = std::max(y0, -1.0 * h);
    x1 = std::min(x1, 2.0 * w);
    y1 = std::min(y1, 2.0 * h);
    const int ox = static_cast<int>(std::floor(x0)) - 2, oy = static_cast<int>(std::floor(y0)) - 2;
    cw = static_cast<int>(std::ceil(x1)) - ox + 3;
    ch = static_cast<int>(std::ceil(y1)) - oy + 3;
    ccx = camera.cx() - ox;
    ccy = camera.cy() - oy;
    cv::Mat mx(h, w, CV_32FC1), my(h, w, CV_32FC1);
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        const Eigen::Vector2d p =
            camera.UndistortPixel({static_cast<double>(u), static_cast<double>(v)});
        mx.at<float>(v, u) = p.allFinite() ? static_cast<float>(p.x() - ox) : -1e6f;
        my.at<float>(v, u) = p.allFinite() ? static_cast<float>(p.y() - oy) : -1e6f;
      }
    }
    cv::convertMaps(mx, my, map1, map2, CV_16SC2);
  }

  // ---- per image ----------------------------------------------------------------------------

  void ResolveLights(const Pose& pose, const SceneParams& scene, const Eigen::Vector3d& c_cam) {
    Rng rng(MixSeed(scene.seed, 1));
    num_lights = 0;
    auto add = [&](bool point, const Eigen::Vector3d& v, double intensity, bool shadows) {
      CamLight& l = lights[num_lights++];
      l = CamLight{};
      l.point = point;
      const Eigen::Vector3d d = point ? v : v.normalized();
      for (int i = 0; i < 3; ++i)
        (point ? l.pos : l.dir)[i] = static_cast<float>(d[i]);
      l.intensity = static_cast<float>(intensity);
      l.d0_sq = point ? static_cast<float>(std::max((v - c_cam).squaredNorm(), 1e-12)) : 1.0f;
      l.shadow_map = shadows && scene.shadows ? 0 : -1;  // assigned in BuildShadowMaps
    };
    if (!scene.lights.empty()) {
      for (const Light& L : scene.lights) {
        const bool model = L.frame == Light::Frame::kModel;
        if (L.kind == Light::Kind::kPoint) {
          add(true, model ? pose.apply(L.position) : L.position, L.intensity, L.cast_shadows);
        } else {
          add(false, model ? Eigen::Vector3d(pose.R * L.direction) : L.direction, L.intensity,
              L.cast_shadows);
        }
      }
      return;
    }
    // Random lights on the camera's side, from above: directions within 55 degrees of `axis`.
    const Eigen::Vector3d axis = Eigen::Vector3d(0, -0.6, -1).normalized();
    const Eigen::Vector3d e1 = Eigen::Vector3d::UnitX(), e2 = axis.cross(e1).normalized();
    const double total = rng.Uniform(0.6, 0.9);
    std::array<double, kMaxLights> w{};
    double sum = 0;
    for (int k = 0; k < scene.random_lights; ++k)
      sum += (w[k] = rng.Uniform(0.5, 1.0));
    for (int k = 0; k < scene.random_lights; ++k) {
      const double cos_t = 1 - rng.Uniform() * (1 - std::cos(55.0 * kPi / 180));
      const double sin_t = std::sqrt(std::max(0.0, 1 - cos_t * cos_t));
      const double phi = rng.Uniform(0.0, 2 * kPi);
      const Eigen::Vector3d dir = cos_t * axis + sin_t * (std::cos(phi) * e1 + std::sin(phi) * e2);
      const bool point = k > 0 && rng.Bernoulli(0.5);
      const double dist = rng.Uniform(3.0, 6.0) * radius;
      const double intensity = total * w[k] / sum;
      if (point) {
        add(true, c_cam + dir * dist, intensity, true);
      } else {
        add(false, dir, intensity, true);
      }
    }
  }

  void PrepareFaces(const Pose& pose, const SceneParams& scene) {
    Rng rng(MixSeed(scene.seed, 2));
    const double tex_scale = scene.texture_scale_m > 0 ? scene.texture_scale_m : diameter / 40;
    const double texel_m = std::max(tex_scale, 1e-9) / 8;  // finest octave: 8 texels per feature
    for (std::size_t f = 0; f <= num_faces; ++f) {
      FaceShade& s = shade[f];
      s = FaceShade{};
      const bool ground = f == num_faces;
      Eigen::Vector3d n_model, p_model;
      double albedo;
      if (ground) {
        if (!scene.ground) continue;
        n_model = scene.ground->head<3>().normalized();
        p_model =
            centre -
            (n_model.dot(centre) + scene.ground->w() / scene.ground->head<3>().norm()) * n_model;
        albedo = scene.ground_albedo;
      } else {
        albedo = std::clamp(scene.albedo * (1 + scene.albedo_variation * rng.Uniform(-1.0, 1.0)),
                            0.0, 1.0);
        n_model = face_normal[f];
        p_model = face_point[f];
      }
      const double rot = rng.Uniform(0.0, 2 * kPi);
      const double off_u = rng.Uniform(0.0, kTileSize), off_v = rng.Uniform(0.0, kTileSize);
      Eigen::Vector3d n = pose.R * n_model;
      const Eigen::Vector3d p = pose.apply(p_model);
      if (n.dot(p) > 0) n = -n;  // two-sided: the normal faces the camera
      for (int i = 0; i < 3; ++i)
        s.n[i] = static_cast<float>(n[i]);
      s.albedo = static_cast<float>(albedo);
      for (int k = 0; k < num_lights; ++k) {
        const CamLight& l = lights[k];
        if (!l.point) {
          const double ndl = n.x() * l.dir[0] + n.y() * l.dir[1] + n.z() * l.dir[2];
          s.diffuse[k] = static_cast<float>(l.intensity * std::max(0.0, ndl));
        }
        if (l.shadow_map >= 0) {
          const ShadowMap& sm = shadow_maps[l.shadow_map];
          for (int r = 0; r < 3; ++r)
            s.shadow_offset[k][r] = static_cast<float>(
                sm.offset_m * (sm.m[r][0] * n.x() + sm.m[r][1] * n.y() + sm.m[r][2] * n.z()));
        }
      }
      if (scene.texture && !ground && n_model.norm() > 0) {
        // Texture axes in the face plane (model frame), rotated randomly, then into the camera.
        const Eigen::Vector3d a = n_model.unitOrthogonal(), b = n_model.cross(a);
        const Eigen::Vector3d tu = std::cos(rot) * a + std::sin(rot) * b;
        const Eigen::Vector3d tv = -std::sin(rot) * a + std::cos(rot) * b;
        // uv = t . x_model / texel = t . R^T (P - t_pose) / texel
        const Eigen::Vector3d cu = pose.R * tu / texel_m, cv_ = pose.R * tv / texel_m;
        for (int i = 0; i < 3; ++i) {
          s.tex_u[i] = static_cast<float>(cu[i]);
          s.tex_v[i] = static_cast<float>(cv_[i]);
        }
        // Offsets reduced modulo the tile keep float texture coordinates small.
        s.tex_u[3] = static_cast<float>(std::fmod(-cu.dot(pose.t) + off_u, kTileSize));
        s.tex_v[3] = static_cast<float>(std::fmod(-cv_.dot(pose.t) + off_v, kTileSize));
        s.textured = true;
      }
    }
  }

  void BuildShadowMaps(const Eigen::Vector3d& c_cam) {
    int next = 0;
    if (tri_vertices.empty()) {
      for (int k = 0; k < num_lights; ++k)
        lights[k].shadow_map = -1;
      return;
    }
    // Resolution: about twice the model's projected diameter in the image.
    const double dist = std::max(c_cam.norm(), radius);
    const double diam_px = 2 * radius * std::max(cfx, cfy) / dist;
    const int size = std::clamp(static_cast<int>(std::ceil(2 * diam_px)), 128, 2048);
    for (int k = 0; k < num_lights; ++k) {
      CamLight& l = lights[k];
      if (l.shadow_map < 0) continue;
      ShadowMap& sm = shadow_maps[next];
      sm.size = size;
      const double half = 0.5 * (size - 1);
      Eigen::Vector3d zl, origin;
      if (l.point) {
        origin = Eigen::Vector3d(l.pos[0], l.pos[1], l.pos[2]);
        const double d = (c_cam - origin).norm();
        if (d <= 1.05 * radius) {  // light inside the model's sphere: no shadows from it
          l.shadow_map = -1;
          continue;
        }
        zl = (c_cam - origin) / d;
        const double theta = std::asin(std::min(1.0, 1.05 * radius / d));
        sm.perspective = true;
        sm.f = static_cast<float>(half / std::tan(theta));
        sm.c = static_cast<float>(half);
        sm.eps = static_cast<float>(0.5 / sm.f);
        sm.offset_m = static_cast<float>(1.5 * d / sm.f);
      } else {
        zl = -Eigen::Vector3d(l.dir[0], l.dir[1], l.dir[2]);  // direction of light travel
        origin = c_cam;
        sm.perspective = false;
        const double s = half / (1.05 * radius);
        sm.f = static_cast<float>(s);
        sm.c = static_cast<float>(half);
        sm.eps = static_cast<float>(0.5 / s);
        sm.offset_m = static_cast<float>(1.5 / s);
      }
      const Eigen::Vector3d xl = zl.unitOrthogonal(), yl = zl.cross(xl);
      const Eigen::Vector3d* axes[3] = {&xl, &yl, &zl};
      for (int r = 0; r < 3; ++r) {
        const double scale = (!sm.perspective && r < 2) ? sm.f : 1.0;
        const double shift = (!sm.perspective && r < 2) ? sm.c : 0.0;
        for (int i = 0; i < 3; ++i)
          sm.m[r][i] = static_cast<float>(scale * (*axes[r])[i]);
        sm.m[r][3] = static_cast<float>(shift - scale * axes[r]->dot(origin));
      }
      const std::size_t n = static_cast<std::size_t>(size) * size;
      if (sm.q.size() < n) {
        sm.q.resize(n);
        sm.id.resize(n);
      }
      const float empty = sm.perspective ? 0.0f : -FLT_MAX;
      std::fill_n(sm.q.begin(), n, empty);
      std::fill_n(sm.id.begin(), n, -1);
      RasterTarget target{sm.q.data(), sm.id.data(), size, size};
      Box box;
      for (std::size_t t = 0; t < tri_vertices.size(); ++t) {
        Vtx v[3];
        for (int i = 0; i < 3; ++i) {
          const Eigen::Vector3d& p = cam_vertices[tri_vertices[t][i]];
          const double x = xl.dot(p - origin), y = yl.dot(p - origin), z = zl.dot(p - origin);
          if (sm.perspective) {
            v[i] = {sm.f * x / z + sm.c, sm.f * y / z + sm.c, 1.0 / z};
          } else {
            v[i] = {sm.f * x + sm.c, sm.f * y + sm.c, -z};
          }
        }
        RasterTriangle(v[0], v[1], v[2], tri_face[t], target, box);
      }
      l.shadow_map = next++;
    }
  }

  /// Fraction [0, 1] of light reaching camera-frame point p of `face` (2x2 PCF).
  float ShadowLit(const ShadowMap& sm, const float* off, float px, float py, float pz,
                  std::int32_t face) const {
    const float x = sm.m[0][0] * px + sm.m[0][1] * py + sm.m[0][2] * pz + sm.m[0][3] + off[0];
    const float y = sm.m[1][0] * px + sm.m[1][1] * py + sm.m[1][2] * pz + sm.m[1][3] + off[1];
    const float z = sm.m[2][0] * px + sm.m[2][1] * py + sm.m[2][2] * pz + sm.m[2][3] + off[2];
    float u, v, qs, eps;
    if (sm.perspective) {
      if (z <= 0) return 1.0f;
      const float iz = 1.0f / z;
      u = sm.f * x * iz + sm.c;
      v = sm.f * y * iz + sm.c;
      qs = iz;
      eps = iz * sm.eps;
    } else {
      u = x;
      v = y;
      qs = -z;
      eps = sm.eps;
    }
    const float fu0 = std::floor(u), fv0 = std::floor(v);
    if (!(fu0 >= -1 && fv0 >= -1 && fu0 < sm.size && fv0 < sm.size)) return 1.0f;
    const int i0 = static_cast<int>(fu0), j0 = static_cast<int>(fv0);
    const float fu = u - fu0, fv = v - fv0;
    const float limit = qs + eps;
    auto lit = [&](int i, int j) -> float {
      if (i < 0 || j < 0 || i >= sm.size || j >= sm.size) return 1.0f;
      const std::size_t k = static_cast<std::size_t>(j) * sm.size + i;
      return (sm.id[k] == face || sm.q[k] <= limit) ? 1.0f : 0.0f;
    };
    const float top = lit(i0, j0) * (1 - fu) + lit(i0 + 1, j0) * fu;
    const float bottom = lit(i0, j0 + 1) * (1 - fu) + lit(i0 + 1, j0 + 1) * fu;
    return top * (1 - fv) + bottom * fv;
  }

  /// Grey value [0, 255] of camera-frame point p on `face`.
  float Shade(std::int32_t face, float px, float py, float pz, float ambient, float ks, float shin,
              float tex_amp, const float* tile) const {
    const FaceShade& s = shade[face];
    float rho = s.albedo;
    if (s.textured) {
      const float u = s.tex_u[0] * px + s.tex_u[1] * py + s.tex_u[2] * pz + s.tex_u[3];
      const float v = s.tex_v[0] * px + s.tex_v[1] * py + s.tex_v[2] * pz + s.tex_v[3];
      const float fu = std::floor(u), fv = std::floor(v);
      const int i0 = static_cast<int>(fu) & (kTileSize - 1);
      const int j0 = static_cast<int>(fv) & (kTileSize - 1);
      const int i1 = (i0 + 1) & (kTileSize - 1), j1 = (j0 + 1) & (kTileSize - 1);
      const float a = u - fu, b = v - fv;
      const float* r0 = tile + j0 * kTileSize;
      const float* r1 = tile + j1 * kTileSize;
      const float t =
          (r0[i0] * (1 - a) + r0[i1] * a) * (1 - b) + (r1[i0] * (1 - a) + r1[i1] * a) * b;
      rho *= 1 + tex_amp * (2 * t - 1);
    }
    float radiance = ambient * rho;
    const float inv_len = 1.0f / std::sqrt(px * px + py * py + pz * pz);
    const float vx = -px * inv_len, vy = -py * inv_len, vz = -pz * inv_len;
    for (int k = 0; k < num_lights; ++k) {
      const CamLight& l = lights[k];
      float lx, ly, lz;
      float li;   // light intensity arriving at p
      float irr;  // irradiance li * max(0, n.L)
      if (l.point) {
        lx = l.pos[0] - px;
        ly = l.pos[1] - py;
        lz = l.pos[2] - pz;
        const float d2 = lx * lx + ly * ly + lz * lz;
        const float inv = 1.0f / std::sqrt(d2);
        lx *= inv;
        ly *= inv;
        lz *= inv;
        const float ndl = s.n[0] * lx + s.n[1] * ly + s.n[2] * lz;
        if (ndl <= 0) continue;
        li = l.intensity * l.d0_sq / d2;
        irr = li * ndl;
      } else {
        if (s.diffuse[k] <= 0) continue;
        lx = l.dir[0];
        ly = l.dir[1];
        lz = l.dir[2];
        li = l.intensity;
        irr = s.diffuse[k];
      }
      float lit = 1.0f;
      if (l.shadow_map >= 0) {
        lit = ShadowLit(shadow_maps[l.shadow_map], s.shadow_offset[k], px, py, pz, face);
        if (lit <= 0) continue;
      }
      float spec = 0;
      if (ks > 0) {
        const float hx = lx + vx, hy = ly + vy, hz = lz + vz;
        const float hn = (s.n[0] * hx + s.n[1] * hy + s.n[2] * hz) /
                         std::sqrt(std::max(1e-12f, hx * hx + hy * hy + hz * hz));
        // Schlick's approximation of hn^shininess.
        if (hn > 0) spec = ks * li * hn / (shin - shin * hn + hn);
      }
      radiance += lit * (rho * irr + spec);
    }
    return std::min(255.0f, 255.0f * radiance);
  }

  void BuildScreenTriangles(const SceneParams& scene, const Pose& pose) {
    screen_tris.clear();
    screen_face.clear();
    planes.clear();
    auto emit = [&](const Eigen::Vector3d* p, std::int32_t face) {
      Eigen::Vector3d normal = (p[1] - p[0]).cross(p[2] - p[0]);
      if (!(normal.norm() > 0)) return;
      normal.normalize();
      double d = normal.dot(p[0]);
      if (d < 0) {
        normal = -normal;
        d = -d;
      }
      if (!(d > 0)) return;  // seen exactly edge-on
      const FacePlane plane{{static_cast<float>(normal.x()), static_cast<float>(normal.y()),
                             static_cast<float>(normal.z())},
                            static_cast<float>(d)};
      // Near-plane clip in the camera frame.
      Eigen::Vector3d clipped[4];
      int n = 0;
      for (int i = 0; i < 3; ++i) {
        const Eigen::Vector3d& a = p[i];
        const Eigen::Vector3d& b = p[(i + 1) % 3];
        const bool ia = a.z() >= kNearM, ib = b.z() >= kNearM;
        if (ia) clipped[n++] = a;
        if (ia != ib) clipped[n++] = a + (kNearM - a.z()) / (b.z() - a.z()) * (b - a);
      }
      if (n < 3) return;
      Vtx poly[kMaxPolygon], scratch[kMaxPolygon];
      for (int i = 0; i < n; ++i) {
        const double iz = 1.0 / clipped[i].z();
        poly[i] = {cfx * clipped[i].x() * iz + ccx, cfy * clipped[i].y() * iz + ccy, iz};
      }
      n = ClipGuard(poly, n, scratch, cw, ch);
      for (int i = 1; i + 1 < n; ++i) {
        screen_tris.push_back({poly[0], poly[i], poly[i + 1]});
        screen_face.push_back(face);
        planes.push_back(plane);
      }
    };
    for (std::size_t t = 0; t < tri_vertices.size(); ++t) {
      if (face_normal[tri_face[t]].isZero()) continue;
      const Eigen::Vector3d p[3] = {cam_vertices[tri_vertices[t][0]],
                                    cam_vertices[tri_vertices[t][1]],
                                    cam_vertices[tri_vertices[t][2]]};
      emit(p, tri_face[t]);
    }
    if (scene.ground) {
      const Eigen::Vector3d n = scene.ground->head<3>().normalized();
      const Eigen::Vector3d c =
          centre - (n.dot(centre) + scene.ground->w() / scene.ground->head<3>().norm()) * n;
      const Eigen::Vector3d a = n.unitOrthogonal() * (20 * radius), b = n.cross(a);
      const Eigen::Vector3d q[4] = {pose.apply(c - a - b), pose.apply(c + a - b),
                                    pose.apply(c + a + b), pose.apply(c - a + b)};
      const Eigen::Vector3d t0[3] = {q[0], q[1], q[2]}, t1[3] = {q[0], q[2], q[3]};
      emit(t0, static_cast<std::int32_t>(num_faces));
      emit(t1, static_cast<std::int32_t>(num_faces));
    }
  }

  /// Random grey quadrilaterals over image_f, each centred near the model's image outline
  /// (anti-aliased coverage from an 8-bit mask drawn with 4 bits of sub-pixel precision).
  void DrawOccluders(const Pose& camera_from_model, const SceneParams& scene) {
    quads.clear();
    if (scene.occluders <= 0) return;
    const Eigen::Vector3d c = camera_from_model.apply(centre);
    if (!(c.z() > 1e-3)) return;
    const Eigen::Vector2d cp = camera.Project(c);
    const double r = camera.fx() * radius / c.z();
    Rng rng(MixSeed(scene.seed, 5));
    if (occluder_mask.size() != image_f.size()) occluder_mask.create(image_f.size(), CV_8UC1);
    constexpr int kShift = 4;
    for (int k = 0; k < scene.occluders; ++k) {
      const double a = rng.Uniform(0.0, 2 * kPi);
      const Eigen::Vector2d q =
          cp + rng.Uniform(0.5, 1.0) * r * Eigen::Vector2d(std::cos(a), std::sin(a));
      const double size = scene.occluder_size * r * rng.Uniform(0.7, 1.3);
      const double rot = rng.Uniform(0.0, 2 * kPi);
      Renderer::Quad quad;
      std::array<cv::Point, 4> pts;
      for (int i = 0; i < 4; ++i) {
        const double t = rot + i * kPi / 2 + rng.Uniform(-0.3, 0.3);
        quad[static_cast<std::size_t>(i)] =
            q + size * rng.Uniform(0.7, 1.2) * Eigen::Vector2d(std::cos(t), std::sin(t));
        pts[static_cast<std::size_t>(i)] = {
            static_cast<int>(std::lround(quad[static_cast<std::size_t>(i)].x() * (1 << kShift))),
            static_cast<int>(std::lround(quad[static_cast<std::size_t>(i)].y() * (1 << kShift)))};
      }
      const float grey = static_cast<float>(255 * rng.Uniform(0.1, 0.9));
      occluder_mask.setTo(0);
      cv::fillConvexPoly(occluder_mask, pts.data(), 4, cv::Scalar(255), cv::LINE_AA, kShift);
      for (int y = 0; y < image_f.rows; ++y) {
        const std::uint8_t* m = occluder_mask.ptr<std::uint8_t>(y);
        float* d = image_f.ptr<float>(y);
        for (int x = 0; x < image_f.cols; ++x)
          if (m[x]) d[x] += (grey - d[x]) * (m[x] * (1.0f / 255.0f));
      }
      quads.push_back(quad);
    }
  }

  const cv::Mat& Render(const Pose& pose, const SceneParams& scene) {
    std::string why;
    if (!scene.IsValid(&why)) throw std::invalid_argument("scene: " + why);
    for (std::size_t i = 0; i < vertices.size(); ++i)
      cam_vertices[i] = pose.apply(vertices[i]);
    const Eigen::Vector3d c_cam = pose.apply(centre);
    ResolveLights(pose, scene, c_cam);
    BuildShadowMaps(c_cam);
    PrepareFaces(pose, scene);
    BuildScreenTriangles(scene, pose);

    // Rasterize once per anti-aliasing sample position; each pass leaves the screen triangle seen
    // by its sample in layer k of the interleaved per-sample id buffer (depth-tested in its own
    // pass).
    const auto pattern = SamplePattern(scene.samples);
    const int ns = static_cast<int>(pattern.size());
    const std::size_t layers = static_cast<std::size_t>(cw) * ch * ns;
    if (sample_ids.size() != layers) sample_ids.assign(layers, -1);
    Box all;
    for (int k = 0; k < ns; ++k) {
      const double ox = pattern[k][0] / 16.0, oy = pattern[k][1] / 16.0;
      RasterTarget target{zbuf.data(), sample_ids.data() + k, cw, ch, ns};
      Box box;
      for (std::size_t t = 0; t < screen_tris.size(); ++t) {
        const auto& tri = screen_tris[t];
        const Vtx a{tri[0].x - ox, tri[0].y - oy, tri[0].q},
            b{tri[1].x - ox, tri[1].y - oy, tri[1].q}, c{tri[2].x - ox, tri[2].y - oy, tri[2].q};
        RasterTriangle(a, b, c, static_cast<std::int32_t>(t), target, box);
      }
      if (box.empty()) continue;
      all.Add(box);
      for (int y = box.y0; y <= box.y1; ++y)
        std::fill_n(zbuf.data() + static_cast<std::ptrdiff_t>(y) * cw + box.x0, box.x1 - box.x0 + 1,
                    0.0f);
    }

    // Resolve: per pixel, each distinct triangle among its samples is shaded once (at the first
    // of its samples, on the triangle's plane) and weighted by its sample count.
    const float ambient = static_cast<float>(scene.ambient),
                ks = static_cast<float>(scene.specular);
    const float shin = static_cast<float>(scene.shininess);
    const float tex_amp = static_cast<float>(scene.texture_amplitude);
    const float* tile = scene.texture ? TextureTile().data() : nullptr;
    float sx[16], sy[16];
    for (int k = 0; k < ns; ++k) {
      sx[k] = static_cast<float>(pattern[k][0] / 16.0);
      sy[k] = static_cast<float>(pattern[k][1] / 16.0);
    }
    const float ifx = static_cast<float>(1.0 / cfx), ify = static_cast<float>(1.0 / cfy);
    const float ncx = static_cast<float>(ccx), ncy = static_cast<float>(ccy);
    auto shade_sample = [&](std::int32_t tri, int x, int y, int k) {
      // The ray through the sample, cut with its triangle's plane n.P = d.
      const float rx = (static_cast<float>(x) + sx[k] - ncx) * ifx;
      const float ry = (static_cast<float>(y) + sy[k] - ncy) * ify;
      const FacePlane& pl = planes[tri];
      const float den = std::max(1e-12f, pl.n[0] * rx + pl.n[1] * ry + pl.n[2]);
      const float z = pl.d / den;
      return Shade(screen_face[tri], rx * z, ry * z, z, ambient, ks, shin, tex_amp, tile);
    };
    for (int y = all.y0; y <= all.y1 && !all.empty(); ++y) {
      std::int32_t* ids = sample_ids.data() + (static_cast<std::size_t>(y) * cw + all.x0) * ns;
      auto* acc = accum.ptr<cv::Vec2f>(y);
      for (int x = all.x0; x <= all.x1; ++x, ids += ns) {
        const std::int32_t f0 = ids[0];
        bool same = true;
        for (int k = 1; k < ns; ++k)
          same &= ids[k] == f0;
        if (same) {
          if (f0 < 0) continue;
          acc[x][0] = ns * shade_sample(f0, x, y, 0);
          acc[x][1] = static_cast<float>(ns);
        } else {
          float sum = 0, count = 0;
          for (int k = 0; k < ns; ++k) {
            const std::int32_t f = ids[k];
            if (f < 0) continue;
            bool seen = false;
            for (int j = 0; j < k && !seen; ++j)
              seen = ids[j] == f;
            if (seen) continue;
            int n = 0;
            for (int j = k; j < ns; ++j)
              n += ids[j] == f;
            sum += n * shade_sample(f, x, y, k);
            count += static_cast<float>(n);
          }
          acc[x][0] = sum;
          acc[x][1] = count;
        }
        std::fill_n(ids, ns, -1);
      }
    }

    // Background, composite (through the distortion maps), blur, noise.
    {
      Rng rng(MixSeed(scene.seed, 3));
      BackgroundParams bp;
      bp.clutter = scene.clutter;
      bp.clutter_items = scene.clutter_items;
      bp.level = scene.background;
      bp.gradient = scene.background_gradient;
      DrawBackground(bp, rng, background);
    }
    const cv::Mat* acc_src = &accum;
    if (distorted) {
      cv::remap(accum, accum_img, map1, map2, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                cv::Scalar(0, 0));
      acc_src = &accum_img;
    }
    const float n_samples = static_cast<float>(ns), inv_n = 1.0f / n_samples;
    for (int y = 0; y < image_f.rows; ++y) {
      const auto* acc = acc_src->ptr<cv::Vec2f>(y);
      const auto* bg = background.ptr<std::uint8_t>(y);
      auto* dst = image_f.ptr<float>(y);
      for (int x = 0; x < image_f.cols; ++x)
        dst[x] = (acc[x][0] + (n_samples - acc[x][1]) * static_cast<float>(bg[x])) * inv_n;
    }
    if (!all.empty())
      accum(cv::Rect(all.x0, all.y0, all.x1 - all.x0 + 1, all.y1 - all.y0 + 1))
          .setTo(cv::Scalar(0, 0));
    image_f.copyTo(scene_f);
    DrawOccluders(pose, scene);
    const cv::Mat* src = &image_f;
    if (scene.blur_sigma_px > 0) {
      cv::GaussianBlur(image_f, blurred_f, cv::Size(0, 0), scene.blur_sigma_px, scene.blur_sigma_px,
                       cv::BORDER_REPLICATE);
      src = &blurred_f;
    }
    const bool noisy = scene.noise_sigma > 0 || scene.noise_gain > 0;
    std::array<float, 256> sd{};
    for (int i = 0; i < 256; ++i)
      sd[i] = static_cast<float>(
          std::sqrt(scene.noise_sigma * scene.noise_sigma + scene.noise_gain * i));
    const float* normal = NormalTable().data();
    // One 64-bit random word gives the noise of 4 pixels (16-bit indices into the table).
    Rng rng(MixSeed(scene.seed, 4));
    auto clamp255 = [](float v) { return std::min(std::max(v, 0.0f), 255.0f); };
    for (int y = 0; y < out.rows; ++y) {
      const float* s = src->ptr<float>(y);
      auto* d = out.ptr<std::uint8_t>(y);
      if (!noisy) {
        for (int x = 0; x < out.cols; ++x)
          d[x] = static_cast<std::uint8_t>(clamp255(s[x]) + 0.5f);
        continue;
      }
      for (int x = 0; x < out.cols; x += 4) {
        std::uint64_t bits = rng.Next();
        const int end = std::min(out.cols, x + 4);
        for (int i = x; i < end; ++i, bits >>= 16) {
          const float v = clamp255(s[i]);
          const float noisy_v = v + sd[static_cast<int>(v + 0.5f)] * normal[bits & 0xFFFF];
          d[i] = static_cast<std::uint8_t>(clamp255(noisy_v) + 0.5f);
        }
      }
    }
    return out;
  }
};

Renderer::Renderer(const Wireframe& model, const Camera& camera)
    : impl_(std::make_unique<Impl>(model, camera)) {}
Renderer::~Renderer() = default;

const cv::Mat& Renderer::Render(const Pose& camera_from_model, const SceneParams& scene) {
  return impl_->Render(camera_from_model, scene);
}

std::span<const VisiblePiece> Renderer::VisibleEdges(const Pose& camera_from_model,
                                                     double min_length_px) {
  auto& pieces = impl_->pieces;
  int n = impl_->visibility.Compute(camera_from_model, impl_->camera, pieces, min_length_px);
  if (n < 0) n = static_cast<int>(pieces.size());
  return {pieces.data(), static_cast<std::size_t>(n)};
}

const cv::Mat& Renderer::SceneImage() const {
  return impl_->scene_f;
}

std::span<const Renderer::Quad> Renderer::occluders() const {
  return impl_->quads;
}

namespace {

/// Parameter range [t0, t1] of the segment p + t (q - p), t in [0, 1], inside convex `quad`
/// (Cyrus-Beck); false when it misses.
bool InsideRange(const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Renderer::Quad& quad,
                 double* t0, double* t1) {
  double lo = 0, hi = 1;
  double area = 0;  // orientation of the quad
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d& a = quad[static_cast<std::size_t>(i)];
    const Eigen::Vector2d& b = quad[static_cast<std::size_t>((i + 1) % 4)];
    area += a.x() * b.y() - a.y() * b.x();
  }
  const double sign = area >= 0 ? 1 : -1;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d& a = quad[static_cast<std::size_t>(i)];
    const Eigen::Vector2d& b = quad[static_cast<std::size_t>((i + 1) % 4)];
    const Eigen::Vector2d e = b - a;
    auto side = [&](const Eigen::Vector2d& x) {
      return sign * (e.x() * (x.y() - a.y()) - e.y() * (x.x() - a.x()));
    };
    const double fp = side(p), fq = side(q);  // inside: >= 0
    if (fp < 0 && fq < 0) return false;
    if (fp >= 0 && fq >= 0) continue;
    const double t = fp / (fp - fq);
    if (fp < 0)
      lo = std::max(lo, t);
    else
      hi = std::min(hi, t);
  }
  if (hi <= lo) return false;
  *t0 = lo;
  *t1 = hi;
  return true;
}

}  // namespace

std::span<const VisiblePiece> Renderer::OccludedEdges(const Pose& camera_from_model,
                                                      double min_length_px) {
  const std::span<const VisiblePiece> visible = VisibleEdges(camera_from_model, min_length_px);
  auto& out = impl_->occluded_pieces;
  out.assign(visible.begin(), visible.end());
  const Camera& cam = impl_->camera;
  for (const Quad& quad : impl_->quads) {
    std::vector<VisiblePiece> next;
    for (const VisiblePiece& p : out) {
      double t0 = 0, t1 = 0;
      if (!InsideRange(p.p0, p.p1, quad, &t0, &t1)) {
        next.push_back(p);
        continue;
      }
      // Image parameter -> edge parameter: the projection is monotonic along the piece.
      const auto& e = impl_->edge_vertices[p.edge];
      const Eigen::Vector3d A = camera_from_model.apply(impl_->vertices[e[0]]);
      const Eigen::Vector3d B = camera_from_model.apply(impl_->vertices[e[1]]);
      const Eigen::Vector2d d = p.p1 - p.p0;
      const double dd = d.squaredNorm();
      auto edge_param = [&](double t) {
        double lo = p.s0, hi = p.s1;
        for (int it = 0; it < 60; ++it) {
          const double mid = 0.5 * (lo + hi);
          const double tm = (cam.Project(A + mid * (B - A)) - p.p0).dot(d) / dd;
          (tm < t ? lo : hi) = mid;
        }
        return 0.5 * (lo + hi);
      };
      auto piece = [&](double ta, double tb) {
        VisiblePiece q = p;
        q.s0 = ta <= 0 ? p.s0 : edge_param(ta);
        q.s1 = tb >= 1 ? p.s1 : edge_param(tb);
        q.p0 = p.p0 + ta * d;
        q.p1 = p.p0 + tb * d;
        if ((q.p1 - q.p0).norm() >= min_length_px) next.push_back(q);
      };
      if (t0 > 0) piece(0, t0);
      if (t1 < 1) piece(t1, 1);
    }
    out.swap(next);
  }
  return out;
}

const Camera& Renderer::camera() const {
  return impl_->camera;
}
Eigen::Vector3d Renderer::model_centre() const {
  return impl_->centre;
}
double Renderer::model_radius() const {
  return impl_->radius;
}

}  // namespace tribors::tools
