#pragma once
/// The one facade of the recognizer: built once from a model, a camera and limits;
/// Recognize(frame) -> Result, allocating nothing (METHOD.md section 3).
///
/// Per frame: segments (core/lines) -> the longest `search_segments` indexed once
/// (TripletSearch) -> for the model triplets of every view class of every object, in batches by
/// rank (classes ordered by prior), the best image triplets (Eq. 1-3) -> hypotheses in cost
/// order -> initial pose from the view class's centre pose and the 2D similarity between the
/// expected and the observed triplet -> verification: project the visible edges (hidden lines
/// removed), match them one-to-one to segments, refine the pose with all matches (LM on
/// point-to-line residuals), repeat with tightening tolerances while matches are added -> accept
/// on matched edges, explained edge length and residual. A confident hit ends the search early;
/// the time budget ends it with `timeout`.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "core/clock.hpp"
#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"
#include "core/image.hpp"
#include "core/lines/segment_detector.hpp"
#include "core/match/edge_matcher.hpp"
#include "core/model/model_view.hpp"
#include "core/pose/line_pose.hpp"
#include "core/triplet/triplet.hpp"

namespace tribors {

enum class Status : std::uint8_t { kMatch, kReject, kFault };

enum class RejectReason : std::uint8_t {
  kNone = 0,
  kNoSegments,       ///< the extractor found too few segments
  kNoHypothesis,     ///< no image triplet resembled any model triplet
  kNotVerified,      ///< hypotheses were tried; none passed verification
  kTimeout,          ///< the time budget ended the search before a match
  kImageSize,        ///< the frame's size differs from the calibration
  kTooManySegments,  ///< more segments than limits.max_segments, and no match among those kept
                     ///< (the extractor keeps the first found: the lower part of the frame was
                     ///< not searched)
  kBadImage,         ///< empty or unusable frame
  kRepeatedPattern,  ///< the best pose's segments repeat shifted elsewhere in the frame (a grid
                     ///< of squares, a tiled floor): which copy is the part cannot be told
};

const char* ToString(Status s);
const char* ToString(RejectReason r);

struct RecognizerLimits {
  int max_segments = 2048;   ///< extractor output capacity
  int search_segments = 80;  ///< the longest segments indexed for the triplet search
  /// Hypotheses verified per frame at most. 256 instead of 128 since stall_hypotheses ends most
  /// searches that found a pose: over four models, 4 more of 1,600 renders and 1 more real frame
  /// correct, no false accept, rejects of frames without the object at p99 19.5 ms instead of
  /// 12.7 ms (docs/recognition-history.md).
  int max_hypotheses = 256;
  /// Once a pose is accepted, the search ends after this many further hypotheses found none
  /// that scores higher (0 = off: on to max_hypotheses or a confident hit). A frame whose best
  /// pose is accepted but not confident no longer runs all max_hypotheses: 48 takes the p99 of
  /// the real cube sequence from about 12.5 to 9.7 ms at the same share correct
  /// (docs/recognition-history.md).
  int stall_hypotheses = 48;
  int batch_triplets = 4;       ///< model triplets per class per batch
  int matches_per_triplet = 3;  ///< best image triplets kept per model triplet
  double time_budget_ms = 25;   ///< 0 = unlimited
  [[nodiscard]] bool IsValid(std::string* error) const;
};

/// A rectangle of the frame [px]: columns x .. x + width - 1, rows y .. y + height - 1.
struct SearchRegion {
  int x = 0, y = 0, width = 0, height = 0;
  [[nodiscard]] bool whole_frame() const { return width == 0 && height == 0; }
  /// Whether it lies inside a `frame_width` x `frame_height` frame, at least kMinSide on each
  /// side (or is the whole frame); else `error` says what is wrong.
  [[nodiscard]] bool IsValid(int frame_width, int frame_height, std::string* error) const;
  static constexpr int kMinSide = 16;
};

struct RecognizerOptions {
  SegmentDetectorOptions lines;  ///< max_width/max_height are set from the camera
  CostOptions cost;              ///< scale range widened from the model's distance range
  double max_triplet_cost = 40;  ///< image triplets costing more are not hypotheses
  /// Verification rounds: matching tolerances [px] from loose to tight.
  double round_tolerance_px[4] = {10.0, 6.0, 3.5, 2.5};
  double round_angle_deg[4] = {10.0, 6.0, 4.0, 3.0};
  LinePoseOptions pose;
  /// [px] visible pieces this close to (and along) a longer one of another edge count as that
  /// edge (MarkCoincident): a face seen edge-on shows one image edge, not two.
  double coincident_px = 3.0;
  /// [px] a segment or fitted line on a visible piece that another piece was folded into
  /// (above) is tied to that other piece's model edge when it lies within this distance of it
  /// and nearer it than to the kept piece (the silhouette of a sliver, not the crease beside it).
  /// 0 ties it to the kept piece always.
  double coincident_partner_px = 1.0;
  /// Gradient evidence (moving-edge style): refinement rounds on lines fitted to the grey-level
  /// steps found within +-evidence_search_px of the predicted edges, then the supported share of
  /// samples within +-evidence_final_px. A step supports an edge when it is at least
  /// evidence_step x the frame's edge threshold; a piece gets a fitted line when at least
  /// evidence_fit_share of its samples are supported.
  int evidence_rounds = 2;
  /// Refinement rounds after those on lines fitted to the steps within +-evidence_final_px (a
  /// closer search, sub-pixel): with 1 instead of 0, median rotation error on the render sets
  /// 0.44 / 0.52 / 0.44 -> 0.24 / 0.38 / 0.29 deg and 4 more renders and 2 more real frames
  /// correct (docs/recognition-history.md).
  int evidence_final_rounds = 1;
  double evidence_search_px = 3.0;
  double evidence_final_px = 1.5;
  /// 0.35 instead of 0.5 (stop 25): a faint edge, a few grey levels against the clutter behind
  /// it, steps by less than half the edge threshold at most samples. With four models on the 16
  /// held-out and fresh render suites (3,200 renders each) 94 more correct, no false accept on
  /// the 180 negatives even with 1,024 hypotheses, real frames unchanged
  /// (docs/recognition-history.md).
  double evidence_step = 0.35;
  double evidence_fit_share = 0.4;
  /// [px] The line fitted to a piece's steps is fitted again through the steps within this
  /// distance of it (0 = off); a piece with fewer than half of its steps there gets no line. A
  /// step of the texture or of a neighbouring line within the search window tilts a least
  /// squares line, and on a face seen nearly frontally a tilt of a few tenths of a degree is
  /// several degrees of pose: render RO/48 drifted from its true pose to 10.6 px off at the
  /// hidden vertices in the rounds on steps, 0.9 px with 0.75. Over four models 9 more of
  /// 1,600 renders, 11 more of 800 unseen ones and 5 more of 744 real frames correct, wrong
  /// starts accepted 49 -> 30 of 4,092 on the real frames (docs/recognition-history.md).
  double evidence_trim_px = 0.75;
  /// [px] Accepted poses compete on the segment length they explain x their evidence x
  /// 1 / (1 + (residual / score_residual_px)^2) (0 = no residual term). Without it a pose that
  /// stretches its outline over a clutter square next to the part (residual 1.4 px) outscored the
  /// true pose (0.26 px) once the search went on long enough, and a first pose 18 px off
  /// (1.03 px) kept its place until the stall ended the search just before the true one
  /// (0.17 px) came. With 1 px: over four models 1 more of 1,600 renders correct, unseen renders
  /// and real frames unchanged; with the search not stalled, 1 more unseen render too
  /// (docs/recognition-history.md).
  double score_residual_px = 1.0;
  /// A hypothesis whose initial pose is within duplicate_start_deg of rotation and
  /// duplicate_start_depth_share x its distance of translation of one already verified on the
  /// frame is skipped and not counted against max_hypotheses (0 deg = off): other model triplets
  /// (the cube's symmetric views, neighbouring classes) often give an image triplet the same
  /// start, and on frames without the object about 1 in 7 hypotheses was such a repeat. With 10
  /// deg and 5%: over four models 9 more of 6,400 held-out renders and 3 more of 800 seed-13
  /// renders correct, the other sets and false accepts unchanged, no measurable time
  /// (docs/recognition-history.md).
  double duplicate_start_deg = 10;
  double duplicate_start_depth_share = 0.05;
  /// Acceptance thresholds; negative = from the model's training statistics.
  double min_matched = -1;
  double min_explained = -1;
  double max_residual_px = -1;
  /// The model's residual limit is at least this [px]: training renders give tight limits, but
  /// after the refinement on gradient evidence, segments of real frames scatter about 1 px
  /// around it. A max_residual_px given above is used as it is.
  double min_residual_limit_px = 1.5;
  /// Accept only when at least this share of the samples along the visible edges finds a
  /// grey-level step (Result::evidence), and at most max_continuation of the samples beyond the
  /// edges' vertex ends finds the same line going on (Result::continuation: grids and patterns
  /// whose lines happen to outline the object continue, real edges end). 0.7: an edge between a
  /// face and a background of nearly the same grey has no step, and 0.8 rejected such renders
  /// at their true pose; the highest evidence of a verified pose on 180 real frames without the
  /// object was 0.64 with 128 hypotheses (a calibration target reaches 0.70-0.74 with other
  /// models or more hypotheses: min_evidence_margin) (docs/recognition-history.md).
  double min_evidence = 0.7;
  /// A pose with segments on at least min_evidence_tight_matched edges that fit it within
  /// fitted_edges_tight_residual_px RMS needs only min_evidence_tight (at or above min_evidence:
  /// off). A flat quadrilateral (a drawn square, a tag, a box face) shows at most 4 edges, so it
  /// cannot take this route, and the only pose of 180 frames without the object that an evidence
  /// of 0.45 lets in is such a square (a black square cut out of a drawn disc, 3 lines, evidence
  /// 0.64); an occluder over two edges of the part takes steps off the true pose's evidence
  /// (render RO/90: 7 lines, residual 0.39 px, evidence 0.68). With 0.6 and 5: over four models 4
  /// more of 1,600 renders correct, no false accept, wrong-but-close starts accepted unchanged
  /// (docs/recognition-history.md).
  double min_evidence_tight = 0.6;
  int min_evidence_tight_matched = 5;
  double max_continuation = 0.6;
  /// Accept only when the evidence exceeds the continuation by at least this much. Each alone
  /// leaves room for the other (a faint edge lowers the evidence of a true pose, a background
  /// line that runs on past a vertex raises its continuation), but a pattern has both: a
  /// calibration target (`mire-2`) gave the only false accepts with 256-1024 hypotheses, at
  /// evidence 0.70-0.72 and continuation 0.47-0.53 (margin 0.19-0.24), where every accepted
  /// pose on the real cube frames and 700 renders, over four models, had a margin of at least
  /// 0.43 (docs/recognition-history.md).
  double min_evidence_margin = 0.3;
  /// Accept only when at least this share of the visible edges (pieces of at least 10 px) found
  /// a segment.
  double min_matched_share = 0.6;
  /// A pose with segments on at least min_evidence_tight_matched edges that fit it within
  /// fitted_edges_tight_residual_px RMS and an evidence of at least min_evidence needs only this
  /// share (at or above min_matched_share: off). Renders whose faces meet the background at
  /// nearly its grey show 5 of 9 edges as segments at 0.1-0.45 px (evidence 0.73-0.79), and
  /// lacked the 6th; the castle frames' cube poses on the box-shaped tower, which pass 0.5 alone,
  /// fit their 5 segments at 1.05-1.2 px, and the one AprilTag pose within the residual has an
  /// evidence of 0.61. With 0.5: over four models 11 more of 8,800 renders correct and 2 fewer,
  /// no false accept at 256 and 1,024 hypotheses, real frames unchanged, wrong starts 35 / 10 /
  /// 4 / 31 -> 35 / 10 / 4 / 32 (docs/recognition-history.md).
  double min_matched_share_tight = 0.5;
  /// When at least this share of the edge samples finds a step (Result::evidence), an edge that
  /// got a line fitted to its steps counts toward min_matched_share as if matched: a faint edge
  /// (a crease of almost no contrast, a face at nearly the background's grey) has steps the
  /// segment extractor misses. Above 1 turns it off. 0.95: on the textured real cube, steps also
  /// line the edges of wrong-but-close poses (`tribors eval --wrong-starts`: 0.9 lets through
  /// 92 of 4,092 wrong starts on frames 0-185 where 0.95 lets through 48, and segments alone
  /// 46).
  double fitted_edges_evidence = 0.95;
  /// Fitted edges also count from an evidence of fitted_edges_tight_evidence when the matched
  /// segments fit the pose within fitted_edges_tight_residual_px RMS: renders whose faces meet
  /// the background at nearly its grey show 5 of 9 edges as segments and the other steps at
  /// evidence 0.81-0.84, their segments within 0.43-0.57 px, where the wrong-but-close poses
  /// that an evidence of 0.8 alone lets through on the textured real cube fit their segments at
  /// 0.9-1.5 px (79 of 86 of them above 0.85 px). With 0.6: over four models 9 more of 1,600
  /// renders and 3 more of 800 unseen ones correct, real frames and false accepts unchanged,
  /// wrong starts 48 -> 49 of 4,092 (docs/recognition-history.md). Above 1 turns it off.
  double fitted_edges_tight_evidence = 0.8;
  double fitted_edges_tight_residual_px = 0.6;
  /// A verified hit with at least this explained share, this evidence and segments on at least
  /// confident_matched_share of its visible edges ends the search. The evidence term keeps a pose
  /// that explains the segments but misses steps along its edges (a clutter square taken for a
  /// face, a sliver on the wrong side) from ending it; the matched share one a pose that explains
  /// its few matched edges well but leaves others without a segment (one face of the object
  /// taken for a frontal view, a side face made a sliver).
  /// confident_evidence 0.9 instead of 0.8 since the lower evidence_step of stop 25 raised the
  /// evidence of every pose: with four models on the same 16 suites 17 more correct.
  double confident_score = 0.65;
  double confident_evidence = 0.9;
  double confident_matched_share = 0.75;
  /// A confident hit also has segments on at least this many edges: a lone quadrilateral (a
  /// clutter square, a tag, a box face) fits a cube seen face-on perfectly, evidence 1.0 and all
  /// of its 4 edges, and ended the search at its first hypothesis on renders where the cube stood
  /// elsewhere in the frame, showing 6-7 edges; a face-on view with one sliver (5 edges) ended
  /// it at a tilt its slivers barely fix, 5-13 px off at the hidden vertices (vertex sigma up to
  /// 10 px). The search now goes on (the stall ends it) and the accepted poses compete
  /// (AcceptedPoseScore). Over four models (seeds 1-4) on the 20 render suites, with 5: 8 more
  /// of 8,800 renders correct and 2 fewer; 6 instead of 5: 8 more, none fewer; real frames,
  /// false accepts and latency unchanged either way (7 loses real frames)
  /// (docs/recognition-history.md).
  int confident_min_matched = 6;
  /// A verified pose is accepted only when the depth of the object's centre lies within the
  /// model's trained distance range widened by this share, [min / (1 + m), max x (1 + m)]:
  /// outside it a part seen nearly frontally leaves depth weakly constrained, and squares and
  /// box corners that fit the cube's outline do so at any scale. The median translation error
  /// on the render suites is about 0.1% of the distance. 0.1 instead of the former [0.8 x min,
  /// 1.25 x max]: over four models (seeds 1-4) 4 more of 8,800 renders correct (far poses on
  /// clutter no longer win over the cube), none fewer, real frames and false accepts unchanged;
  /// with 128 search segments (not the default) one false accept fewer, a castle pose at
  /// 0.95 m (docs/recognition-history.md).
  double distance_margin = 0.1;
  /// Verify every accepted pose turned by each near-symmetry of its object (core/wireframe/
  /// near_symmetry.hpp: motions that lay 50-98% of the edge length onto edges) and keep the best
  /// accepted of them. The chateau's tower is a square prism on a flat floor plate: on 200 of its
  /// renders the search accepted the tower turned by one of its 7 motions in 24 of them (16
  /// fixed: 137 -> 153 correct, 24 -> 8 wrong poses; p50 4.2 -> 8.1 ms). The cube has none
  /// (its 24 rotations are exact), so nothing changes for it.
  bool near_symmetries = true;
  /// A pose is rejected (kRepeatedPattern) when all but one of its matched segments, and at least
  /// 3, reappear in the frame shifted by one offset: parallel, of the same length (within 20% and
  /// 2 px) and within repeat_tolerance_px of the shifted position. A grid of square tiles shows a
  /// face-on cube in every tile; the search accepted one of them, with a sliver in the gap. A
  /// single part has no such copy (none among the real frames and the renders, stop 43).
  bool reject_repeated = true;
  double repeat_tolerance_px = 3.0;
  /// Each hypothesis starts from the best of its view class's centre view and
  /// `start_tilt_rings` rings of 8 views tilted from it (ring k by k / rings x the class's
  /// spread, the RMS angle of its training views to the centre): the one on which the
  /// triplet's three model edges, fitted to the matched segments by a 2D similarity, lie best on
  /// the segments' lines (squared angles plus squared end-point distances over the triplet's
  /// size); then that similarity as before. 0 = the class centre alone, as in the paper. The
  /// classes spread up to 26 deg (cube) and 36 deg (chateau), and from their centres most
  /// chateau hypotheses matched fewer than 3 edges. With 3 rings (25 views): chateau, 200 of
  /// its renders, 153 -> 174 correct, 8 -> 7 wrong; cube, demo model: renders tuned 593 -> 593,
  /// held-out 1,544 -> 1,549, fresh 1,561 -> 1,569; real frames 186 / 186 and 0 of 180
  /// negatives accepted with the models of seeds 1-4, at 256 and 1,024 hypotheses. 1 and 2
  /// rings did as well on the renders (chateau 172 / 177) but each accepted one negative
  /// (mire-2 frame 461, a 4-5 edge pose on a photo's door frame) with the seed-2 or seed-3
  /// model (docs/recognition-history.md).
  int start_tilt_rings = 3;
  static constexpr int kMaxStartTiltRings = 8;
  /// Find and verify the first batch's first hypothesis before searching the whole batch (the
  /// same result, most frames in a third of the search time); false: always the whole batch.
  bool first_hypothesis_first = true;
  /// The part of the frame searched for the object [px], as a smart camera's search region:
  /// segments are extracted inside it only (fixtures, the conveyor's edges and other clutter
  /// outside it cost no time and make no hypotheses). The object must lie inside it: its edges
  /// outside find no segments. Poses, segments and overlays stay in full-frame coordinates.
  /// width = height = 0: the whole frame.
  SearchRegion region;
};

struct Result {
  Status status = Status::kReject;
  RejectReason reason = RejectReason::kNone;
  std::uint32_t object = 0;
  std::uint32_t view_class = 0;
  Pose camera_from_model;  ///< [m] x_cam = R x_model + t
  Mat6 covariance = Mat6::Zero();
  float score = 0;         ///< [0, 1] share of the visible edge length explained by segments
  float evidence = 0;      ///< [0, 1] share of samples along the visible edges on a grey-level step
  float continuation = 0;  ///< [0, 1] share of samples beyond vertex ends where the edge goes on
  int lines_matched = 0;
  float residual_px = 0;  ///< RMS point-to-line residual of the matched edges
  /// [px] How well the pose is determined: the largest, over the object's vertices (hidden ones
  /// too), 1-sigma image uncertainty from the pose covariance (MaxPointSigmaPx). Face-on views,
  /// whose tilt only perspective constrains, have the largest.
  float vertex_sigma_px = 0;
  /// [grey levels] The lighting margin of a match: the grey-level step across its weakest
  /// visible edge (per visible edge of 10 px or more, not lying on a longer one, the median over
  /// samples every 2 px of |mean grey 2-3 px to one side - the same to the other|, on the
  /// frame as the line extractor smooths it; the lowest of those). An edge that an occluder
  /// covers measures low too. On the render suites, 99-99.7% are recognized where every edge
  /// steps by 10 grey levels or more, most misses have an edge below 5 (README, "Recognition");
  /// the real cube frames give 7.2-29. 0 for a reject.
  float edge_contrast = 0;
  int hypotheses = 0;            ///< hypotheses verified
  int duplicate_starts = 0;      ///< hypotheses skipped: their initial pose was verified already
  int segments = 0;              ///< segments extracted
  std::int64_t time_ns = 0;      ///< whole Recognize()
  std::int64_t segments_ns = 0;  ///< of which line extraction
};

/// One image triplet tried for a model triplet by Recognizer::TryEveryTriplet().
struct TrialCandidate {
  float cost = 0;         ///< Eq. 2 cost of the image triplet against the model triplet
  bool verified = false;  ///< passed verification and the acceptance test, as in Recognize()
  Pose pose;              ///< camera_from_model after verification (when verified)
  float score = 0;        ///< explained share of the visible edge length (when verified)
};

/// What one model triplet led to on one frame (Recognizer::TryEveryTriplet(); the paper's
/// synthetic-vs-real experiment: did any of the k best image triplets lead to a full match?).
struct TripletTrial {
  std::uint32_t object = 0;
  std::uint32_t view_class = 0;  ///< within the object (as Result::view_class)
  std::uint32_t triplet = 0;     ///< global index into the model's triplets
  std::uint32_t rank = 0;        ///< position in its view class's ranked list (0 = tried first)
  int candidates = 0;            ///< image triplets tried (<= k): the k best within max cost
  int verified_count = 0;        ///< how many of them passed verification + acceptance
  bool verified = false;         ///< verified_count > 0
  Pose pose;                     ///< of the best verified candidate (highest score)
  float score = 0;               ///< its explained share; 0 when none verified
  int lines_matched = 0;         ///< its matched edges
  float residual_px = 0;         ///< its RMS residual
};

/// The binning (core/lines/binning.hpp) that brings frames of `frame_width` x `frame_height` to
/// the size `model` was trained for: 1 when they agree, k in 2..kMaxBinning when the frame's
/// sides binned by k (whole blocks) give the model's, 0 when neither. A model trained for a
/// camera binned by k (`tribors train --binning k`) thus recognizes that camera's full frames.
int RecognitionBinning(const model::ModelView& model, int frame_width, int frame_height);

class Recognizer {
 public:
  /// `model` (and the bytes behind it) and `clock` must outlive the recognizer. Allocates all
  /// memory here. Check ok() / error() afterwards: an invalid combination (limits, a camera
  /// whose size is neither the model's nor a binning of it) leaves the recognizer unusable.
  ///
  /// `camera` is the calibration of the frames given to Recognize(). When the model was trained
  /// for that camera binned by k (RecognitionBinning()), each frame is binned first and
  /// recognized with camera.Binned(k): the options' pixel quantities (tolerances, thresholds)
  /// are then binned pixels, as are last_segments(), last_matches() and last_visible(); the
  /// search region, poses and Result's residual_px and vertex_sigma_px are the frame's.
  Recognizer(const model::ModelView& model, const Camera& camera, const RecognizerLimits& limits,
             const RecognizerOptions& options, Clock& clock);
  ~Recognizer();
  Recognizer(const Recognizer&) = delete;
  Recognizer& operator=(const Recognizer&) = delete;

