// `tribors eval`: grade recognition against reference poses; false accepts on negatives;
// latency percentiles; an overlay contact sheet. `tribors eval --triplet-rates`: the paper's
// synthetic-vs-real experiment (per model, the share of triplets whose best image triplets lead
// to a verified, correct match), for several models side by side.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <set>

#include "core/model/model_view.hpp"
#include "core/model/model_wireframe.hpp"
#include "core/recognizer.hpp"
#include "tools/cli/commands.hpp"
#include "tools/cli/result_json.hpp"
#include "tools/cli/search_options.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/loaded_file.hpp"
#include "tools/common/overlay.hpp"
#include "tools/common/steady_clock.hpp"
#include "tools/eval/edge_contrast.hpp"
#include "tools/eval/pose_eval.hpp"
#include "tools/render/view_options.hpp"
#include "tools/render/view_sampling.hpp"

namespace tribors::tools {
namespace {

/// A pixel threshold as the tables print it ("5", "2.5", "12345").
std::string FormatPx(double px) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", px);
  return buf;
}

struct EvalArgs {
  std::vector<std::string> models;  // one, except with --triplet-rates
  std::string camera, truth, symmetry = "auto", contact_sheet;
  std::vector<std::string> images, negatives;
  double max_reprojection_px = 5.0;
  double faint_grey = 5.0;  ///< --faint-grey: an edge with a smaller step at the true pose is faint
  SearchArgs search;
  bool json = false;
  bool triplet_rates = false, verbose = false;
  bool wrong_starts = false;
  bool verify_truth = false;
  int triplet_k = 4;
  bool triplet_k_given = false, faint_grey_given = false;  ///< given on the command line
};

/// A wrong-but-close start verified (--wrong-starts) that ended in an accepted pose.
struct StartOutcome {
  const char* start = "";
  bool correct = false;  ///< refined back onto the object
  double error_px = 0;
  Result result;
};

struct FrameOutcome {
  std::string image;
  int frame = -1;
  Result result;
  bool has_truth = false, correct = false;
  PoseError error;
  cv::Mat thumb;
  int starts_tried = 0;
  std::vector<StartOutcome> starts_accepted;
  /// --verify-truth: the verifier started at the reference pose itself. A frame the search
  /// misses although this is correct is a search miss; otherwise the verifier rejects (or moves)
  /// even the true pose.
  Result at_truth;
  bool truth_correct = false;
  int edges_at_truth = 0;  ///< visible edges at the reference pose whose step was measured
  int faint_at_truth = 0;  ///< of them, with a step below --faint-grey
};

/// The groups of --verify-truth's split by faint edges at the true pose: 0, 1, 2 or more.
constexpr int kFaintGroups = 3;

cv::Mat Thumb(const cv::Mat& grey, const Recognizer& rec, const Result& r, bool correct,
              bool graded) {
  cv::Mat bgr;
  cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
  if (r.status == Status::kMatch)
    for (const VisiblePiece& p : rec.last_visible())
      if (p.kind != EdgeKind::kFlat)
        cv::line(bgr, FramePoint(p.p0.x(), p.p0.y(), rec.binning()),
                 FramePoint(p.p1.x(), p.p1.y(), rec.binning()),
                 correct || !graded ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 0, 255), 2,
                 cv::LINE_AA);
  cv::Mat small;
  cv::resize(bgr, small, {bgr.cols / 4, bgr.rows / 4}, 0, 0, cv::INTER_AREA);
  return small;
}

/// `frame tx ty tz rx ry rz`, the poses-file format of --truth.
std::string PoseLine(int frame, const Pose& p) {
  const Eigen::Vector3d r = p.rvec();
  char b[256];
  std::snprintf(b, sizeof b, "%d %.9g %.9g %.9g %.9g %.9g %.9g", frame, p.t.x(), p.t.y(), p.t.z(),
                r.x(), r.y(), r.z());
  return b;
}

/// A model opened for grading: its symmetry (--symmetry, or the model's own with "auto"), the
/// symmetry rotations, the object's wireframe and centre, and a recognizer with --budget-ms.
struct GradedModel {
  GradedModel(const EvalArgs& a, const std::string& path, const Camera& camera) : file(path) {
    std::string error;
    if (!model.Open(file.bytes(), &error)) throw InputError(Where(path, 0, error));
    symmetry = a.symmetry == "auto"
                   ? (model.objects()[0].symmetry == 1 ? Symmetry::kCube : Symmetry::kNone)
                   : ParseSymmetry(a.symmetry);
    rotations = SymmetryRotations(symmetry);
    wire = model::ToWireframe(model, 0);
    centre = 0.5 * (wire.BoundsMin() + wire.BoundsMax());
    const RecognizerLimits limits = WithSearchArgs({}, a.search);
    rec = std::make_unique<Recognizer>(
        model, camera, limits, WithSearchArgs(RecognizerOptions{}, a.search, camera), clock);
    if (!rec->ok()) throw InputError(Where(path, 0, rec->error()));
    if (!rec->camera_warning().empty())
      std::fprintf(stderr, "tribors: warning: %s: %s (%s)\n", path.c_str(),
                   rec->camera_warning().c_str(), a.camera.c_str());
  }
  LoadedFile file;
  model::ModelView model;
  Symmetry symmetry = Symmetry::kNone;
  std::vector<Eigen::Matrix3d> rotations;
  Wireframe wire;
  Eigen::Vector3d centre;
  SteadyClock clock;
  std::unique_ptr<Recognizer> rec;
};

/// A percentile for the JSON: null when nothing was measured (no correct match, no match at
/// all), where 0 read as a perfect pose.
nlohmann::json JsonPercentile(const std::vector<double>& v, double pct) {
  return v.empty() ? nlohmann::json() : nlohmann::json(Percentile(v, pct));
}

