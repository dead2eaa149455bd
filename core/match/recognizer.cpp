#include "core/recognizer.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <numbers>
#include <vector>

#include "core/fixed_vector.hpp"
#include "core/lines/binning.hpp"
#include "core/match/pose_score.hpp"
#include "core/model/model_wireframe.hpp"
#include "core/pose/pose_uncertainty.hpp"
#include "core/triplet/triplet_search.hpp"
#include "core/wireframe/near_symmetry.hpp"
#include "core/wireframe/visibility.hpp"

namespace tribors {

const char* ToString(Status s) {
  switch (s) {
    case Status::kMatch:
      return "match";
    case Status::kReject:
      return "reject";
    case Status::kFault:
      return "fault";
  }
  return "?";
}

const char* ToString(RejectReason r) {
  switch (r) {
    case RejectReason::kNone:
      return "none";
    case RejectReason::kNoSegments:
      return "no_segments";
    case RejectReason::kNoHypothesis:
      return "no_hypothesis";
    case RejectReason::kNotVerified:
      return "not_verified";
    case RejectReason::kTimeout:
      return "timeout";
    case RejectReason::kImageSize:
      return "image_size";
    case RejectReason::kTooManySegments:
      return "too_many_segments";
    case RejectReason::kBadImage:
      return "bad_image";
    case RejectReason::kRepeatedPattern:
      return "repeated_pattern";
  }
  return "?";
}

bool RecognizerLimits::IsValid(std::string* error) const {
  auto fail = [error](const char* m) {
    if (error) *error = m;
    return false;
  };
  if (max_segments < 3 || max_segments > 65535) return fail("max_segments: expected 3..65535");
  if (search_segments < 3 || search_segments > 1024 || search_segments > max_segments)
    return fail("search_segments: expected 3..min(1024, max_segments)");
  if (max_hypotheses < 1 || max_hypotheses > 100000)
    return fail("max_hypotheses: expected 1..100000");
  if (stall_hypotheses < 0 || stall_hypotheses > 100000)
    return fail("stall_hypotheses: expected 0..100000 (0 = off)");
  if (batch_triplets < 1 || batch_triplets > 1000) return fail("batch_triplets: expected 1..1000");
  if (matches_per_triplet < 1 || matches_per_triplet > 64)
    return fail("matches_per_triplet: expected 1..64");
  if (!(time_budget_ms >= 0) || !std::isfinite(time_budget_ms))
    return fail("time_budget_ms: expected >= 0");
  return true;
}

bool SearchRegion::IsValid(int frame_width, int frame_height, std::string* error) const {
  if (whole_frame()) return true;
  if (x >= 0 && y >= 0 && width >= kMinSide && height >= kMinSide && x <= frame_width - width &&
      y <= frame_height - height)
    return true;
  if (error)
    *error = "region: [" + std::to_string(x) + ", " + std::to_string(y) + ", " +
             std::to_string(width) + ", " + std::to_string(height) + "] is not inside the " +
             std::to_string(frame_width) + "x" + std::to_string(frame_height) +
             " frame (expected [x, y, width, height] with x, y >= 0, width and height >= " +
             std::to_string(kMinSide) + ", x + width <= " + std::to_string(frame_width) +
             ", y + height <= " + std::to_string(frame_height) + "; [] = the whole frame)";
  return false;
}

namespace {

struct ClassData {
  std::uint32_t object = 0;
  std::uint32_t index = 0;        ///< global view class index in the model
  Pose centre;                    ///< camera_from_model of the class centre view
  std::uint32_t views_begin = 0;  ///< its start views: start_views[views_begin ..] (centre first)
  double prior = 0;
  double min_matched = 3, min_explained = 0.3, max_residual_px = 3;
};

struct Hypothesis {
  std::uint32_t cls = 0;      ///< index into classes
  std::uint32_t triplet = 0;  ///< global triplet index
  TripletMatch match;
};

/// The order in which a batch tries its hypotheses: cheapest first, ties by triplet index.
bool TriedBefore(const Hypothesis& a, const Hypothesis& b) {
  if (a.match.cost != b.match.cost) return a.match.cost < b.match.cost;
  return a.triplet < b.triplet;
}

TripletStats StatsOf(const model::TripletRecord& t) {
  TripletStats s;
  for (int p = 0; p < kNumTripletParams; ++p) {
    s.mu[p] = t.mu[p];
    s.sigma[p] = t.sigma[p];
  }
  for (int p = 0; p < 5; ++p)
    s.mu_abs[p] = t.mu_abs[p];
  s.mu_l1 = t.mu_abs[0];
  return s;
}

}  // namespace

int RecognitionBinning(const model::ModelView& model, int frame_width, int frame_height) {
  const model::CameraRecord& c = model.camera();
  for (int k = 1; k <= kMaxBinning; ++k)
    if (BinnedSide(frame_width, k) == static_cast<int>(c.width) &&
        BinnedSide(frame_height, k) == static_cast<int>(c.height))
      return k;
  return 0;
}

struct Recognizer::Impl {
  const model::ModelView& model;
  Camera frame_camera;  // the calibration: the frames Recognize() is given
  int binning;          // RecognitionBinning(); 0: the frame fits no binning of the model's
  Camera camera;        // the camera recognition runs with: frame_camera binned
  RecognizerLimits limits;
  RecognizerOptions options;
  Clock& clock;
  std::string error;
  std::string camera_warning;  ///< the calibration far from the camera the model was trained for
  bool ok = false;

  SegmentDetector detector;
  FixedVector<Segment> segments;
  std::vector<Line2> all_lines;      // every segment, as Line2
  std::vector<std::uint32_t> order;  // segment indices, longest first
  std::vector<Line2> search_lines;
  TripletSearch search;

  std::vector<Wireframe> wireframes;
  std::vector<Visibility> visibility;
  std::vector<Eigen::Vector3d> object_centre;
  // Per object, its near-symmetries (FindNearSymmetries): near_symmetries[near_begin[o] ..
  // near_begin[o + 1]).
  std::vector<NearSymmetry> near_symmetries;
  std::vector<std::uint32_t> near_begin;
  std::vector<ClassData> classes;                            // ordered by prior, largest first
  std::vector<std::array<Eigen::Vector2d, 3>> expected_mid;  // per triplet, at its class centre
  // Per class, the views a hypothesis may start from (InitialPose): num_start_views of them from
  // ClassData::views_begin, the centre first.
  std::vector<Pose> start_views;
  int num_start_views = 1;
  std::vector<VisiblePiece> pieces;
  int num_pieces = 0;
  int num_last_matches = 0;  // matches[0..n) of the accepted result
  EdgeMatcher matcher;
  std::vector<EdgeMatch> matches;
  std::vector<LineCorrespondence> correspondences;
  std::vector<LineCorrespondence> edge_fits;  // per visible piece: line fitted to gradient maxima
  std::vector<Eigen::Vector2d> step_points;   // the steps found along the current piece
  std::vector<double> contrast_samples;       // WeakestEdgeContrast(): steps along one piece
  std::vector<Hypothesis> batch;
  std::vector<Pose> starts;  // initial poses verified on this frame (DuplicateStart)
  int num_starts = 0;
  std::vector<TripletMatch> best;
  // Triplets of different view classes with the same statistics (symmetric objects: the cube's
  // corner views) share one search per frame: rep[t] is the triplet whose search t reuses.
  std::vector<std::uint32_t> rep;
  std::vector<std::uint64_t> searched_frame;  // per triplet: frame number of its cached search
  std::vector<std::uint8_t> cached_count;
  std::vector<TripletMatch> cached;  // per triplet: matches_per_triplet slots
  std::uint64_t frame_number = 0;
  /// The last frame had more segments than limits.max_segments: those found last (lowest in the
  /// frame) were not searched. A reject of such a frame says so rather than timeout or
  /// not_verified, which blamed the part.
  bool segments_overflowed = false;
  /// An accepted pose of this frame was a pattern repeated in it (AcceptedOnce()).
  bool repeated_seen = false;
  CostOptions cost;
  SearchRegion frame_region;         // options.region as given, in frame pixels
  std::vector<std::uint8_t> binned;  // the binned frame (camera's size) when binning > 1
  double fold_sin_max = 0;           // sin(round_angle_deg[0]): NearerOfCoincident's parallel test

  Impl(const model::ModelView& m, const Camera& cam, const RecognizerLimits& l,
       const RecognizerOptions& o, Clock& c)
      : model(m),
        frame_camera(cam),
        binning(RecognitionBinning(m, cam.width(), cam.height())),
        camera(binning > 1 ? cam.Binned(binning) : cam),
        limits(l),
        options(o),
        clock(c),
        detector(DetectorOptions(o.lines, camera, Allocatable(l))),
        segments(static_cast<std::size_t>(Allocatable(l).max_segments)),
        all_lines(static_cast<std::size_t>(Allocatable(l).max_segments)),
        order(static_cast<std::size_t>(Allocatable(l).max_segments)),
        search_lines(static_cast<std::size_t>(Allocatable(l).search_segments)),
        search(Allocatable(l).search_segments),
        matcher(MaxEdges(m), Allocatable(l).max_segments) {}

  /// The limits the members are sized from: `l` when it is valid, else the defaults, so that
  /// limits Build() refuses (search_segments -1 or 100000) are refused with a reason instead
  /// of ending in std::length_error or bad_alloc here.
  static RecognizerLimits Allocatable(const RecognizerLimits& l) {
    return l.IsValid(nullptr) ? l : RecognizerLimits{};
  }