  [[nodiscard]] bool ok() const;
  [[nodiscard]] const std::string& error() const;
  /// Empty, or why the calibration looks like another camera than the model was trained for
  /// (CameraMismatch()): the recognizer runs, but callers should say so (detect, eval and
  /// tribors-cell log it as a warning).
  [[nodiscard]] const std::string& camera_warning() const;

  /// Allocation-free. The frame must have the camera's size.
  Result Recognize(const ImageView& frame);

  /// Number of triplets of the model (all objects, all view classes): the size of the output
  /// of TryEveryTriplet().
  [[nodiscard]] std::size_t triplet_count() const;

  /// Offline analysis (the paper's synthetic-vs-real experiment), not for the cell: for every
  /// model triplet of every view class, the `k` (1..64) image triplets that fit it best
  /// (TripletSearch on the same segments as Recognize(), cost <= max_triplet_cost; each triplet
  /// searched with its own statistics, where Recognize() lets look-alike triplets of symmetric
  /// views share one search and re-costs its matches) are each turned into a hypothesis, verified
  /// with exactly the initial pose, verification and acceptance test of Recognize(). No time
  /// budget, no hypothesis limit, no early stop. Writes one trial per triplet, in model order
  /// (out[i].triplet == i), and returns triplet_count(); when `candidates` holds at least
  /// triplet_count() * k entries, candidate f of triplet i goes to candidates[i * k + f] (unused
  /// slots: cost 0, not verified). A frame with fewer than 3 segments gives trials with no
  /// candidates. Returns -1 (writing nothing) when the recognizer is not ok(), k is out of range,
  /// `out` is too small, or the frame is empty or not the camera's size. Allocates nothing beyond
  /// what Recognize() uses; afterwards last_matches() and last_visible() are empty and
  /// Recognize() behaves as before (no state carries over).
  int TryEveryTriplet(const ImageView& frame, int k, std::span<TripletTrial> out,
                      std::span<TrialCandidate> candidates = {});
  static constexpr int kMaxTrialCandidates = 64;