/// The same for the table: "n/a" when nothing was measured.
std::string Pct(const std::vector<double>& v, double pct, const char* format) {
  if (v.empty()) return "n/a";
  char text[32];
  std::snprintf(text, sizeof text, format, Percentile(v, pct));
  return text;
}

/// The grading options, checked the same way in both modes: --max-error-px and --faint-grey.
void CheckGradingArgs(const EvalArgs& a) {
  // inf graded every match correct.
  if (!(a.max_reprojection_px > 0 && a.max_reprojection_px <= 1e4))
    BadOption("--max-error-px", a.max_reprojection_px, "pixels in (0, 10000]");
  if (!(a.faint_grey > 0 && a.faint_grey <= 255))
    BadOption("--faint-grey", a.faint_grey, "grey levels in (0, 255]");
}

/// Options that only one mode reads, given to the other: they did nothing, without a word.
void CheckModeOptions(const EvalArgs& a) {
  if (a.triplet_rates) {
    if (a.wrong_starts)
      BadOption("--wrong-starts", "set", "no --wrong-starts with --triplet-rates");
    if (a.verify_truth)
      BadOption("--verify-truth", "set", "no --verify-truth with --triplet-rates");
    if (!a.contact_sheet.empty())
      BadOption("--contact-sheet", a.contact_sheet, "no contact sheet with --triplet-rates");
  } else {
    if (a.triplet_k_given)
      BadOption("--triplet-k", a.triplet_k, "--triplet-k with --triplet-rates");
    if (a.verbose) BadOption("--verbose", "set", "--verbose with --triplet-rates");
  }
  if (a.faint_grey_given && !a.verify_truth)
    BadOption("--faint-grey", a.faint_grey, "--faint-grey with --verify-truth");
  // One image twice was graded (and timed) twice.
  if (const std::string* again = RepeatedFile(a.images))
    BadOption("images", *again, "each image once (it is given twice)");
}