  static SegmentDetectorOptions DetectorOptions(SegmentDetectorOptions o, const Camera& cam,
                                                const RecognizerLimits& l) {
    o.max_width = std::max(cam.width(), 1);
    o.max_height = std::max(cam.height(), 1);
    o.max_segments = l.max_segments;
    return o;
  }
  static int MaxEdges(const model::ModelView& m) {
    int e = 1;
    for (const auto& o : m.objects())
      e = std::max(e, static_cast<int>(o.edge_count));
    return e;
  }

  void Build() {
    if (!limits.IsValid(&error)) return;
    if (!options.region.IsValid(frame_camera.width(), frame_camera.height(), &error)) return;
    if (options.start_tilt_rings < 0 ||
        options.start_tilt_rings > RecognizerOptions::kMaxStartTiltRings) {
      error = "start_tilt_rings: " + std::to_string(options.start_tilt_rings) + " (expected 0.." +
              std::to_string(RecognizerOptions::kMaxStartTiltRings) + ")";
      return;
    }
    fold_sin_max = std::sin(options.round_angle_deg[0] * std::numbers::pi / 180.0);
    const model::CameraRecord& c = model.camera();
    if (binning == 0) {
      error = "camera: image size " + std::to_string(frame_camera.width()) + "x" +
              std::to_string(frame_camera.height()) + " differs from the model's " +
              std::to_string(c.width) + "x" + std::to_string(c.height) + " (nor is it 2 to " +
              std::to_string(kMaxBinning) + " times it, for binning)";
      return;
    }
    camera_warning = CameraMismatch(c, camera, binning);
    frame_region = options.region;
    if (binning > 1) {
      binned.resize(static_cast<std::size_t>(camera.width()) *
                    static_cast<std::size_t>(camera.height()));
      // The search region in binned pixels: the blocks that lie wholly inside it.
      SearchRegion& b = options.region;
      if (!b.whole_frame()) {
        const int x1 = (b.x + b.width) / binning, y1 = (b.y + b.height) / binning;
        b.x = (b.x + binning - 1) / binning;
        b.y = (b.y + binning - 1) / binning;
        b.width = x1 - b.x;
        b.height = y1 - b.y;
        if (!b.IsValid(camera.width(), camera.height(), nullptr)) {
          error = "region: [" + std::to_string(frame_region.x) + ", " +
                  std::to_string(frame_region.y) + ", " + std::to_string(frame_region.width) +
                  ", " + std::to_string(frame_region.height) + "] is " + std::to_string(b.width) +
                  "x" + std::to_string(b.height) + " px after binning by " +
                  std::to_string(binning) + " (expected at least " +
                  std::to_string(SearchRegion::kMinSide) + " x " +
                  std::to_string(SearchRegion::kMinSide) + ")";
          return;
        }
      }
    }
    std::size_t max_pieces = 1, max_edges = 1;
    for (std::size_t oi = 0; oi < model.objects().size(); ++oi) {
      wireframes.push_back(model::ToWireframe(model, oi));
      const Wireframe& w = wireframes.back();
      object_centre.push_back(0.5 * (w.BoundsMin() + w.BoundsMax()));
      max_edges = std::max(max_edges, w.edges.size());
    }
    near_begin.push_back(0);
    for (const Wireframe& w : wireframes) {
      if (options.near_symmetries)
        for (const NearSymmetry& s : FindNearSymmetries(w))
          near_symmetries.push_back(s);
      near_begin.push_back(static_cast<std::uint32_t>(near_symmetries.size()));
    }
    for (const Wireframe& w : wireframes) {
      visibility.emplace_back(w);
      max_pieces = std::max(max_pieces, visibility.back().MaxPieces());
    }
    pieces.resize(max_pieces);
    edge_fits.resize(max_pieces);
    // Steps are found only inside the frame, where a piece runs at most the diagonal (< width +
    // height) and is sampled every 2 px.
    step_points.resize(static_cast<std::size_t>(camera.width() + camera.height()));
    contrast_samples.resize(step_points.size());
    matches.resize(max_edges);
    correspondences.resize(max_edges);
    best.resize(static_cast<std::size_t>(limits.matches_per_triplet));

    // Scale range of Eq. 3 from the trained distance range (sizes vary as 1/distance).
    cost = options.cost;
    const double mid = 0.5 * (c.min_distance + c.max_distance);
    cost.min_scale = 0.85 * mid / c.max_distance;
    cost.max_scale = 1.15 * mid / c.min_distance;

    // Classes by prior; the expected triplet midpoints at each class centre.
    expected_mid.resize(model.triplets().size());
    for (std::size_t ci = 0; ci < model.view_classes().size(); ++ci) {
      const model::ViewClassRecord& vc = model.view_classes()[ci];
      ClassData d;
      d.object = vc.object;
      d.index = static_cast<std::uint32_t>(ci);
      d.centre = Pose::FromRvecT({vc.rvec[0], vc.rvec[1], vc.rvec[2]}, {vc.t[0], vc.t[1], vc.t[2]});
      d.prior = vc.prior;
      d.views_begin = static_cast<std::uint32_t>(start_views.size());
      AppendStartViews(d.centre, object_centre[vc.object], vc.spread_deg);
      d.min_matched = options.min_matched >= 0 ? options.min_matched : vc.accept_min_matched;
      d.min_explained =
          options.min_explained >= 0 ? options.min_explained : vc.accept_min_explained;
      // A limit given in the options is in the frame's pixels and applies as given; the
      // model's (from training renders) is at least min_residual_limit_px. It was floored at
      // 1.5 px either way, and counted in binned pixels (--max-residual 0.01 accepted 0.79 px).
      d.max_residual_px = options.max_residual_px >= 0
                              ? options.max_residual_px / std::max(1, binning)
                              : std::max(static_cast<double>(vc.accept_max_residual_px),
                                         options.min_residual_limit_px);
      classes.push_back(d);
      const Wireframe& w = wireframes[vc.object];
      for (std::uint32_t j = 0; j < vc.triplet_count; ++j) {
        const model::TripletRecord& t = model.triplets()[vc.triplet_begin + j];
        for (int k = 0; k < 3; ++k) {
          const WireEdge& e = w.edges[t.edge[k]];
          const Eigen::Vector3d mid3 = 0.5 * (w.vertices[e.a] + w.vertices[e.b]);
          const Eigen::Vector3d p = d.centre.apply(mid3);
          expected_mid[vc.triplet_begin + j][k] =
              p.z() > 1e-6 ? camera.ProjectIdeal(p) : Eigen::Vector2d(camera.cx(), camera.cy());
        }
      }
    }
    BuildTripletSharing();
    std::stable_sort(classes.begin(), classes.end(),
                     [](const ClassData& a, const ClassData& b) { return a.prior > b.prior; });
    std::size_t max_batch = 0;
    for (const auto& vc : model.view_classes())
      max_batch +=
          std::min<std::size_t>(vc.triplet_count, static_cast<std::size_t>(limits.batch_triplets));
    batch.resize(
        std::max<std::size_t>(1, max_batch * static_cast<std::size_t>(limits.matches_per_triplet)));
    starts.resize(static_cast<std::size_t>(std::max(1, limits.max_hypotheses)));
    ok = true;
  }