  /// Offline analysis and tests: one hypothesis given as a pose. Extracts the segments of
  /// `frame`, then verifies `start` (camera_from_model of `object`) exactly as Recognize() verifies
  /// a triplet hypothesis (same rounds, refinement and acceptance test, with the thresholds of the
  /// view class whose centre direction is nearest to the start pose's). A match carries the
  /// refined pose; a reject has reason not_verified (or the frame's reason), and last_visible()
  /// then holds the rejected pose's visible edges (for overlays). Allocates nothing beyond what
  /// Recognize() uses.
  Result VerifyFrom(const ImageView& frame, std::uint32_t object, const Pose& start);

  /// The segments of the last frame (valid until the next call), e.g. for overlays.
  [[nodiscard]] std::span<const Segment> last_segments() const;
  /// The search region of the options (whole_frame() when there is none), in frame pixels.
  [[nodiscard]] const SearchRegion& region() const;
  /// RecognitionBinning() of the model and the camera: 1 (none), 2..kMaxBinning, or 0 (not
  /// ok()). last_segments() and last_visible() times this are frame pixels.
  [[nodiscard]] int binning() const;
  /// The camera recognition runs with: the calibration, binned by binning().
  [[nodiscard]] const Camera& camera() const;
  /// The one-to-one matches of the last result (empty for a reject; valid until the next call):
  /// model edge id -> index into last_segments(), with the visible piece it lies on. Their count
  /// is Result::lines_matched. What `tribors detect --features` logs for `tribors refine`.
  [[nodiscard]] std::span<const EdgeMatch> last_matches() const;
  /// The visible model edges at the last result's pose (valid until the next call; empty after a
  /// Recognize() reject).
  [[nodiscard]] std::span<const VisiblePiece> last_visible() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Empty when `camera` (binned by `binning` already) is close to the camera the model was
/// trained for (focal lengths within 10%, principal point within 5% of the side), else a one-line
/// description of the difference.
std::string CameraMismatch(const model::CameraRecord& trained, const Camera& camera, int binning);

}  // namespace tribors