void RunEval(const EvalArgs& a) {
  CheckGradingArgs(a);
  std::vector<std::string> inputs = a.images;
  inputs.insert(inputs.end(), a.negatives.begin(), a.negatives.end());
  inputs.insert(inputs.end(), a.models.begin(), a.models.end());
  inputs.insert(inputs.end(), {a.camera, a.truth});
  if (const std::string* in = SameFileAsAny(a.contact_sheet, inputs))
    BadOption("--contact-sheet", a.contact_sheet, "a file other than the input " + *in);
  if (!a.contact_sheet.empty()) {
    if (const std::string why = OutputFileProblem(a.contact_sheet); !why.empty())
      BadOption("--contact-sheet", a.contact_sheet, "a PNG file to write (" + why + ")");
    // The name decides the format: one OpenCV cannot write ended the run after all its frames.
    if (!HasExtension(a.contact_sheet, {".png", ".jpg", ".jpeg"}))
      BadOption("--contact-sheet", a.contact_sheet, "a .png (or .jpg) file to write");
  }
  CheckSearchArgs(a.search);
  const Camera camera = LoadCalibration(a.camera);
  (void)WithSearchArgs(RecognizerOptions{}, a.search, camera);  // --region, before the model
  const std::string& model_path = a.models.at(0);
  GradedModel gm(a, model_path, camera);
  Recognizer& rec = *gm.rec;
  const Symmetry sym = gm.symmetry;
  const std::vector<Eigen::Matrix3d>& rotations = gm.rotations;
  const Wireframe& wire = gm.wire;
  const Eigen::Vector3d& centre = gm.centre;
  const double size = (wire.BoundsMax() - wire.BoundsMin()).maxCoeff();
  std::map<int, Pose> truth;
  if (!a.truth.empty())
    for (const PoseRecord& p : ReadPoses(a.truth))
      truth[p.frame] = p.camera_from_model;
  if (a.wrong_starts && truth.empty())
    BadOption("--wrong-starts", "set", "--truth with the images' reference poses");
  if (a.verify_truth && truth.empty())
    BadOption("--verify-truth", "set", "--truth with the images' reference poses");

  // Edges counted at the true pose as the verifier counts them (--verify-truth's faint edges).
  EdgeContrasts contrasts(wire);
  auto run = [&](const std::string& path, bool negative) {
    FrameOutcome f;
    f.image = path;
    const cv::Mat img = ReadGrey(path);
    if (const std::string size = ImageSizeMismatch(img, camera); !size.empty())
      throw InputError(Where(path, 0, size));
    f.result = rec.Recognize(View(img));
    const Pose* ref = nullptr;  // the reference pose of this frame, if any
    if (!negative) {
      f.frame = FrameNumberOf(path);
      const auto it = truth.find(f.frame);
      if (it != truth.end()) ref = &it->second;
    }
    f.has_truth = ref != nullptr;
    // A pose's errors against the reference, modulo the symmetries (only with a reference).
    const auto against_ref = [&](const Pose& pose) {
      return ComparePoses(pose, *ref, wire, camera, rotations, centre);
    };
    if (ref && f.result.status == Status::kMatch) {
      f.error = against_ref(f.result.camera_from_model);
      f.correct = f.error.max_reprojection_px <= a.max_reprojection_px;
    }
    if (!a.contact_sheet.empty()) f.thumb = Thumb(img, rec, f.result, f.correct, f.has_truth);
    if (a.verify_truth && ref) {
      f.at_truth = rec.VerifyFrom(View(img), 0, *ref);
      f.truth_correct =
          f.at_truth.status == Status::kMatch &&
          against_ref(f.at_truth.camera_from_model).max_reprojection_px <= a.max_reprojection_px;
      const std::vector<double> steps = contrasts.Measure(img, *ref, camera);
      f.edges_at_truth = static_cast<int>(steps.size());
      f.faint_at_truth = static_cast<int>(
          std::count_if(steps.begin(), steps.end(), [&](double c) { return c < a.faint_grey; }));
    }
    if (a.wrong_starts && ref)
      for (const WrongStart& s : WrongStarts(*ref, centre, size)) {
        ++f.starts_tried;
        StartOutcome o;
        o.start = s.name;
        o.result = rec.VerifyFrom(View(img), 0, s.pose);
        if (o.result.status != Status::kMatch) continue;
        o.error_px = against_ref(o.result.camera_from_model).max_reprojection_px;
        o.correct = o.error_px <= a.max_reprojection_px;
        f.starts_accepted.push_back(o);
      }
    return f;
  };
  std::vector<FrameOutcome> pos, neg;
  for (const auto& p : a.images)
    pos.push_back(run(p, false));
  for (const auto& p : a.negatives)
    neg.push_back(run(p, true));

  if (!a.truth.empty()) {
    // An image whose frame number (from its name) has no reference pose is not graded: say so,
    // and fail when that is every image (a poses file of another sequence).
    std::size_t without = 0;
    const std::string* first_without = nullptr;
    for (std::size_t i = 0; i < pos.size(); ++i) {
      if (pos[i].has_truth) continue;
      if (!first_without) first_without = &a.images[i];
      ++without;
    }
    if (without > 0 && without == pos.size())
      throw InputError(Where(
          a.truth, 0,
          "no reference pose for the frame number of any image (first: " + *first_without + ")"));
    if (without > 0)
      std::fprintf(stderr,
                   "tribors eval: %zu of %zu images have no reference pose in %s and are not "
                   "graded (first: %s)\n",
                   without, pos.size(), a.truth.c_str(), first_without->c_str());
  }
  int graded = 0, correct = 0, matched = 0, false_accepts = 0;
  int truth_verified = 0, search_misses = 0, verifier_misses = 0;
  std::array<int, kFaintGroups> faint_graded{}, faint_correct{}, faint_verified{};
  std::vector<double> times, rot, trans, reproj;
  std::vector<double> sigma, error_over_sigma;  // of the correct matches
  std::vector<double> contrast;                 // of every match: the lighting margin
  for (const auto& f : pos) {
    times.push_back(static_cast<double>(f.result.time_ns) * 1e-6);
    matched += f.result.status == Status::kMatch;
    if (f.result.status == Status::kMatch) contrast.push_back(f.result.edge_contrast);
    if (!f.has_truth) continue;
    ++graded;
    correct += f.correct;
    truth_verified += f.truth_correct;
    if (!f.correct) ++(f.truth_correct ? search_misses : verifier_misses);
    if (a.verify_truth) {
      const int g = std::min(f.faint_at_truth, kFaintGroups - 1);
      ++faint_graded[g];
      faint_correct[g] += f.correct;
      faint_verified[g] += f.truth_correct;
    }
    if (f.correct) {
      rot.push_back(f.error.rotation_deg);
      trans.push_back(f.error.translation_pct);
      reproj.push_back(f.error.max_reprojection_px);
      sigma.push_back(f.result.vertex_sigma_px);
      if (f.result.vertex_sigma_px > 0)
        error_over_sigma.push_back(f.error.max_reprojection_px / f.result.vertex_sigma_px);
    }
  }
  for (const auto& f : neg) {
    times.push_back(static_cast<double>(f.result.time_ns) * 1e-6);
    false_accepts += f.result.status == Status::kMatch;
  }
  nlohmann::json out;
  out["model"] = model_path;
  out["frames"] = pos.size();
  out["graded"] = graded;
  out["matched"] = matched;
  out["correct"] = correct;
  out["correct_share"] = graded > 0 ? static_cast<double>(correct) / graded : 0.0;
  out["negatives"] = neg.size();
  out["false_accepts"] = false_accepts;
  out["symmetry"] = sym == Symmetry::kCube ? "cube" : "none";
  out["max_error_px"] = a.max_reprojection_px;
  out["rotation_deg_median"] = JsonPercentile(rot, 50);
  out["translation_pct_median"] = JsonPercentile(trans, 50);
  out["reprojection_px_median"] = JsonPercentile(reproj, 50);
  // How the matches' vertex_sigma_px compares with their actual error (a calibration check).
  out["vertex_sigma_px"] = {{"p50", JsonPercentile(sigma, 50)}, {"p90", JsonPercentile(sigma, 90)}};
  out["error_over_sigma"] = {{"p50", JsonPercentile(error_over_sigma, 50)},
                             {"p90", JsonPercentile(error_over_sigma, 90)}};
  // The matches' edge_contrast: how much the lighting leaves to spare on these frames.
  out["edge_contrast"] = {{"min", JsonPercentile(contrast, 0)},
                          {"p10", JsonPercentile(contrast, 10)},
                          {"p50", JsonPercentile(contrast, 50)}};
  out["latency_ms"] = {{"p50", JsonPercentile(times, 50)},
                       {"p90", JsonPercentile(times, 90)},
                       {"p99", JsonPercentile(times, 99)},
                       {"max", JsonPercentile(times, 100)}};
  // What the search did and, for a match, its pose and what the verifier measured (the object
  // `tribors detect` prints).
  const auto search_json = [&](const FrameOutcome& f) {
    return ResultJson(
        f.image, f.result,
        f.result.status == Status::kMatch ? gm.model.ObjectName(f.result.object) : "");
  };
  nlohmann::json per = nlohmann::json::array();
  for (const auto& f : pos) {
    nlohmann::json j = search_json(f);
    j["frame"] = f.frame;
    if (f.has_truth) j["correct"] = f.correct;
    if (f.has_truth && f.result.status == Status::kMatch)
      j["max_reprojection_px"] = f.error.max_reprojection_px;
    if (a.verify_truth && f.has_truth) {
      nlohmann::json t = ResultJson(f.image, f.at_truth, gm.model.ObjectName(0));
      t.erase("image");
      t["correct"] = f.truth_correct;
      t["edges"] = f.edges_at_truth;
      t["faint_edges"] = f.faint_at_truth;
      j["at_truth"] = t;
    }
    per.push_back(j);
  }
  out["per_frame"] = per;
  nlohmann::json negative_matches = nlohmann::json::array();  // the false accepts
  for (const auto& f : neg)
    if (f.result.status == Status::kMatch) negative_matches.push_back(search_json(f));
  out["negative_matches"] = negative_matches;
  int starts_tried = 0, starts_accepted = 0, starts_wrong = 0;
  if (a.wrong_starts) {
    nlohmann::json wrong = nlohmann::json::array();
    for (const auto& f : pos) {
      starts_tried += f.starts_tried;
      for (const StartOutcome& o : f.starts_accepted) {
        ++starts_accepted;
        if (o.correct) continue;
        ++starts_wrong;
        nlohmann::json w = ResultJson(f.image, o.result, gm.model.ObjectName(0));
        w["frame"] = f.frame;
        w["start"] = o.start;
        w["max_reprojection_px"] = o.error_px;
        // as a line of a poses file, for `tribors detect --verify-from`
        w["pose_line"] = PoseLine(f.frame, o.result.camera_from_model);
        wrong.push_back(w);
      }
    }
    out["wrong_starts"] = {
        {"tried", starts_tried},
        {"accepted", starts_accepted},
        {"refined_back", starts_accepted - starts_wrong},
        {"wrong", starts_wrong},
        {"wrong_share", starts_tried > 0 ? static_cast<double>(starts_wrong) / starts_tried : 0.0},
        {"accepted_wrong", wrong}};
  }

  if (a.verify_truth) {
    nlohmann::json groups = nlohmann::json::array();
    for (int g = 0; g < kFaintGroups; ++g)
      groups.push_back(
          {{"faint_edges", g == kFaintGroups - 1 ? std::to_string(g) + "+" : std::to_string(g)},
           {"graded", faint_graded[g]},
           {"correct", faint_correct[g]},
           {"verified", faint_verified[g]}});
    out["verify_truth"] = {{"verified", truth_verified},     {"graded", graded},
                           {"misses_search", search_misses}, {"misses_verifier", verifier_misses},
                           {"faint_grey", a.faint_grey},     {"by_faint_edges", groups}};
  }

  // The sheet after the results are printed: one that cannot be written (a full disk) no
  // longer throws the whole run's results away.
  auto write_sheet = [&] {
    if (a.contact_sheet.empty()) return;
    std::fflush(stdout);
    std::vector<cv::Mat> thumbs;
    for (auto* v : {&pos, &neg})
      for (auto& f : *v)
        thumbs.push_back(f.thumb);
    if (!thumbs.empty()) {
      const int cols = std::min<int>(10, static_cast<int>(thumbs.size()));
      const int rows = (static_cast<int>(thumbs.size()) + cols - 1) / cols;
      cv::Mat sheet(rows * thumbs[0].rows, cols * thumbs[0].cols, CV_8UC3, cv::Scalar(0, 0, 0));
      for (std::size_t i = 0; i < thumbs.size(); ++i)
        thumbs[i].copyTo(sheet(cv::Rect(static_cast<int>(i % cols) * thumbs[0].cols,
                                        static_cast<int>(i / cols) * thumbs[0].rows, thumbs[i].cols,
                                        thumbs[i].rows)));
      WriteImage(a.contact_sheet, sheet);
    }
  };
  if (a.json) {
    std::printf("%s\n", JsonLine(out).c_str());
    write_sheet();
    return;
  }
  std::printf(
      "model %s, %zu frames (%d graded), symmetry %s, correct = max vertex error <= %g px\n",
      model_path.c_str(), pos.size(), graded, out["symmetry"].get<std::string>().c_str(),
      a.max_reprojection_px);
  std::printf("  correct          %d / %d (%.1f%%)   matched %d\n", correct, graded,
              graded > 0 ? 100.0 * correct / graded : 0.0, matched);
  std::printf(
      "  pose error       rotation median %s deg, translation median %s %%, vertex median %s px\n",
      Pct(rot, 50, "%.3f").c_str(), Pct(trans, 50, "%.3f").c_str(),
      Pct(reproj, 50, "%.2f").c_str());
  std::printf(
      "  pose sigma       p50 %s px, p90 %s px; vertex error / sigma p50 %s, p90 %s (correct "
      "matches)\n",
      Pct(sigma, 50, "%.2f").c_str(), Pct(sigma, 90, "%.2f").c_str(),
      Pct(error_over_sigma, 50, "%.2f").c_str(), Pct(error_over_sigma, 90, "%.2f").c_str());
  std::printf(
      "  edge contrast    min %s, p10 %s, p50 %s grey levels (the weakest visible edge of each "
      "match)\n",
      Pct(contrast, 0, "%.1f").c_str(), Pct(contrast, 10, "%.1f").c_str(),
      Pct(contrast, 50, "%.1f").c_str());
  std::printf("  negatives        %zu, false accepts %d\n", neg.size(), false_accepts);
  for (const auto& f : neg)
    if (f.result.status == Status::kMatch)
      std::printf(
          "    false accept   %s: evidence %.2f, continuation %.2f, %d lines, %d hypotheses "
          "verified\n",
          f.image.c_str(), f.result.evidence, f.result.continuation, f.result.lines_matched,
          f.result.hypotheses);
  std::printf("  latency [ms]     p50 %s  p90 %s  p99 %s  max %s\n", Pct(times, 50, "%.2f").c_str(),
              Pct(times, 90, "%.2f").c_str(), Pct(times, 99, "%.2f").c_str(),
              Pct(times, 100, "%.2f").c_str());
  if (a.verify_truth)
    std::printf(
        "  at true pose     %d / %d verified correct; misses: %d search (the true pose verifies), "
        "%d verifier\n",
        truth_verified, graded, search_misses, verifier_misses);
  if (a.verify_truth) {
    std::printf(
        "  by faint edges   (visible edges with a step < %.1f grey at the true pose) "
        "graded / correct / true pose verifies:",
        a.faint_grey);
    for (int g = 0; g < kFaintGroups; ++g)
      std::printf("%s %d%s: %d / %d / %d", g > 0 ? "," : "", g, g == kFaintGroups - 1 ? "+" : "",
                  faint_graded[g], faint_correct[g], faint_verified[g]);
    std::printf("\n");
  }
  if (a.wrong_starts)
    std::printf(
        "  wrong starts     %d verified: %d refined back onto the object, %d accepted wrong "
        "(%.2f%%)\n",
        starts_tried, starts_accepted - starts_wrong, starts_wrong,
        starts_tried > 0 ? 100.0 * starts_wrong / starts_tried : 0.0);
  write_sheet();
}