  /// The class's start views (InitialPose): its centre view, then options.start_tilt_rings
  /// rings of 8 views tilted about image axes through the object's centre, ring k by
  /// k / rings x `spread_deg` (odd rings turned by 22.5 deg against even ones).
  void AppendStartViews(const Pose& centre, const Eigen::Vector3d& object_centre_m,
                        double spread_deg) {
    start_views.push_back(centre);
    const int rings = std::max(0, options.start_tilt_rings);
    const Eigen::Vector3d P = centre.apply(object_centre_m);
    for (int ring = 1; ring <= rings; ++ring)
      for (int k = 0; k < 8; ++k) {
        const double dir = (45.0 * k + 22.5 * (ring % 2)) * std::numbers::pi / 180;
        const double tilt = spread_deg * ring / rings * std::numbers::pi / 180;
        const Eigen::Matrix3d Q =
            Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(dir), std::sin(dir), 0))
                .toRotationMatrix();
        Pose v;
        v.R = Q * centre.R;
        v.t = P - v.R * object_centre_m;
        start_views.push_back(v);
      }
    num_start_views = 1 + 8 * rings;
  }

  /// The matched segments of a hypothesis, undistorted: end points and midpoints.
  struct Observed {
    std::array<Eigen::Vector2d, 3> p0, p1, mid;
  };

  Observed ObservedLines(const Hypothesis& h) const {
    const std::array<std::uint16_t, 3> idx{h.match.a, h.match.b, h.match.c};
    Observed o;
    for (int k = 0; k < 3; ++k) {
      const Line2& l = search_lines[idx[k]];
      o.p0[k] = camera.UndistortPixel({l.x1, l.y1});
      o.p1[k] = camera.UndistortPixel({l.x2, l.y2});
      o.mid[k] = camera.UndistortPixel({0.5 * (l.x1 + l.x2), 0.5 * (l.y1 + l.y2)});
    }
    return o;
  }

  /// The 2D similarity z (rotation and scale) and the midpoint means that carry `expected`
  /// midpoints onto `observed` ones in the least-squares sense: x -> om + z (x - em).
  struct Similarity {
    std::complex<double> z{1, 0}, em{0, 0}, om{0, 0};
    double spread2 = 0;  ///< sum of the squared expected midpoint distances to their mean
  };

  static Similarity FitSimilarity(const std::array<Eigen::Vector2d, 3>& expected,
                                  const std::array<Eigen::Vector2d, 3>& observed) {
    Similarity f;
    std::array<std::complex<double>, 3> ec, oc;
    for (int k = 0; k < 3; ++k) {
      ec[k] = {expected[k].x(), expected[k].y()};
      oc[k] = {observed[k].x(), observed[k].y()};
      f.em += ec[k] / 3.0;
      f.om += oc[k] / 3.0;
    }
    std::complex<double> num(0, 0);
    for (int k = 0; k < 3; ++k) {
      num += std::conj(ec[k] - f.em) * (oc[k] - f.om);
      f.spread2 += std::norm(ec[k] - f.em);
    }
    if (f.spread2 > 0) f.z = num / f.spread2;
    if (!(std::abs(f.z) > 1e-3)) f.z = 1;
    return f;
  }

  /// How badly the triplet's three model edges seen from `view`, carried by the similarity that
  /// fits their midpoints to the segments', lie on the segments' lines: the sum of the squared
  /// angles [rad] and of the squared end-point distances over the squared triplet size.
  double ViewMisfit(const ClassData& cd, const Hypothesis& h, const Observed& o,
                    const Pose& view) const {
    const Wireframe& w = wireframes[cd.object];
    const model::TripletRecord& t = model.triplets()[h.triplet];
    std::array<Eigen::Vector2d, 3> p0, p1, mid;
    for (int k = 0; k < 3; ++k) {
      const WireEdge& e = w.edges[t.edge[k]];
      const Eigen::Vector3d a = view.apply(w.vertices[e.a]), b = view.apply(w.vertices[e.b]);
      if (!(a.z() > 1e-6 && b.z() > 1e-6)) return std::numeric_limits<double>::infinity();
      p0[k] = camera.ProjectIdeal(a);
      p1[k] = camera.ProjectIdeal(b);
      mid[k] = 0.5 * (p0[k] + p1[k]);
    }
    const Similarity f = FitSimilarity(mid, o.mid);
    const double size2 = std::max(1.0, std::norm(f.z) * f.spread2 / 3);
    auto moved = [&f](const Eigen::Vector2d& x) {
      const std::complex<double> c = f.om + f.z * (std::complex<double>(x.x(), x.y()) - f.em);
      return Eigen::Vector2d(c.real(), c.imag());
    };
    double misfit = 0;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d od = o.p1[k] - o.p0[k], q0 = moved(p0[k]), q1 = moved(p1[k]);
      const Eigen::Vector2d qd = q1 - q0;
      const double olen = od.norm(), qlen = qd.norm();
      if (!(olen > 0 && qlen > 0)) return std::numeric_limits<double>::infinity();
      const Eigen::Vector2d n(-od.y() / olen, od.x() / olen);
      const double d0 = n.dot(q0 - o.p0[k]), d1 = n.dot(q1 - o.p0[k]);
      const double angle = std::acos(std::min(1.0, std::abs(qd.dot(od)) / (qlen * olen)));
      misfit += angle * angle + (d0 * d0 + d1 * d1) / size2;
    }
    return misfit;
  }

  /// The hypothesis's start: the class's start view that fits the matched segments best
  /// (ViewMisfit; only the centre view without start_tilt_rings), moved by the similarity that
  /// carries the triplet's expected midpoints onto the segments' (its rotation about the optical
  /// axis, its scale as depth, its shift as a move across the image).
  Pose InitialPose(const ClassData& cd, const Hypothesis& h) const {
    const Observed o = ObservedLines(h);
    int best = 0;
    if (num_start_views > 1) {
      double best_misfit = std::numeric_limits<double>::infinity();
      for (int i = 0; i < num_start_views; ++i) {
        const double m = ViewMisfit(cd, h, o, start_views[cd.views_begin + i]);
        if (m < best_misfit) {
          best_misfit = m;
          best = i;
        }
      }
    }
    const Pose& view = start_views[cd.views_begin + best];
    std::array<Eigen::Vector2d, 3> e = expected_mid[h.triplet];  // at the centre view
    if (best > 0) {
      const Wireframe& w = wireframes[cd.object];
      const model::TripletRecord& t = model.triplets()[h.triplet];
      for (int k = 0; k < 3; ++k) {
        const WireEdge& we = w.edges[t.edge[k]];
        const Eigen::Vector3d p = view.apply(0.5 * (w.vertices[we.a] + w.vertices[we.b]));
        e[k] = p.z() > 1e-6 ? camera.ProjectIdeal(p) : Eigen::Vector2d(camera.cx(), camera.cy());
      }
    }
    const Similarity f = FitSimilarity(e, o.mid);
    const double theta = std::arg(f.z), s = std::abs(f.z);
    const Eigen::Vector3d P = view.apply(object_centre[cd.object]);
    const Eigen::Vector2d q = camera.ProjectIdeal(P);
    const std::complex<double> q2 = f.om + f.z * (std::complex<double>(q.x(), q.y()) - f.em);
    const double depth = P.z() / s;
    const Eigen::Vector3d P2((q2.real() - camera.cx()) / camera.fx() * depth,
                             (q2.imag() - camera.cy()) / camera.fy() * depth, depth);
    Pose pose;
    pose.R = Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitZ()).toRotationMatrix() * view.R;
    pose.t = P2 - pose.R * object_centre[cd.object];
    return pose;
  }

  struct Verified {
    Pose pose;
    Mat6 covariance = Mat6::Zero();
    int matched = 0, visible_edges = 0, fitted_edges = 0;
    double explained = 0, residual = 0, evidence = 0, continuation = 0;
    double covered_px = 0;  ///< visible edge length covered by the matched segments
    bool valid = false;
  };

  /// The piece whose model edge a correspondence with the image line through `a` and `b` should
  /// use: pieces[keeper] itself, or a piece MarkCoincident() folded into it (the near and far
  /// edges of a face seen almost edge-on, a few px apart) when the line lies within
  /// options.coincident_partner_px of that one and nearer it. Only one image edge shows where
  /// two model edges nearly coincide, and it is often the silhouette, not the longer edge kept
  /// (the crease next to it may have no grey step at all); tying it to the kept edge pulls the
  /// pose by the sliver's width.
  const VisiblePiece& NearerOfCoincident(int keeper, const Eigen::Vector2d& a,
                                         const Eigen::Vector2d& b) const {
    const VisiblePiece& p = pieces[static_cast<std::size_t>(keeper)];
    if (!(options.coincident_partner_px > 0)) return p;
    auto distance = [&](const VisiblePiece& q) {  // mean distance of a, b to q's line
      const Eigen::Vector2d d = q.p1 - q.p0;
      const double len = d.norm();
      if (!(len > 0)) return std::numeric_limits<double>::infinity();
      const Eigen::Vector2d u = d / len;
      auto off = [&](const Eigen::Vector2d& x) {
        const Eigen::Vector2d r = x - q.p0;
        return std::abs(u.x() * r.y() - u.y() * r.x());
      };
      return 0.5 * (off(a) + off(b));
    };
    const Eigen::Vector2d pd = p.p1 - p.p0;
    const double plen = pd.norm();
    if (!(plen > 0)) return p;
    const Eigen::Vector2d pu = pd / plen;
    const VisiblePiece* best = &p;
    double best_d = distance(p);
    for (int j = 0; j < num_pieces; ++j) {
      const VisiblePiece& q = pieces[static_cast<std::size_t>(j)];
      if (!q.coincident || q.edge == p.edge || q.kind == EdgeKind::kFlat) continue;
      // Folded into p: both end points near p's line, nearly parallel to it.
      const Eigen::Vector2d qd = q.p1 - q.p0;
      const double qlen = qd.norm();
      if (!(qlen > 0) || std::abs(pu.x() * qd.y() - pu.y() * qd.x()) > fold_sin_max * qlen)
        continue;
      const Eigen::Vector2d r0 = q.p0 - p.p0, r1 = q.p1 - p.p0;
      if (std::abs(pu.x() * r0.y() - pu.y() * r0.x()) > options.coincident_px ||
          std::abs(pu.x() * r1.y() - pu.y() * r1.x()) > options.coincident_px)
        continue;
      const double dq = distance(q);
      if (dq < best_d && dq <= options.coincident_partner_px) {
        best_d = dq;
        best = &q;
      }
    }
    return *best;
  }

  /// Matches the visible edges at `pose` with the given tolerances; fills correspondences.
  /// *explained is the share of the visible edge length covered by the matched segments,
  /// *covered_px (optional) that length.
  int MatchAt(std::uint32_t object, const Pose& pose, double tol_px, double tol_deg,
              double* explained, int* visible_edges = nullptr, double* covered_px = nullptr) {
    num_pieces = std::max(0, visibility[object].Compute(pose, camera, pieces));
    EdgeMatchOptions mo;
    mo.max_distance_px = tol_px;
    mo.max_angle_deg = tol_deg;
    MarkCoincident(std::span(pieces.data(), static_cast<std::size_t>(num_pieces)),
                   options.coincident_px, mo.max_angle_deg);
    const int n =
        matcher.Match(std::span(pieces.data(), static_cast<std::size_t>(num_pieces)), mo, matches);
    double visible = 0, covered = 0;
    int edges = 0;
    std::uint32_t last_edge = ~0u;
    for (int i = 0; i < num_pieces; ++i) {
      const VisiblePiece& p = pieces[i];
      const double len = (p.p1 - p.p0).norm();
      if (p.kind != EdgeKind::kFlat && !p.coincident && len >= mo.min_piece_px) {
        visible += len;
        edges += p.edge != last_edge;  // pieces of one edge are consecutive
        last_edge = p.edge;
      }
    }
    if (visible_edges) *visible_edges = edges;
    const Wireframe& w = wireframes[object];
    for (int i = 0; i < n; ++i) {
      const EdgeMatch& m = matches[i];
      const Line2& l = all_lines[m.segment];
      const VisiblePiece& p =
          NearerOfCoincident(static_cast<int>(m.piece), {l.x1, l.y1}, {l.x2, l.y2});
      const WireEdge& e = w.edges[p.edge];
      const Eigen::Vector3d A = w.vertices[e.a], B = w.vertices[e.b];
      correspondences[i] = {A + p.s0 * (B - A),
                            A + p.s1 * (B - A),
                            {l.x1, l.y1},
                            {l.x2, l.y2},
                            p.kind == EdgeKind::kSilhouette ? 1.0 : 0.8};
      covered += m.overlap_px;
    }
    // Further segments on matched edges explain their length too: an image edge broken into
    // pieces (faint contrast, texture) is explained by all of them, not only by its longest.
    covered += matcher.extra_covered_px();
    *explained = visible > 0 ? std::min(1.0, covered / visible) : 0.0;
    if (covered_px) *covered_px = covered;
    return n;
  }

  /// The detector's smoothed frame, placed in frame coordinates (its corner is the search
  /// region's).
  [[nodiscard]] SmoothedFrame Smoothed() const {
    SmoothedFrame f = detector.smoothed();
    f.x0 = options.region.x;
    f.y0 = options.region.y;
    return f;
  }

  /// Bilinear sample of the smoothed frame (16 x grey) at frame coordinates (x, y); false outside
  /// it (outside the search region when there is one).
  static bool Sample(const SmoothedFrame& f, double x, double y, double* v) {
    x -= f.x0;
    y -= f.y0;
    if (!(x >= 0 && y >= 0 && x < f.width - 1 && y < f.height - 1)) return false;
    const int ix = static_cast<int>(x), iy = static_cast<int>(y);
    const double ax = x - ix, ay = y - iy;
    const std::uint16_t* p = f.pixels + static_cast<std::size_t>(iy) * f.width + ix;
    *v = (1 - ay) * ((1 - ax) * p[0] + ax * p[1]) +
         ay * ((1 - ax) * p[f.width] + ax * p[f.width + 1]);
    return true;
  }

  /// The strongest grey-level step across direction `n` at `c`, within +-K half-pixel steps
  /// (bilinear on the smoothed frame `f`, sub-pixel by a parabola): true when it is at least
  /// `thr` and steeper than the step along the edge direction `u`; *at is its position.
  static bool StepAt(const SmoothedFrame& f, const Eigen::Vector2d& c, const Eigen::Vector2d& n,
                     const Eigen::Vector2d& u, int K, double thr, Eigen::Vector2d* at) {
    constexpr int kMaxK = 16;
    K = std::min(K, kMaxK);
    std::array<double, 2 * kMaxK + 3> v{};
    for (int j = -K - 1; j <= K + 1; ++j) {
      const Eigen::Vector2d q = c + (0.5 * j) * n;
      if (!Sample(f, q.x(), q.y(), &v[static_cast<std::size_t>(j + K + 1)])) return false;
    }
    auto step = [&](int k) {  // |difference over 1 px| centred at half-step k
      return std::abs(v[static_cast<std::size_t>(k + K + 2)] - v[static_cast<std::size_t>(k + K)]);
    };
    int best = 0;
    double best_abs = -1;
    for (int k = -K; k <= K; ++k) {
      const double dk = step(k);
      if (dk > best_abs || (dk == best_abs && std::abs(k) < std::abs(best))) {
        best_abs = dk;
        best = k;
      }
    }
    if (best_abs < thr) return false;
    double offset = 0.5 * best;
    if (best > -K && best < K) {  // parabola through the neighbours
      const double a = step(best - 1), b = step(best + 1);
      const double den = a - 2 * best_abs + b;
      if (den < 0) offset += 0.5 * std::clamp(0.5 * (a - b) / den, -0.5, 0.5);
    }
    const Eigen::Vector2d e = c + offset * n;
    double ta = 0, tb = 0;
    if (!Sample(f, e.x() + 0.5 * u.x(), e.y() + 0.5 * u.y(), &ta) ||
        !Sample(f, e.x() - 0.5 * u.x(), e.y() - 0.5 * u.y(), &tb) || std::abs(ta - tb) >= best_abs)
      return false;
    *at = e;
    return true;
  }

  /// Total least squares line through `points`: all of them when `near_px` is 0, otherwise those
  /// within near_px of the line given on entry by its point *centre and unit direction *dir.
  /// Writes the line's centroid and unit direction; returns the number of points used (and
  /// leaves the line unchanged when it is below 2).
  static int FitLine(std::span<const Eigen::Vector2d> points, double near_px,
                     Eigen::Vector2d* centre, Eigen::Vector2d* dir) {
    const Eigen::Vector2d centre0 = *centre, normal0(-dir->y(), dir->x());
    double m0 = 0, mx = 0, my = 0, mxx = 0, mxy = 0, myy = 0;
    for (const Eigen::Vector2d& e : points) {
      if (near_px > 0 && std::abs(normal0.dot(e - centre0)) > near_px) continue;
      m0 += 1;
      mx += e.x();
      my += e.y();
      mxx += e.x() * e.x();
      mxy += e.x() * e.y();
      myy += e.y() * e.y();
    }
    if (m0 < 2) return static_cast<int>(m0);
    const double cx = mx / m0, cy = my / m0;
    const double sxx = mxx / m0 - cx * cx, sxy = mxy / m0 - cx * cy, syy = myy / m0 - cy * cy;
    const double angle = 0.5 * std::atan2(2 * sxy, sxx - syy);
    *centre = {cx, cy};
    *dir = {std::cos(angle), std::sin(angle)};
    return static_cast<int>(m0);
  }

  /// Whether the gradient tests sample piece `p` (visible, not flat, not coincident, at least
  /// min_piece_px long); if so, its length and unit direction and normal.
  static bool SampledPiece(const VisiblePiece& p, double* len, Eigen::Vector2d* u,
                           Eigen::Vector2d* n) {
    if (p.kind == EdgeKind::kFlat || p.coincident) return false;
    const Eigen::Vector2d d = p.p1 - p.p0;
    *len = d.norm();
    if (*len < EdgeMatchOptions{}.min_piece_px) return false;
    *u = d / *len;
    *n = {-u->y(), u->x()};
    return true;
  }

  struct Evidence {
    double share = 0;         ///< supported share of the samples along the visible edges
    double continuation = 0;  ///< share of samples beyond vertex ends that find the edge going on
    int fitted_edges = 0;     ///< visible edges that got a line fitted to their steps
  };

  /// Gradient evidence along pieces[0..num_pieces) (the visible edges of the last MatchAt()):
  /// every visible, not coincident piece of at least min_piece_px is sampled every 2 px; a sample
  /// supports the edge when StepAt() finds a step of at least options.evidence_step x the frame's
  /// edge threshold within +-search_px. Writes, per piece with enough support, the line fitted
  /// through its supported points as a correspondence to edge_fits, and returns their count.
  /// Beyond each end of a piece that is a model vertex (not cut by occlusion), samples at 3..12 px
  /// along the edge test whether the same line goes on: real edges stop at their vertices, lines
  /// of a grid or a pattern that happen to outline the model do not. Allocates nothing.
  int GradientEvidence(std::uint32_t object, double search_px, Evidence* ev) {
    *ev = Evidence{};
    const SmoothedFrame f = Smoothed();
    if (f.pixels == nullptr) return 0;
    const double thr = 16.0 * options.evidence_step * std::max(1.0f, f.edge_step_grey);
    const int K = static_cast<int>(std::ceil(2 * search_px));
    const Wireframe& w = wireframes[object];
    int total = 0, supported = 0, fits = 0, beyond = 0, continued = 0;
    std::uint32_t last_fit_edge = ~0u;
    for (int i = 0; i < num_pieces; ++i) {
      const VisiblePiece& p = pieces[i];
      double len = 0;
      Eigen::Vector2d u, n;
      if (!SampledPiece(p, &len, &u, &n)) continue;
      std::size_t found = 0;
      int samples = 0;
      for (double t = 1.5; t <= len - 1.5; t += 2.0) {
        ++samples;
        Eigen::Vector2d e;
        if (!StepAt(f, p.p0 + t * u, n, u, K, thr, &e)) continue;
        ++supported;
        if (found < step_points.size()) step_points[found++] = e;
      }
      total += samples;
      constexpr double kVertexEnd = 1e-6;
      for (int end = 0; end < 2; ++end) {
        if (end == 0 ? p.s0 > kVertexEnd : p.s1 < 1 - kVertexEnd) continue;
        const Eigen::Vector2d o = end == 0 ? p.p0 : p.p1;
        const Eigen::Vector2d out = end == 0 ? Eigen::Vector2d(-u) : u;
        for (double t = 4.0; t <= 12.0; t += 2.0) {
          Eigen::Vector2d e;
          const Eigen::Vector2d c = o + t * out;
          const double cx = c.x() - f.x0, cy = c.y() - f.y0;
          if (!(cx >= 1 && cy >= 1 && cx < f.width - 2 && cy < f.height - 2)) continue;
          ++beyond;
          continued += StepAt(f, c, n, u, 3, thr, &e);
        }
      }
      const std::span<const Eigen::Vector2d> steps(step_points.data(), found);
      if (static_cast<double>(found) < std::max(3.0, options.evidence_fit_share * samples))
        continue;
      Eigen::Vector2d centre = Eigen::Vector2d::Zero(), dir = Eigen::Vector2d::UnitX();
      FitLine(steps, 0, &centre, &dir);
      if (options.evidence_trim_px > 0) {
        // A step of the texture or of a neighbouring edge tilts the line: fit again through the
        // steps near the first line; an edge whose steps do not mostly lie on one line gets none.
        const int inliers = FitLine(steps, options.evidence_trim_px, &centre, &dir);
        if (inliers < std::max(3, static_cast<int>(found + 1) / 2)) continue;
      }
      if (std::abs(dir.dot(u)) < std::cos(options.round_angle_deg[0] * std::numbers::pi / 180))
        continue;
      ev->fitted_edges += p.edge != last_fit_edge;  // pieces of one edge are consecutive
      last_fit_edge = p.edge;
      const VisiblePiece& q = NearerOfCoincident(i, centre + dir * dir.dot(p.p0 - centre),
                                                 centre + dir * dir.dot(p.p1 - centre));
      const WireEdge& we = w.edges[q.edge];
      const Eigen::Vector3d A = w.vertices[we.a], B = w.vertices[we.b];
      edge_fits[static_cast<std::size_t>(fits++)] = {
          A + q.s0 * (B - A), A + q.s1 * (B - A), centre + dir * dir.dot(q.p0 - centre),
          centre + dir * dir.dot(q.p1 - centre), q.kind == EdgeKind::kSilhouette ? 1.0 : 0.8};
    }
    ev->share = total > 0 ? static_cast<double>(supported) / total : 0.0;
    ev->continuation = beyond > 0 ? static_cast<double>(continued) / beyond : 0.0;
    return fits;
  }

  /// `must_beat` > 0: a pose whose segments leave it no chance to score above this (even with
  /// a quarter more explained length, two more edges and full evidence) skips the gradient
  /// rounds and is not accepted.
  Verified Verify(const ClassData& cd, const Pose& start, double must_beat = 0) {
    Verified v;
    Pose pose = start;
    int previous = 0;
    LinePoseResult refined;
    for (int round = 0; round < 4; ++round) {
      double explained = 0;
      const int n = MatchAt(cd.object, pose, options.round_tolerance_px[round],
                            options.round_angle_deg[round], &explained);
      if (n < 3) return v;
      refined = RefineLinePose(pose, std::span(correspondences.data(), static_cast<std::size_t>(n)),
                               camera, options.pose);
      if (!refined.converged) return v;
      pose = refined.camera_from_model;
      if (round >= 2 && n <= previous) break;
      previous = n;
    }
    double explained = 0;
    int n = MatchAt(cd.object, pose, options.round_tolerance_px[3], options.round_angle_deg[3],
                    &explained, &v.visible_edges, &v.covered_px);
    if (n >= 3) {  // a last refinement with the tight matches, then the final score
      const LinePoseResult last =
          RefineLinePose(pose, std::span(correspondences.data(), static_cast<std::size_t>(n)),
                         camera, options.pose);
      if (last.converged) {
        pose = last.camera_from_model;
        refined = last;
        n = MatchAt(cd.object, pose, options.round_tolerance_px[3], options.round_angle_deg[3],
                    &explained, &v.visible_edges, &v.covered_px);
      }
    }
    // Refinement on the lines fitted to the gradient maxima along the predicted edges (robust
    // to broken or merged segments, sub-pixel), then the evidence share at the final pose.
    // Only hypotheses the segments already support pay for the gradient rounds (most wrong
    // hypotheses end here; the final test repeats these conditions).
    Evidence evidence;
    const bool promising = n >= cd.min_matched && explained >= 0.7 * cd.min_explained &&
                           n >= 0.8 * options.min_matched_share * v.visible_edges &&
                           (must_beat <= 0 || AcceptedPoseScore(1.25 * v.covered_px, n + 2, 1.0,
                                                                0.0, 0.0) > must_beat);
    // The rounds search +-evidence_search_px, then evidence_final_rounds more search only
    // +-evidence_final_px: once the pose is close, the nearest step is the edge's own (a wider
    // search lets a texture step or a neighbouring edge pull the fitted line).
    const int rounds = options.evidence_rounds + options.evidence_final_rounds;
    for (int round = 0; promising && round < rounds && n >= 3; ++round) {
      const double search_px =
          round < options.evidence_rounds ? options.evidence_search_px : options.evidence_final_px;
      const int fits = GradientEvidence(cd.object, search_px, &evidence);
      if (fits < 3) break;
      const LinePoseResult g = RefineLinePose(
          pose, std::span(edge_fits.data(), static_cast<std::size_t>(fits)), camera, options.pose);
      if (!g.converged) break;
      pose = g.camera_from_model;
      refined = g;
      n = MatchAt(cd.object, pose, options.round_tolerance_px[3], options.round_angle_deg[3],
                  &explained, &v.visible_edges, &v.covered_px);
    }
    if (promising) GradientEvidence(cd.object, options.evidence_final_px, &evidence);
    // Outside the trained distance range (with a margin) a pose is not trusted: a part seen
    // nearly frontally leaves depth weakly constrained.
    const double depth = pose.apply(object_centre[cd.object]).z();
    const model::CameraRecord& cr = model.camera();
    const double widen = 1 + options.distance_margin;
    if (!(depth >= cr.min_distance / widen && depth <= cr.max_distance * widen)) return v;
    v.pose = pose;
    v.matched = n;
    v.explained = explained;
    v.evidence = evidence.share;
    v.continuation = evidence.continuation;
    v.fitted_edges = evidence.fitted_edges;
    v.residual =
        n >= 3 ? LineResidualRms(
                     pose, std::span(correspondences.data(), static_cast<std::size_t>(n)), camera)
               : 1e9;
    v.covariance = refined.covariance;
    v.valid = true;
    return v;
  }

  /// Groups triplets (of the first ranks, where the search spends its time) whose statistics
  /// agree within one sigma in every parameter and whose spreads and absolute sizes agree.
  void BuildTripletSharing() {
    const std::size_t nt = model.triplets().size();
    const std::size_t k = best.size();
    rep.resize(nt);
    for (std::size_t t = 0; t < nt; ++t)
      rep[t] = static_cast<std::uint32_t>(t);
    searched_frame.assign(nt, ~std::uint64_t{0});
    cached_count.assign(nt, 0);
    cached.resize(nt * k);
    constexpr std::uint32_t kSharedRanks = 16;
    constexpr double kShareSigma = 1.0;  // the matches are re-costed with each triplet's own stats
    std::vector<std::uint32_t> heads;    // representatives so far
    std::vector<std::uint32_t> head_object;
    for (const auto& vc : model.view_classes()) {
      for (std::uint32_t j = 0; j < std::min(vc.triplet_count, kSharedRanks); ++j) {
        const std::uint32_t t = vc.triplet_begin + j;
        const model::TripletRecord& a = model.triplets()[t];
        for (std::size_t hi = 0; hi < heads.size(); ++hi) {
          const std::uint32_t h = heads[hi];
          const model::TripletRecord& b = model.triplets()[h];
          if (head_object[hi] != vc.object) continue;
          bool same = true;
          for (int p = 0; p < kNumTripletParams && same; ++p) {
            const double s = 0.5 * (a.sigma[p] + b.sigma[p]);
            same = std::abs(ParamDifference(p, a.mu[p], b.mu[p])) <= kShareSigma * s &&
                   std::abs(a.sigma[p] - b.sigma[p]) <= 0.5 * std::max(a.sigma[p], b.sigma[p]);
          }
          for (int p = 0; p < 5 && same; ++p)
            same = std::abs(a.mu_abs[p] - b.mu_abs[p]) <= 0.1 * b.mu_abs[p];
          if (same) {
            rep[t] = h;
            break;
          }
        }
        if (rep[t] == t) {
          heads.push_back(t);
          head_object.push_back(vc.object);
        }
      }
    }
  }

  /// Shared by Recognize() and TryEveryTriplet(): checks the frame, extracts the segments and
  /// indexes the longest `search_segments` for the triplet search. False (with r.status /
  /// r.reason set) when the frame cannot be searched.
  bool PrepareFrame(const ImageView& frame, Result& r, std::int64_t t0) {
    ++frame_number;
    segments_overflowed = false;
    repeated_seen = false;
    if (!ok) {
      r.status = Status::kFault;
      r.reason = RejectReason::kBadImage;
      return false;
    }
    if (frame.empty()) {
      r.reason = RejectReason::kBadImage;
      return false;
    }
    if (frame.width != frame_camera.width() || frame.height != frame_camera.height()) {
      r.reason = RejectReason::kImageSize;
      return false;
    }
    if (binning > 1) {
      const MutableImageView b{binned.data(), camera.width(), camera.height(), camera.width()};
      if (!BinImage(frame, binning, b)) {
        r.reason = RejectReason::kBadImage;
        return false;
      }
      return SearchFrame(b.view(), r, t0);
    }
    return SearchFrame(frame, r, t0);
  }

  /// PrepareFrame() on a frame of the camera's size (binned when the model's is smaller).
  bool SearchFrame(const ImageView& frame, Result& r, std::int64_t t0) {
    const SearchRegion& region = options.region;
    const DetectStatus ds = region.whole_frame()
                                ? detector.Detect(frame, segments)
                                : detector.Detect({frame.row(region.y) + region.x, region.width,
                                                   region.height, frame.stride},
                                                  segments);
    if (!region.whole_frame()) {  // back to frame coordinates
      const auto dx = static_cast<float>(region.x), dy = static_cast<float>(region.y);
      for (Segment& s : segments) {
        s.x1 += dx;
        s.x2 += dx;
        s.y1 += dy;
        s.y2 += dy;
      }
    }
    r.segments_ns = clock.NowNs() - t0;
    r.segments = static_cast<int>(segments.size());
    segments_overflowed = ds == DetectStatus::kTooManySegments;
    if (ds == DetectStatus::kEmptyImage || ds == DetectStatus::kImageTooLarge) {
      r.reason = RejectReason::kBadImage;
      return false;
    }
    const std::size_t ns = segments.size();
    if (ns < 3) {
      r.reason = RejectReason::kNoSegments;
      return false;
    }
    for (std::size_t i = 0; i < ns; ++i) {
      const Segment& s = segments[i];
      all_lines[i] = {s.x1, s.y1, s.x2, s.y2};
      order[i] = static_cast<std::uint32_t>(i);
    }
    matcher.Index(std::span(all_lines.data(), ns));
    const std::size_t k =
        std::min<std::size_t>(ns, static_cast<std::size_t>(limits.search_segments));
    std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(k),
                      order.begin() + static_cast<std::ptrdiff_t>(ns),
                      [&](std::uint32_t a, std::uint32_t b) {
                        const float la = segments[a].length(), lb = segments[b].length();
                        return la != lb ? la > lb : a < b;
                      });
    for (std::size_t i = 0; i < k; ++i)
      search_lines[i] = all_lines[order[i]];
    search.SetSegments(std::span(search_lines.data(), k));
    return true;
  }

  /// The best image triplets for the statistics of model triplet `t` (Eq. 1-3), costing at most
  /// max_triplet_cost, best first; returns how many were written to `out`.
  int SearchTriplet(std::uint32_t t, std::span<TripletMatch> out) {
    return search.FindBest(StatsOf(model.triplets()[t]), cost, out, options.max_triplet_cost);
  }

  /// The search of model triplet r for this frame (matches_per_triplet best), done once per
  /// frame and cached; returns the cached matches.
  std::span<const TripletMatch> SearchedMatches(std::uint32_t r) {
    const std::size_t k = best.size();
    if (searched_frame[r] != frame_number) {
      const int found = SearchTriplet(r, best);
      std::copy(best.begin(), best.begin() + found,
                cached.begin() + static_cast<std::ptrdiff_t>(r * k));
      cached_count[r] = static_cast<std::uint8_t>(found);
      searched_frame[r] = frame_number;
    }
    return {cached.data() + r * k, cached_count[r]};
  }

  /// Match m of triplet r as a hypothesis for triplet ti (which shares r's search): its cost
  /// under ti's own statistics; false when it is above max_triplet_cost.
  bool AsHypothesis(std::uint32_t ci, std::uint32_t ti, std::uint32_t r, TripletMatch m,
                    Hypothesis* h) {
    if (r != ti) {
      double scale = 1;
      m.cost = static_cast<float>(
          search.Cost(m.a, m.b, m.c, StatsOf(model.triplets()[ti]), cost, &scale));
      m.scale = static_cast<float>(scale);
    }
    if (!(m.cost <= options.max_triplet_cost)) return false;
    *h = {ci, ti, m};
    return true;
  }

  /// The hypothesis that the batch of the first `B` ranked triplets of every class tries first
  /// (the first in TriedBefore() order), without the whole batch: a triplet that shares no
  /// search is searched only for its single best match below the cheapest found so far, which
  /// prunes most of the search. Exactly the batch's first entry (FindBest keeps its best match
  /// the same way whatever the bound, as long as it is under the bound). Returns false when the
  /// batch is empty or the time budget ran out.
  bool FirstHypothesis(std::uint32_t B, std::int64_t t0, std::int64_t budget_ns, Hypothesis* out) {
    bool any = false;
    const auto consider = [&](const Hypothesis& h) {
      if (!any || TriedBefore(h, *out)) {
        *out = h;
        any = true;
      }
    };
    for (std::uint32_t ci = 0; ci < classes.size(); ++ci) {
      const model::ViewClassRecord& vc = model.view_classes()[classes[ci].index];
      for (std::uint32_t j = 0; j < std::min(B, vc.triplet_count); ++j) {
        const std::uint32_t ti = vc.triplet_begin + j;
        const std::uint32_t r = rep[ti];
        Hypothesis h;
        if (r != ti || searched_frame[r] == frame_number) {
          for (const TripletMatch& m : SearchedMatches(r))
            if (AsHypothesis(ci, ti, r, m, &h)) consider(h);
          continue;
        }
        // Only a match whose float cost is at most the best one's can come first: everything
        // below the next float up.
        const double bound = any ? static_cast<double>(std::nextafter(
                                       out->match.cost, std::numeric_limits<float>::infinity()))
                                 : std::numeric_limits<double>::infinity();
        TripletMatch m;
        if (search.FindBest(StatsOf(model.triplets()[r]), cost, std::span(&m, 1),
                            std::min(options.max_triplet_cost, bound)) == 1 &&
            AsHypothesis(ci, ti, r, m, &h))
          consider(h);
      }
      if (budget_ns > 0 && clock.NowNs() - t0 > budget_ns) return false;
    }
    return any;
  }

  /// True when `start` is within options.duplicate_start_deg of rotation and
  /// duplicate_start_depth_share x its distance of translation of an initial pose already
  /// verified on this frame; otherwise records it (for at most max_hypotheses starts) and
  /// returns false.
  bool DuplicateStart(const Pose& start) {
    if (options.duplicate_start_deg > 0) {
      const double cos_max = std::cos(options.duplicate_start_deg * std::numbers::pi / 180);
      const double max_shift = options.duplicate_start_depth_share * start.t.norm();
      for (int i = 0; i < num_starts; ++i) {
        const Pose& s = starts[static_cast<std::size_t>(i)];
        if ((s.t - start.t).norm() > max_shift) continue;  // cheap, and rules out most
        if (0.5 * ((s.R.transpose() * start.R).trace() - 1) >= cos_max) return true;
      }
    }
    if (num_starts < static_cast<int>(starts.size()))
      starts[static_cast<std::size_t>(num_starts++)] = start;
    return false;
  }

  /// One hypothesis: initial pose, then verification.
  Verified TryHypothesis(const ClassData& cd, const Hypothesis& h) {
    return Verify(cd, InitialPose(cd, h));
  }

  /// What accepted poses compete on (AcceptedPoseScore, core/match/pose_score.hpp).
  double Score(const Verified& v) const {
    return AcceptedPoseScore(v.covered_px, v.matched, v.evidence, v.residual,
                             options.score_residual_px);
  }

  /// Visible edges the image shows: those matched to a segment, or, when the steps along the
  /// edges are strong evidence (faint edges the extractor missed) or good evidence on a pose
  /// that fits its segments tightly, those with a line fitted to their steps.
  int EdgesFound(const Verified& v) const {
    const bool strong = v.evidence >= options.fitted_edges_evidence ||
                        (v.evidence >= options.fitted_edges_tight_evidence &&
                         v.residual <= options.fitted_edges_tight_residual_px);
    return strong ? std::max(v.matched, v.fitted_edges) : v.matched;
  }

  /// An accepted pose good enough to end the search.
  bool Confident(const Verified& v) const {
    return v.explained >= options.confident_score && v.evidence >= options.confident_evidence &&
           v.matched >= options.confident_matched_share * v.visible_edges &&
           v.matched >= options.confident_min_matched;
  }

  /// Segments on more edges than a flat quadrilateral shows (min_evidence_tight_matched), fitting
  /// the pose within fitted_edges_tight_residual_px RMS.
  bool FitsTightly(const Verified& v) const {
    return v.matched >= options.min_evidence_tight_matched &&
           v.residual <= options.fitted_edges_tight_residual_px;
  }

  /// The evidence a verified pose needs: less when it fits tightly.
  double MinEvidence(const Verified& v) const {
    return FitsTightly(v) ? std::min(options.min_evidence, options.min_evidence_tight)
                          : options.min_evidence;
  }

  /// The share of its visible edges a verified pose must have found: less when it fits tightly
  /// and its evidence needs no lowering.
  double MinMatchedShare(const Verified& v) const {
    return FitsTightly(v) && v.evidence >= options.min_evidence
               ? std::min(options.min_matched_share, options.min_matched_share_tight)
               : options.min_matched_share;
  }

  /// The acceptance test of a verified pose.
  bool Accepted(const ClassData& cd, const Verified& v) const {
    return v.valid && v.matched >= cd.min_matched && v.explained >= cd.min_explained &&
           v.residual <= cd.max_residual_px &&
           EdgesFound(v) >= MinMatchedShare(v) * v.visible_edges && v.evidence >= MinEvidence(v) &&
           v.continuation <= options.max_continuation &&
           v.evidence - v.continuation >= options.min_evidence_margin;
  }

  Result Run(const ImageView& frame) {
    Result r;
    const std::int64_t t0 = clock.NowNs();
    auto finish = [&](Result res) {
      res.time_ns = clock.NowNs() - t0;
      ToFramePixels(res);
      return res;
    };
    if (!PrepareFrame(frame, r, t0)) {
      num_pieces = 0;
      num_last_matches = 0;
      return finish(r);
    }

    const std::int64_t budget_ns = static_cast<std::int64_t>(limits.time_budget_ms * 1e6);
    Verified best_v;
    std::uint32_t best_class = 0;
    double best_score = -1;
    bool any_hypothesis = false, timed_out = false, done = false;
    int best_at = 0;  // hypotheses verified when the best pose so far was found
    std::uint32_t max_triplets = 0;
    for (const auto& vc : model.view_classes())
      max_triplets = std::max(max_triplets, vc.triplet_count);
    const std::uint32_t B = static_cast<std::uint32_t>(limits.batch_triplets);
    // Most frames end with the first hypothesis of the first batch (a confident match): it is
    // found and verified before the whole batch is searched. If it is not a confident match,
    // the batch runs as usual and reuses its verification.
    Hypothesis first_h;
    Verified first_v;
    bool have_first = false;
    num_starts = 0;
    if (options.first_hypothesis_first && limits.max_hypotheses > 0 &&
        FirstHypothesis(B, t0, budget_ns, &first_h)) {
      const ClassData& cd = classes[first_h.cls];
      first_v = TryHypothesis(cd, first_h);
      have_first = true;
      // Not accepted here (a repeated pattern among them) is not accepted when the batch meets
      // this hypothesis again either: its matches are gone by then.
      if (!AcceptedOnce(cd, first_v)) first_v.valid = false;
      if (first_v.valid) {
        if (Confident(first_v)) {
          r.hypotheses = 1;
          std::uint32_t ci = first_h.cls;
          TryNearSymmetries(&ci, &first_v, r, t0, budget_ns);
          Publish(r, ci, first_v);
          return finish(r);
        }
        // The best so far (the batch's first hypothesis finds it again and keeps it): if the
        // time budget ends the batch before that, this verified pose is still the answer.
        best_v = first_v;
        best_class = first_h.cls;
        best_score = Score(first_v);
        best_at = 1;  // the batch's first hypothesis, where the whole-batch search finds it
      }
    }
    for (std::uint32_t first = 0; first < max_triplets && !timed_out; first += B) {
      // One batch: the next B ranked triplets of every class, their best image triplets.
      std::size_t nb = 0;
      for (std::uint32_t ci = 0; ci < classes.size(); ++ci) {
        const model::ViewClassRecord& vc = model.view_classes()[classes[ci].index];
        for (std::uint32_t j = first; j < std::min(first + B, vc.triplet_count); ++j) {
          const std::uint32_t ti = vc.triplet_begin + j;
          const std::uint32_t r = rep[ti];
          for (const TripletMatch& m : SearchedMatches(r))
            if (nb < batch.size() && AsHypothesis(ci, ti, r, m, &batch[nb])) ++nb;
        }
        if (budget_ns > 0 && clock.NowNs() - t0 > budget_ns) {
          timed_out = true;
          break;
        }
      }
      std::sort(batch.begin(), batch.begin() + static_cast<std::ptrdiff_t>(nb), TriedBefore);
      any_hypothesis = any_hypothesis || nb > 0;
      for (std::size_t h = 0; h < nb && !timed_out; ++h) {
        if (r.hypotheses >= limits.max_hypotheses) break;
        if (budget_ns > 0 && clock.NowNs() - t0 > budget_ns) {
          timed_out = true;
          break;
        }
        const ClassData& cd = classes[batch[h].cls];
        const Hypothesis& bh = batch[h];
        const bool same = have_first && first == 0 && h == 0 && bh.triplet == first_h.triplet &&
                          bh.match.a == first_h.match.a && bh.match.b == first_h.match.b &&
                          bh.match.c == first_h.match.c;
        // Another model triplet (of a symmetric view, or another class) often gives the image
        // triplet the same initial pose: verified once, it does not count again.
        const Pose start = InitialPose(cd, bh);
        if (DuplicateStart(start) && !same) {
          ++r.duplicate_starts;
          continue;
        }
        ++r.hypotheses;
        const Verified v = same ? first_v : Verify(cd, start);
        const double score = Score(v);  // what accepted hypotheses compete on
        // (the first hypothesis was tested for a repeated pattern when it was verified)
        if (score > best_score && (same ? Accepted(cd, v) : AcceptedOnce(cd, v))) {
          best_score = score;
          best_v = v;
          best_class = batch[h].cls;
          best_at = r.hypotheses;
          done = Confident(v);
          if (done) break;
        }
        if (limits.stall_hypotheses > 0 && best_score >= 0 &&
            r.hypotheses - best_at >= limits.stall_hypotheses) {
          done = true;  // no better pose in the last stall_hypotheses
          break;
        }
      }
      if (done || r.hypotheses >= limits.max_hypotheses) break;
    }
    if (best_score >= 0) {
      r.hypotheses = std::max(r.hypotheses, 1);  // the first one, if the budget ended the batch
      TryNearSymmetries(&best_class, &best_v, r, t0, budget_ns);
      Publish(r, best_class, best_v);
      return finish(r);
    }
    num_pieces = 0;
    num_last_matches = 0;
    r.reason = segments_overflowed ? RejectReason::kTooManySegments
               : repeated_seen     ? RejectReason::kRepeatedPattern
               : timed_out         ? RejectReason::kTimeout
               : !any_hypothesis   ? RejectReason::kNoHypothesis
                                   : RejectReason::kNotVerified;
    return finish(r);
  }

  /// The accepted pose `v` (of class `ci`) turned by each of its object's near-symmetries is
  /// verified, and the best-scoring accepted one of them all replaces `v` and `ci`: a part whose
  /// bulk is symmetric shows nearly the same edges from the true pose and from the turned one,
  /// and the search accepts whichever it reaches first. Each counts as a hypothesis; the time
  /// budget ends the turns too. No-op for objects without near-symmetries (the cube's are exact).
  void TryNearSymmetries(std::uint32_t* ci, Verified* v, Result& r, std::int64_t t0,
                         std::int64_t budget_ns) {
    const std::uint32_t object = classes[*ci].object;
    const Pose accepted = v->pose;
    double best = Score(*v);
    for (std::uint32_t k = near_begin[object]; k < near_begin[object + 1]; ++k) {
      if (budget_ns > 0 && clock.NowNs() - t0 > budget_ns) break;
      const NearSymmetry& s = near_symmetries[k];
      Pose start;
      start.R = accepted.R * s.R;
      start.t = accepted.R * s.t + accepted.t;
      const std::uint32_t ca = NearestClass(object, start);
      const Verified turned = Verify(classes[ca], start, best);
      ++r.hypotheses;
      if (Score(turned) > best && AcceptedOnce(classes[ca], turned)) {
        best = Score(turned);
        *v = turned;
        *ci = ca;
      }
    }
  }

  /// The view class of `object` whose centre viewing direction is nearest to that of `pose`.
  std::uint32_t NearestClass(std::uint32_t object, const Pose& pose) const {
    const Eigen::Vector3d c = object_centre[object];
    const Eigen::Vector3d dir = (-(pose.R.transpose() * pose.t) - c).normalized();
    std::uint32_t best_ci = 0;
    double best_dot = -2;
    for (std::uint32_t ci = 0; ci < classes.size(); ++ci) {
      const ClassData& cd = classes[ci];
      if (cd.object != object) continue;
      const Eigen::Vector3d d = (-(cd.centre.R.transpose() * cd.centre.t) - c).normalized();
      if (d.dot(dir) > best_dot) {
        best_dot = d.dot(dir);
        best_ci = ci;
      }
    }
    return best_ci;
  }

  /// Result's pixel quantities in the frame's pixels (the recognition's are binned).
  void ToFramePixels(Result& r) const {
    r.residual_px *= static_cast<float>(binning);
    r.vertex_sigma_px *= static_cast<float>(binning);
  }

  Result VerifyFrom(const ImageView& frame, std::uint32_t object, const Pose& start) {
    Result r;
    const std::int64_t t0 = clock.NowNs();
    num_pieces = 0;
    num_last_matches = 0;
    if (ok && object >= wireframes.size()) {
      r.reason = RejectReason::kNotVerified;
    } else if (PrepareFrame(frame, r, t0)) {
      const std::uint32_t ci = NearestClass(object, start);
      const ClassData& cd = classes[ci];
      const Verified v = Verify(cd, start);
      r.hypotheses = 1;
      if (Accepted(cd, v)) {
        Publish(r, ci, v);
      } else {
        // The rejected pose's visible pieces stay for last_visible(): an overlay shows where
        // the verified pose put the edges (this is a debugging path).
        r.reason = RejectReason::kNotVerified;
        r.score = static_cast<float>(v.explained);
        r.evidence = static_cast<float>(v.evidence);
        r.continuation = static_cast<float>(v.continuation);
        r.lines_matched = v.matched;
        r.residual_px = static_cast<float>(v.residual);
      }
    }
    r.time_ns = clock.NowNs() - t0;
    ToFramePixels(r);
    return r;
  }

  /// Fills a match result from an accepted verification; the final one-to-one matches at the
  /// accepted pose (the same tolerances as the last verification round, so their count is
  /// lines_matched) and the visible pieces are kept for last_matches() / last_visible().
  void Publish(Result& r, std::uint32_t ci, const Verified& v) {
    const ClassData& cd = classes[ci];
    r.status = Status::kMatch;
    r.reason = RejectReason::kNone;
    r.object = cd.object;
    r.view_class = cd.index - model.objects()[cd.object].view_class_begin;
    r.camera_from_model = v.pose;
    r.covariance = v.covariance;
    r.score = static_cast<float>(v.explained);
    r.evidence = static_cast<float>(v.evidence);
    r.continuation = static_cast<float>(v.continuation);
    r.lines_matched = v.matched;
    r.residual_px = static_cast<float>(v.residual);
    r.vertex_sigma_px = static_cast<float>(
        MaxPointSigmaPx(v.pose, v.covariance, wireframes[cd.object].vertices, camera));
    double explained = 0;
    num_last_matches = MatchAt(cd.object, v.pose, options.round_tolerance_px[3],
                               options.round_angle_deg[3], &explained);
    r.edge_contrast = static_cast<float>(WeakestEdgeContrast());
  }

  /// Accepted(), and not a pattern that repeats in the frame (RecognizerOptions::reject_repeated;
  /// `v` must be the last Verify()'s, whose matches are still in `matches`). A repeated one is
  /// noted in repeated_seen: a frame with no other accepted pose is a kRepeatedPattern reject.
  bool AcceptedOnce(const ClassData& cd, const Verified& v) {
    if (!Accepted(cd, v)) return false;
    if (!options.reject_repeated || !Repeated(v.matched)) return true;
    repeated_seen = true;
    return false;
  }

  /// Whether the segments of the last MatchAt() (its first `n` matches) repeat shifted elsewhere
  /// in the frame (RecognizerOptions::reject_repeated). Offsets are taken from the segments
  /// parallel to the longest matched one and of its length; each is tested on every matched
  /// segment. Allocates nothing.
  bool Repeated(int n) const {
    if (n < 3) return false;
    const std::size_t ns = segments.size();
    const double tol = options.repeat_tolerance_px;
    auto length = [](const Line2& l) { return std::hypot(l.x2 - l.x1, l.y2 - l.y1); };
    auto parallel = [](const Line2& a, const Line2& b) {
      const double ax = a.x2 - a.x1, ay = a.y2 - a.y1, bx = b.x2 - b.x1, by = b.y2 - b.y1;
      const double na = std::hypot(ax, ay), nb = std::hypot(bx, by);
      return na > 0 && nb > 0 &&
             std::abs(ax * by - ay * bx) <= std::sin(3.0 * std::numbers::pi / 180) * na * nb;
    };
    auto similar = [&](const Line2& a, const Line2& b) {
      const double la = length(a), lb = length(b);
      return parallel(a, b) && std::abs(la - lb) <= 0.2 * la + 2.0;
    };
    auto mid = [](const Line2& l) {
      return Eigen::Vector2d(0.5 * (l.x1 + l.x2), 0.5 * (l.y1 + l.y2));
    };
    auto is_matched = [&](std::size_t s) {
      for (int i = 0; i < n; ++i)
        if (matches[static_cast<std::size_t>(i)].segment == s) return true;
      return false;
    };
    int longest = 0;
    for (int i = 1; i < n; ++i)
      if (length(all_lines[matches[static_cast<std::size_t>(i)].segment]) >
          length(all_lines[matches[static_cast<std::size_t>(longest)].segment]))
        longest = i;
    const Line2& base = all_lines[matches[static_cast<std::size_t>(longest)].segment];
    const double min_shift = 0.5 * length(base);
    for (std::size_t t = 0; t < ns; ++t) {
      if (is_matched(t) || !similar(base, all_lines[t])) continue;
      const Eigen::Vector2d d = mid(all_lines[t]) - mid(base);
      if (d.norm() < min_shift) continue;  // a piece of the same edge, or a sliver's twin
      const int needed = std::max(3, n - 1);
      int found = 0;
      for (int i = 0; i < n && found + (n - i) >= needed; ++i) {
        const Line2& l = all_lines[matches[static_cast<std::size_t>(i)].segment];
        const Eigen::Vector2d at = mid(l) + d;
        for (std::size_t s = 0; s < ns; ++s)
          if ((mid(all_lines[s]) - at).squaredNorm() <= tol * tol && similar(l, all_lines[s])) {
            ++found;
            break;
          }
      }
      if (found >= needed) return true;
    }
    return false;
  }

  /// Result::edge_contrast at the pose of the last MatchAt(): over its visible, not coincident
  /// pieces of at least min_piece_px, the lowest median (samples every 2 px, 3 px clear of the
  /// ends) of |mean grey 2 and 3 px to one side - the same to the other| on the smoothed frame;
  /// 0 when no piece can be measured. The definition of tools' StepContrast(), which the render
  /// ground truth carries. Allocates nothing.
  double WeakestEdgeContrast() {
    const SmoothedFrame f = Smoothed();
    if (f.pixels == nullptr) return 0;
    double weakest = -1;
    for (int i = 0; i < num_pieces; ++i) {
      const VisiblePiece& p = pieces[i];
      double len = 0;
      Eigen::Vector2d u, n;
      if (!SampledPiece(p, &len, &u, &n)) continue;
      std::size_t m = 0;
      for (double t = 3; t <= len - 3 && m < contrast_samples.size(); t += 2) {
        const Eigen::Vector2d c = p.p0 + t * u;
        const Eigen::Vector2d a2 = c + 2 * n, a3 = c + 3 * n, b2 = c - 2 * n, b3 = c - 3 * n;
        double va2 = 0, va3 = 0, vb2 = 0, vb3 = 0;
        if (!Sample(f, a2.x(), a2.y(), &va2) || !Sample(f, a3.x(), a3.y(), &va3) ||
            !Sample(f, b2.x(), b2.y(), &vb2) || !Sample(f, b3.x(), b3.y(), &vb3))
          continue;
        contrast_samples[m++] = std::abs(va2 + va3 - vb2 - vb3) / (2 * 16.0);  // 16 x grey
      }
      if (m == 0) continue;
      const auto begin = contrast_samples.begin();
      const auto mid = begin + static_cast<std::ptrdiff_t>(m / 2);
      std::nth_element(begin, mid, begin + static_cast<std::ptrdiff_t>(m));
      weakest = weakest < 0 ? *mid : std::min(weakest, *mid);
    }
    return std::max(0.0, weakest);
  }

  int TryEveryTriplet(const ImageView& frame, int k, std::span<TripletTrial> out,
                      std::span<TrialCandidate> each) {
    const std::size_t nt = model.triplets().size();
    if (!ok || k < 1 || k > kMaxTrialCandidates || out.size() < nt || frame.empty() ||
        frame.width != frame_camera.width() || frame.height != frame_camera.height())
      return -1;
    const std::size_t ku = static_cast<std::size_t>(k);
    const bool detail = each.size() >= nt * ku;
    Result r;
    const bool searchable = PrepareFrame(frame, r, clock.NowNs());
    num_pieces = 0;
    num_last_matches = 0;
    std::array<TripletMatch, kMaxTrialCandidates> found_buf;
    for (std::uint32_t ci = 0; ci < classes.size(); ++ci) {
      const ClassData& cd = classes[ci];
      const model::ViewClassRecord& vc = model.view_classes()[cd.index];
      for (std::uint32_t j = 0; j < vc.triplet_count; ++j) {
        const std::uint32_t ti = vc.triplet_begin + j;
        TripletTrial& t = out[ti];
        t = TripletTrial{};
        t.object = cd.object;
        t.view_class = cd.index - model.objects()[cd.object].view_class_begin;
        t.triplet = ti;
        t.rank = j;
        if (detail)
          std::fill_n(each.begin() + static_cast<std::ptrdiff_t>(ti * ku), ku, TrialCandidate{});
        if (!searchable) continue;
        const int found = SearchTriplet(ti, std::span(found_buf.data(), ku));
        t.candidates = found;
        for (int f = 0; f < found; ++f) {
          const Hypothesis h{ci, ti, found_buf[static_cast<std::size_t>(f)]};
          const Verified v = TryHypothesis(cd, h);
          const bool accepted = Accepted(cd, v);
          if (detail) {
            TrialCandidate& c = each[ti * ku + static_cast<std::size_t>(f)];
            c.cost = h.match.cost;
            c.verified = accepted;
            if (accepted) {
              c.pose = v.pose;
              c.score = static_cast<float>(v.explained);
            }
          }
          if (!accepted) continue;
          ++t.verified_count;
          if (!t.verified || v.explained > t.score) {
            t.verified = true;
            t.pose = v.pose;
            t.score = static_cast<float>(v.explained);
            t.lines_matched = v.matched;
            t.residual_px = static_cast<float>(v.residual * binning);
          }
        }
      }
    }
    num_pieces = 0;
    return static_cast<int>(nt);
  }
};