// ---------------------------------------------------------------------------------------------
// --triplet-rates: the paper's synthetic-vs-real experiment (METHOD.md, "The paper's results").
//
// Per model and image, Recognizer::TryEveryTriplet(k): every model triplet's k best image
// triplets are each verified as in Recognize(). A triplet *led to a match* on an image when one
// of its verified candidates is correct (the `tribors eval` criterion: max vertex reprojection
// error <= --max-error-px modulo symmetry) -- or, on an image without a reference pose, when one
// was verified at all. Recognize() then runs normally on the image (with --budget-ms) for the
// end-to-end numbers.

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v)
    s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}

/// Angle [deg] between a view class centre's direction and a pose's, the least over the
/// symmetries (a symmetric pose ref * S-about-centre sees the object from S^T d).
double ViewAngleDeg(const Eigen::Vector3d& class_dir, const Eigen::Vector3d& dir,
                    std::span<const Eigen::Matrix3d> symmetries) {
  double best = 180;
  for (const Eigen::Matrix3d& S : symmetries) {
    const double c = std::clamp(class_dir.dot(S.transpose() * dir), -1.0, 1.0);
    best = std::min(best, std::acos(c) * 180.0 / std::numbers::pi);
  }
  return best;
}

/// View classes whose centre direction lies within this of the nearest one count as nearest
/// too (the classes of a symmetric object that are copies of each other).
constexpr double kNearestTieDeg = 1.0;

struct ImageRates {
  std::string image;
  int frame = -1;
  bool graded = false;
  std::vector<std::uint32_t> nearest;  // view classes (global index) nearest the reference
  double nearest_deg = 0;
  int led = 0, verified = 0, wrong = 0, tried = 0;  // triplets
  int led_nearest = 0, triplets_nearest = 0;
  double share = 0, share_nearest = 0;
  std::vector<int> led_by_class;  // per global view class
  std::vector<char> led_triplet;  // per model triplet: led to a (correct) match
  Result result;
  bool correct = false;
};

struct ModelRates {
  std::string path;
  Symmetry symmetry = Symmetry::kNone;
  std::size_t triplets = 0;
  std::vector<std::uint32_t> class_triplets;  // per global view class
  std::vector<std::uint32_t> class_object, class_local;
  std::vector<ImageRates> images;
  int frames = 0, graded = 0, matched = 0, correct = 0;
  double share = 0, share_nearest = 0, verified_share = 0;
  int graded_with_nearest = 0;
  std::vector<double> hypotheses, times_ms;
  // Per class: the mean share of its own triplets leading to a match, over the images it is
  // nearest to, and over all images.
  std::vector<double> class_share_nearest, class_share_all;
  std::vector<int> class_images_nearest;
  // The nearest classes' triplets by rank in their class, in groups of kRankGroup: how many
  // (image, triplet) trials and how many of them led to a match. Says whether the ranking puts
  // the triplets that work first.
  std::vector<int> rank_trials, rank_led;
};

constexpr std::uint32_t kRankGroup = 10;