Recognizer::Recognizer(const model::ModelView& model, const Camera& camera,
                       const RecognizerLimits& limits, const RecognizerOptions& options,
                       Clock& clock)
    : impl_(std::make_unique<Impl>(model, camera, limits, options, clock)) {
  impl_->Build();
}
Recognizer::~Recognizer() = default;
bool Recognizer::ok() const {
  return impl_->ok;
}
const std::string& Recognizer::error() const {
  return impl_->error;
}
const std::string& Recognizer::camera_warning() const {
  return impl_->camera_warning;
}

std::string CameraMismatch(const model::CameraRecord& trained, const Camera& camera, int binning) {
  // Focal lengths within 10%, the principal point within 5% of the image's side: calibrations
  // of one camera agree far better; beyond that the trained distance range and views no longer
  // match what the camera sees.
  const double kFocal = 0.10, kCentre = 0.05;
  char text[320];
  const char* what = nullptr;
  if (std::abs(camera.fx() / trained.fx - 1.0) > kFocal ||
      std::abs(camera.fy() / trained.fy - 1.0) > kFocal)
    what = "focal length";
  else if (std::abs(camera.cx() - trained.cx) > kCentre * trained.width ||
           std::abs(camera.cy() - trained.cy) > kCentre * trained.height)
    what = "principal point";
  if (what == nullptr) return {};
  std::snprintf(
      text, sizeof text,
      "the calibration's %s (fx %.1f, fy %.1f, cx %.1f, cy %.1f%s) is far from the camera "
      "the model was trained for (fx %.1f, fy %.1f, cx %.1f, cy %.1f): recognition "
      "expects that camera; train the model with this calibration",
      what, camera.fx(), camera.fy(), camera.cx(), camera.cy(), binning > 1 ? ", binned" : "",
      trained.fx, trained.fy, trained.cx, trained.cy);
  return text;
}
Result Recognizer::Recognize(const ImageView& frame) {
  return impl_->Run(frame);
}
std::size_t Recognizer::triplet_count() const {
  return impl_->model.triplets().size();
}
Result Recognizer::VerifyFrom(const ImageView& frame, std::uint32_t object, const Pose& start) {
  return impl_->VerifyFrom(frame, object, start);
}
int Recognizer::TryEveryTriplet(const ImageView& frame, int k, std::span<TripletTrial> out,
                                std::span<TrialCandidate> candidates) {
  return impl_->TryEveryTriplet(frame, k, out, candidates);
}
const SearchRegion& Recognizer::region() const {
  return impl_->frame_region;
}
int Recognizer::binning() const {
  return impl_->binning;
}
const Camera& Recognizer::camera() const {
  return impl_->camera;
}

std::span<const Segment> Recognizer::last_segments() const {
  return impl_->segments.span();
}
std::span<const EdgeMatch> Recognizer::last_matches() const {
  return {impl_->matches.data(), static_cast<std::size_t>(impl_->num_last_matches)};
}
std::span<const VisiblePiece> Recognizer::last_visible() const {
  return {impl_->pieces.data(), static_cast<std::size_t>(impl_->num_pieces)};
}

}  // namespace tribors