ModelRates RateModel(const EvalArgs& a, const std::string& path, const Camera& camera,
                     const std::map<int, Pose>& truth, const std::vector<cv::Mat>& frames) {
  ModelRates mr;
  mr.path = path;
  GradedModel gm(a, path, camera);
  const model::ModelView& model = gm.model;
  Recognizer& rec = *gm.rec;
  mr.symmetry = gm.symmetry;
  const std::vector<Eigen::Matrix3d>& rotations = gm.rotations;
  const Wireframe& wire = gm.wire;
  const Eigen::Vector3d& centre = gm.centre;

  const std::size_t nc = model.view_classes().size();
  mr.triplets = rec.triplet_count();
  std::vector<Eigen::Vector3d> class_dir(nc);
  for (std::size_t c = 0; c < nc; ++c) {
    const model::ViewClassRecord& vc = model.view_classes()[c];
    mr.class_triplets.push_back(vc.triplet_count);
    mr.class_object.push_back(vc.object);
    mr.class_local.push_back(static_cast<std::uint32_t>(c) -
                             model.objects()[vc.object].view_class_begin);
    class_dir[c] = ViewDirection(
        Pose::FromRvecT({vc.rvec[0], vc.rvec[1], vc.rvec[2]}, {vc.t[0], vc.t[1], vc.t[2]}), centre);
  }
  mr.class_share_nearest.assign(nc, 0);
  mr.class_share_all.assign(nc, 0);
  mr.class_images_nearest.assign(nc, 0);

  const std::size_t k = static_cast<std::size_t>(a.triplet_k);
  std::vector<TripletTrial> trials(mr.triplets);
  std::vector<TrialCandidate> candidates(mr.triplets * k);
  auto correct_pose = [&](const Pose& p, const Pose& ref) {
    return ComparePoses(p, ref, wire, camera, rotations, centre).max_reprojection_px <=
           a.max_reprojection_px;
  };
  for (std::size_t i = 0; i < frames.size(); ++i) {
    ImageRates ir;
    ir.image = a.images[i];
    ir.frame = FrameNumberOf(ir.image);
    const auto it = truth.find(ir.frame);
    ir.graded = it != truth.end();
    const ImageView view = View(frames[i]);
    // The end-to-end run first, as `tribors eval` does it.
    ir.result = rec.Recognize(view);
    if (ir.graded && ir.result.status == Status::kMatch && ir.result.object == 0)
      ir.correct = correct_pose(ir.result.camera_from_model, it->second);
    if (rec.TryEveryTriplet(view, a.triplet_k, trials, candidates) != static_cast<int>(mr.triplets))
      throw InputError(Where(ir.image, 0, "the triplet trials could not run on this image"));
    ir.led_by_class.assign(nc, 0);
    ir.led_triplet.assign(mr.triplets, 0);
    for (const TripletTrial& t : trials) {
      const std::uint32_t gc = model.objects()[t.object].view_class_begin + t.view_class;
      ir.tried += t.candidates > 0;
      ir.verified += t.verified;
      bool led = t.verified;
      if (ir.graded && t.verified) {
        led = false;
        for (std::size_t f = 0; f < k && !led; ++f) {
          const TrialCandidate& c = candidates[t.triplet * k + f];
          led = c.verified && t.object == 0 && correct_pose(c.pose, it->second);
        }
        ir.wrong += !led;
      }
      ir.led += led;
      ir.led_by_class[gc] += led;
      ir.led_triplet[t.triplet] = led;
    }
    ir.share = mr.triplets > 0 ? static_cast<double>(ir.led) / mr.triplets : 0.0;
    if (ir.graded && nc > 0) {
      const Eigen::Vector3d d = ViewDirection(it->second, centre);
      std::vector<double> ang(nc, 180);
      for (std::size_t c = 0; c < nc; ++c)
        if (mr.class_object[c] == 0) ang[c] = ViewAngleDeg(class_dir[c], d, rotations);
      ir.nearest_deg = *std::min_element(ang.begin(), ang.end());
      for (std::size_t c = 0; c < nc; ++c)
        if (mr.class_object[c] == 0 && ang[c] <= ir.nearest_deg + kNearestTieDeg) {
          ir.nearest.push_back(static_cast<std::uint32_t>(c));
          ir.led_nearest += ir.led_by_class[c];
          ir.triplets_nearest += static_cast<int>(mr.class_triplets[c]);
        }
      ir.share_nearest =
          ir.triplets_nearest > 0 ? static_cast<double>(ir.led_nearest) / ir.triplets_nearest : 0.0;
    }
    mr.images.push_back(std::move(ir));
  }

  for (const ImageRates& ir : mr.images) {
    ++mr.frames;
    mr.matched += ir.result.status == Status::kMatch;
    mr.times_ms.push_back(static_cast<double>(ir.result.time_ns) * 1e-6);
    mr.share += ir.share;
    mr.verified_share += mr.triplets > 0 ? static_cast<double>(ir.verified) / mr.triplets : 0.0;
    for (std::size_t c = 0; c < nc; ++c)
      mr.class_share_all[c] += mr.class_triplets[c] > 0
                                   ? static_cast<double>(ir.led_by_class[c]) / mr.class_triplets[c]
                                   : 0.0;
    if (ir.graded) {
      ++mr.graded;
      mr.correct += ir.correct;
      if (ir.correct) mr.hypotheses.push_back(ir.result.hypotheses);
      if (ir.triplets_nearest > 0) {  // images whose nearest classes have no triplets: left out
        ++mr.graded_with_nearest;
        mr.share_nearest += ir.share_nearest;
      }
      for (std::uint32_t c : ir.nearest) {
        const model::ViewClassRecord& vc = model.view_classes()[c];
        for (std::uint32_t r = 0; r < vc.triplet_count; ++r) {
          const std::size_t g = r / kRankGroup;
          if (mr.rank_trials.size() <= g) {
            mr.rank_trials.resize(g + 1, 0);
            mr.rank_led.resize(g + 1, 0);
          }
          ++mr.rank_trials[g];
          mr.rank_led[g] += ir.led_triplet[vc.triplet_begin + r];
        }
        ++mr.class_images_nearest[c];
        if (mr.class_triplets[c] > 0)
          mr.class_share_nearest[c] +=
              static_cast<double>(ir.led_by_class[c]) / mr.class_triplets[c];
      }
    } else if (truth.empty() && ir.result.status == Status::kMatch) {
      mr.hypotheses.push_back(ir.result.hypotheses);  // no truth: over matched frames
    }
  }
  if (mr.frames > 0) {
    mr.share /= mr.frames;
    mr.verified_share /= mr.frames;
    for (double& s : mr.class_share_all)
      s /= mr.frames;
  }
  if (mr.graded_with_nearest > 0) mr.share_nearest /= mr.graded_with_nearest;
  for (std::size_t c = 0; c < nc; ++c)
    if (mr.class_images_nearest[c] > 0) mr.class_share_nearest[c] /= mr.class_images_nearest[c];
  return mr;
}

void RunTripletRates(const EvalArgs& a) {
  CheckGradingArgs(a);
  CheckSearchArgs(a.search);  // they were left to the recognizer: exit 3 blaming the model
  if (a.triplet_k < 1 || a.triplet_k > Recognizer::kMaxTrialCandidates)
    BadOption("--triplet-k", a.triplet_k, "1.." + std::to_string(Recognizer::kMaxTrialCandidates));
  if (!a.negatives.empty())
    BadOption("--negatives", a.negatives.front(), "no negatives with --triplet-rates");
  const Camera camera = LoadCalibration(a.camera);
  std::map<int, Pose> truth;
  if (!a.truth.empty())
    for (const PoseRecord& p : ReadPoses(a.truth))
      truth[p.frame] = p.camera_from_model;
  std::vector<cv::Mat> frames;
  for (const auto& path : a.images) {
    frames.push_back(ReadGrey(path));
    if (const std::string size = ImageSizeMismatch(frames.back(), camera); !size.empty())
      throw InputError(Where(path, 0, size));
  }
  std::vector<ModelRates> rates;
  for (const auto& path : a.models)
    rates.push_back(RateModel(a, path, camera, truth, frames));

  auto class_name = [](const ModelRates& m, std::size_t c) {
    return std::to_string(m.class_object[c]) + "/" + std::to_string(m.class_local[c]);
  };
  if (a.json) {
    nlohmann::json out;
    out["triplet_k"] = a.triplet_k;
    out["max_error_px"] = a.max_reprojection_px;
    out["graded_by_truth"] = !truth.empty();
    nlohmann::json models = nlohmann::json::array();
    for (const ModelRates& m : rates) {
      nlohmann::json j{{"model", m.path},
                       {"triplet_share", m.share},
                       {"triplet_share_nearest_class", m.share_nearest},
                       {"verified_share", m.verified_share},
                       {"hypotheses_median", Percentile(m.hypotheses, 50)},
                       {"hypotheses_mean", Mean(m.hypotheses)},
                       {"hypotheses_p90", Percentile(m.hypotheses, 90)},
                       {"time_ms_median", Percentile(m.times_ms, 50)},
                       {"correct", m.correct},
                       {"matched", m.matched},
                       {"graded", m.graded},
                       {"graded_with_nearest_share", m.graded_with_nearest},
                       {"frames", m.frames},
                       {"triplets", m.triplets},
                       {"symmetry", m.symmetry == Symmetry::kCube ? "cube" : "none"}};
      nlohmann::json classes = nlohmann::json::array();
      for (std::size_t c = 0; c < m.class_triplets.size(); ++c)
        classes.push_back(
            {{"object", m.class_object[c]},
             {"view_class", m.class_local[c]},
             {"triplets", m.class_triplets[c]},
             {"images_nearest", m.class_images_nearest[c]},
             {"share_nearest", m.class_triplets[c] > 0 && m.class_images_nearest[c] > 0
                                   ? nlohmann::json(m.class_share_nearest[c])
                                   : nlohmann::json(nullptr)},
             {"share_all", m.class_share_all[c]}});
      j["per_class"] = classes;
      nlohmann::json by_rank = nlohmann::json::array();
      for (std::size_t g = 0; g < m.rank_trials.size(); ++g)
        by_rank.push_back(
            {{"ranks",
              std::to_string(g * kRankGroup) + "-" + std::to_string((g + 1) * kRankGroup - 1)},
             {"trials", m.rank_trials[g]},
             {"share",
              m.rank_trials[g] > 0 ? static_cast<double>(m.rank_led[g]) / m.rank_trials[g] : 0.0}});
      j["nearest_class_by_rank"] = by_rank;
      nlohmann::json per = nlohmann::json::array();
      for (const ImageRates& ir : m.images) {
        nlohmann::json p{{"image", ir.image},
                         {"frame", ir.frame},
                         {"share", ir.share},
                         {"led", ir.led},
                         {"verified", ir.verified},
                         {"status", ToString(ir.result.status)},
                         {"hypotheses", ir.result.hypotheses},
                         {"time_ms", static_cast<double>(ir.result.time_ns) * 1e-6}};
        if (ir.graded) {
          p["correct"] = ir.correct;
          p["verified_wrong"] = ir.wrong;
          p["nearest_classes"] = ir.nearest;
          p["nearest_deg"] = ir.nearest_deg;
          p["share_nearest"] =
              ir.triplets_nearest > 0 ? nlohmann::json(ir.share_nearest) : nlohmann::json(nullptr);
        }
        per.push_back(p);
      }
      j["per_image"] = per;
      models.push_back(j);
    }
    out["models"] = models;
    std::printf("%s\n", JsonLine(out).c_str());
    return;
  }

  std::printf(
      "triplet rates: each triplet's %d best image triplets verified; a triplet led to a "
      "match when one of them verified%s\n",
      a.triplet_k,
      truth.empty() ? ""
                    : (" with a correct pose (max vertex error <= " +
                       FormatPx(a.max_reprojection_px) + " px)")
                          .c_str());
  std::printf("%-34s", "");
  for (std::size_t i = 0; i < rates.size(); ++i)
    std::printf("  %14s", ("model " + std::string(1, static_cast<char>('A' + i % 26))).c_str());
  std::printf("\n");
  auto row = [&](const char* name, auto value) {
    std::printf("%-34s", name);
    for (const ModelRates& m : rates)
      std::printf("  %14s", value(m).c_str());
    std::printf("\n");
  };
  auto pct = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.2f%%", 100 * v);
    return std::string(b);
  };
  auto num = [](double v, const char* fmt) {
    char b[32];
    std::snprintf(b, sizeof b, fmt, v);
    return std::string(b);
  };
  row("triplets", [&](const ModelRates& m) { return std::to_string(m.triplets); });
  row("triplet share (all classes)", [&](const ModelRates& m) { return pct(m.share); });
  row("triplet share (nearest class)", [&](const ModelRates& m) { return pct(m.share_nearest); });
  row("verified share (any pose)", [&](const ModelRates& m) { return pct(m.verified_share); });
  row("correct / graded", [&](const ModelRates& m) {
    return std::to_string(m.correct) + "/" + std::to_string(m.graded);
  });
  row("matched / frames", [&](const ModelRates& m) {
    return std::to_string(m.matched) + "/" + std::to_string(m.frames);
  });
  row("hypotheses median",
      [&](const ModelRates& m) { return num(Percentile(m.hypotheses, 50), "%.1f"); });
  row("hypotheses mean", [&](const ModelRates& m) { return num(Mean(m.hypotheses), "%.2f"); });
  row("time median [ms]",
      [&](const ModelRates& m) { return num(Percentile(m.times_ms, 50), "%.2f"); });
  for (std::size_t i = 0; i < rates.size(); ++i) {
    const ModelRates& m = rates[i];
    std::printf("\nmodel %c: %s\n", static_cast<char>('A' + i % 26), m.path.c_str());
    std::printf("  %-8s %8s %14s %16s %14s\n", "class", "triplets", "images nearest",
                "share (nearest)", "share (all)");
    for (std::size_t c = 0; c < m.class_triplets.size(); ++c)
      std::printf("  %-8s %8u %14d %16s %14s\n", class_name(m, c).c_str(), m.class_triplets[c],
                  m.class_images_nearest[c],
                  m.class_images_nearest[c] > 0 && m.class_triplets[c] > 0
                      ? pct(m.class_share_nearest[c]).c_str()
                      : "-",
                  pct(m.class_share_all[c]).c_str());
    if (!a.verbose) continue;
    std::printf("  %-6s %-12s %8s %8s %6s %6s %6s  %-8s %4s %8s\n", "frame", "nearest", "share",
                "nearest", "led", "verif", "wrong", "status", "hyp", "time ms");
    for (const ImageRates& ir : m.images) {
      std::string near;
      for (std::uint32_t c : ir.nearest)
        near += (near.empty() ? "" : ",") + std::to_string(m.class_local[c]);
      std::printf("  %-6d %-12s %8s %8s %6d %6d %6d  %-8s %4d %8.2f\n", ir.frame,
                  ir.graded ? near.c_str() : "-", pct(ir.share).c_str(),
                  ir.triplets_nearest > 0 ? pct(ir.share_nearest).c_str() : "-", ir.led,
                  ir.verified, ir.wrong,
                  ir.graded ? (ir.correct ? "correct" : ToString(ir.result.status))
                            : ToString(ir.result.status),
                  ir.result.hypotheses, static_cast<double>(ir.result.time_ns) * 1e-6);
    }
  }
  std::printf(
      "\ntriplet share (all classes): mean over images of the share of ALL the model's triplets "
      "that led to a match.\ntriplet share (nearest class): mean over graded images of the share "
      "of the triplets of the view class(es) whose centre viewing direction is nearest (within "
      "%.0f deg, modulo symmetry) the reference pose's -- the paper's per-class table; images "
      "whose nearest classes have no triplets are left out (%d of %d graded left out for model "
      "A).\nverified share: as triplet share, counting every verified candidate whatever its "
      "pose.\nhypotheses: Recognize()'s hypotheses verified until its result, over correctly "
      "matched frames (matched frames without --truth); time: Recognize(), median over all "
      "frames.\n",
      kNearestTieDeg, rates[0].graded - rates[0].graded_with_nearest, rates[0].graded);
}

}  // namespace

void AddEvalCommand(CLI::App& app) {
  auto a = std::make_shared<EvalArgs>();
  CLI::App* cmd = app.add_subcommand(
      "eval", "Grade recognition against reference poses; false accepts; latency");
  cmd->add_option("--model", a->models,
                  "model file (.trbm); with --triplet-rates repeat it to compare models")
      ->required()
      ->allow_extra_args(false);
  cmd->add_option("--camera", a->camera, "camera calibration (OpenCV YAML)")->required();
  cmd->add_option("--truth", a->truth,
                  "reference poses: `frame tx ty tz rx ry rz` lines (camera-from-model)");
  cmd->add_option("images", a->images,
                  "images; the frame number is the last number in the file name")
      ->required();
  cmd->add_option("--negatives", a->negatives,
                  "images without the object (every match is a false accept)");
  cmd->add_option("--symmetry", a->symmetry,
                  "grade modulo symmetries: auto (from the model), none, cube");
  cmd->add_option("--max-error-px", a->max_reprojection_px,
                  "correct: max vertex reprojection error [px]");
  AddSearchOptions(cmd, &a->search);
  cmd->add_option("--contact-sheet", a->contact_sheet, "write an overlay contact sheet (PNG)");
  cmd->add_flag("--json", a->json, "one JSON object");
  cmd->add_flag("--triplet-rates", a->triplet_rates,
                "per model, the share of triplets whose best image triplets lead to a verified "
                "(and, with --truth, correct) match; hypotheses and time of Recognize()");
  cmd->add_option("--triplet-k", a->triplet_k,
                  "with --triplet-rates: image triplets tried per model triplet (default 4)");
  cmd->add_flag("--verbose", a->verbose, "with --triplet-rates: a row per image");
  cmd->add_flag("--wrong-starts", a->wrong_starts,
                "also verify from 22 wrong-but-close starts around each reference pose (moved "
                "by about half the object, turned 20-30 deg) and count the poses accepted wrong");
  cmd->add_flag("--verify-truth", a->verify_truth,
                "also verify from each reference pose itself: splits the misses into those of "
                "the search (the true pose verifies) and those of the verifier, and splits the "
                "frames by how many visible edges are faint at the true pose");
  cmd->add_option("--faint-grey", a->faint_grey,
                  "with --verify-truth: an edge whose median grey step at the true pose is below "
                  "this is faint (default 5)");
  cmd->callback([a, cmd]() {
    if (a->symmetry != "auto") ParseSymmetry(a->symmetry);
    a->triplet_k_given = cmd->count("--triplet-k") > 0;
    a->faint_grey_given = cmd->count("--faint-grey") > 0;
    CheckModeOptions(*a);
    if (a->triplet_rates) {
      RunTripletRates(*a);
      return;
    }
    if (a->models.size() != 1)
      BadOption("--model", a->models.back(), "one model (several only with --triplet-rates)");
    RunEval(*a);
  });
}

}  // namespace tribors::tools
