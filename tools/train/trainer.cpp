#include "tools/train/trainer.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <exception>
#include <mutex>
#include <string>
#include <thread>

#include "tools/common/error.hpp"
#include "tools/common/image_io.hpp"
#include "tools/render/random.hpp"
#include "tools/render/renderer.hpp"

namespace tribors::tools {

SceneParams RandomTrainingScene(Rng& rng) {
  SceneParams s;
  s.seed = rng.Next();
  s.random_lights = rng.UniformInt(1, 3);
  s.ambient = rng.Uniform(0.08, 0.35);
  s.albedo = rng.Uniform(0.45, 0.9);
  s.albedo_variation = rng.Uniform(0.05, 0.3);
  s.specular = rng.Uniform(0.0, 0.5);
  s.shininess = rng.Uniform(10, 60);
  s.texture = rng.Bernoulli(0.5);
  s.texture_amplitude = rng.Uniform(0.1, 0.4);
  s.clutter = rng.Bernoulli(0.75);
  s.clutter_items = rng.UniformInt(10, 50);
  s.background = rng.Uniform(0.1, 0.8);
  s.background_gradient = rng.Uniform(0.0, 0.3);
  s.blur_sigma_px = rng.Uniform(0.3, 1.2);
  s.noise_sigma = rng.Uniform(0.5, 4.0);
  s.noise_gain = rng.Uniform(0.0, 0.05);
  return s;
}

Pose RandomPoseInClass(const ViewClasses& vcs, const ViewClass& c, const ViewRange& range,
                       const Camera& camera, double radius, Rng& rng) {
  ViewAngles v = vcs.views[c.members[rng.UniformInt(0, static_cast<int>(c.members.size()) - 1)]];
  const double j = 0.5 * vcs.spacing_deg;
  v.azimuth_deg += rng.Uniform(-j, j);
  v.elevation_deg = std::clamp(v.elevation_deg + rng.Uniform(-j, j), range.elevation_min_deg,
                               range.elevation_max_deg);
  v.roll_deg = rng.Uniform(range.roll_min_deg, range.roll_max_deg);
  v.distance_m = rng.Uniform(range.distance_min_m, range.distance_max_m);
  Pose pose = ViewPose(range.centre, range.up, v);
  const double object = std::atan2(radius, v.distance_m);
  const double half_x = std::atan2(0.5 * camera.width(), camera.fx());
  const double half_y = std::atan2(0.5 * camera.height(), camera.fy());
  const double mx = std::max(0.0, 0.7 * (half_x - object)),
               my = std::max(0.0, 0.7 * (half_y - object));
  const Eigen::Matrix3d pan = (Eigen::AngleAxisd(rng.Uniform(-mx, mx), Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(rng.Uniform(-my, my), Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
  pose.R = pan * pose.R;
  pose.t = pan * pose.t;
  return pose;
}

namespace {

/// The detector takes frames of the camera's size, whatever the options' default maximum.
SegmentDetectorOptions SizedFor(SegmentDetectorOptions o, const Camera& camera) {
  o.max_width = std::max(camera.width(), 1);
  o.max_height = std::max(camera.height(), 1);
  return o;
}

}  // namespace

RenderObserver::RenderObserver(const Wireframe& model, const Camera& camera, const TrainOptions& o)
    : options_(o),
      renderer_(model, camera),
      detector_(SizedFor(o.lines, camera)),
      segments_(static_cast<std::size_t>(o.lines.max_segments)),
      matcher_(static_cast<int>(model.edges.size()), o.max_image_segments),
      matches_(model.edges.size()),
      width_(camera.width()),
      height_(camera.height()) {}

ImageObservations RenderObserver::Observe(const Pose& pose, const SceneParams& scene,
                                          Quality* quality) {
  const cv::Mat& image = renderer_.Render(pose, scene);
  return ObserveImage(image, pose, quality);
}

ImageObservations RenderObserver::ObserveImage(const cv::Mat& image, const Pose& pose,
                                               Quality* quality) {
  const TrainOptions& o = options_;
  if (image.cols != width_ || image.rows != height_)
    throw InputError("training image is " + std::to_string(image.cols) + "x" +
                     std::to_string(image.rows) + ", the camera's frame is " +
                     std::to_string(width_) + "x" + std::to_string(height_));
  const DetectStatus status = detector_.Detect(View(image), segments_);
  if (status == DetectStatus::kTooManySegments) {
    ++truncated_;
  } else if (status != DetectStatus::kOk) {
    throw InputError(std::string("training image: line segments: ") + ToString(status));
  }
  // The longest segments, as the runtime matcher sees them.
  std::sort(segments_.begin(), segments_.end(),
            [](const Segment& a, const Segment& b) { return a.length() > b.length(); });
  ImageObservations obs;
  const std::size_t keep =
      std::min<std::size_t>(segments_.size(), static_cast<std::size_t>(o.max_image_segments));
  obs.segments.reserve(keep);
  for (std::size_t i = 0; i < keep; ++i) {
    const Segment& s = segments_[i];
    obs.segments.push_back({s.x1, s.y1, s.x2, s.y2});
  }
  const std::span<const VisiblePiece> pieces = renderer_.VisibleEdges(pose);
  const int n = matcher_.Match(pieces, obs.segments, o.correspondence, matches_);
  num_matches_ = n;
  Quality q;
  for (const VisiblePiece& p : pieces)
    if (p.kind != EdgeKind::kFlat && (p.p1 - p.p0).norm() >= o.correspondence.min_piece_px)
      q.visible_px += (p.p1 - p.p0).norm();
  for (int i = 0; i < n; ++i) {
    obs.matches.push_back({matches_[i].edge, matches_[i].segment});
    q.covered_px += matches_[i].overlap_px;
  }
  q.matched = n;
  if (quality) *quality = q;
  return obs;
}

namespace {

TrainedClass TrainClass(RenderObserver& w, const Wireframe& model, const Camera& camera,
                        const ViewClasses& vcs, std::size_t class_index, const TrainOptions& o) {
  const ViewClass& c = vcs.classes[class_index];
  TrainedClass out;
  out.view_class = c;
  out.centre = vcs.views[c.centre];
  for (int m : c.members)
    out.members.push_back(vcs.views[m]);
  std::vector<ImageObservations> images;
  images.reserve(static_cast<std::size_t>(o.renders_per_class));
  double matched_sum = 0, explained_sum = 0, distance_sum = 0;
  int distance_n = 0;
  for (int r = 0; r < o.renders_per_class; ++r) {
    Rng rng(MixSeed(MixSeed(o.seed, class_index), static_cast<std::uint64_t>(r)));
    const Pose pose = RandomPoseInClass(vcs, c, o.range, camera, w.renderer().model_radius(), rng);
    RenderObserver::Quality q;
    images.push_back(w.Observe(pose, RandomTrainingScene(rng), &q));
    for (const EdgeMatch& m : w.last_matches()) {
      distance_sum += m.distance_px;
      ++distance_n;
    }
    matched_sum += q.matched;
    explained_sum += q.visible_px > 0 ? q.covered_px / q.visible_px : 0.0;
  }
  const double nr = std::max(1, o.renders_per_class);
  out.mean_matched_edges = matched_sum / nr;
  out.mean_explained = explained_sum / nr;
  out.mean_match_distance_px = distance_n > 0 ? distance_sum / distance_n : 0.0;
  out.statistics = BuildClassStatistics(images, static_cast<int>(model.edges.size()), o.statistics);
  return out;
}

}  // namespace

std::vector<std::string> EmptyClassWarnings(const TrainResult& result, const StatisticsOptions& o) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < result.classes.size(); ++i) {
    const TrainedClass& c = result.classes[i];
    const ClassStatistics& s = c.statistics;
    if (!s.triplets.empty()) continue;
    char line[400];
    std::snprintf(line, sizeof line,
                  "view class %zu (prior %.3f, %zu views, spread %.1f deg) has no triplets: %d "
                  "candidates, %d seen together in >= %.0f%% of its %d renders, %d with sigmas "
                  "within %.2f rad / %.2f, %d distinctive enough",
                  i, c.view_class.prior, c.view_class.members.size(), c.view_class.spread_deg,
                  s.candidates, s.kept_after_p_t, 100.0 * o.min_p_t, s.images, s.kept_after_sigma,
                  o.max_sigma_orientation, o.max_sigma_distance, s.kept_after_distinctiveness);
    out.emplace_back(line);
  }
  return out;
}

TrainResult Train(const Wireframe& model, const Camera& camera, const TrainOptions& o,
                  const TrainProgress& progress) {
  TrainResult result;
  const ViewClasses vcs = ComputeViewClasses(model, camera, o.range, o.classes);
  result.views = static_cast<int>(vcs.views.size());
  result.spacing_deg = vcs.spacing_deg;
  const std::size_t n = vcs.classes.size();
  result.classes.resize(n);
  int threads = o.threads > 0 ? o.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, std::max(1, static_cast<int>(n)));
  std::atomic<std::size_t> next{0};
  std::atomic<int> done{0}, truncated{0};
  std::mutex progress_mutex;
  std::exception_ptr failure;
  auto work = [&]() {
    try {
      RenderObserver w(model, camera, o);
      for (std::size_t i = next++; i < n; i = next++) {
        const int before = w.truncated();
        result.classes[i] = TrainClass(w, model, camera, vcs, i, o);
        truncated += w.truncated() - before;
        const int d = ++done;
        if (progress) {
          std::lock_guard<std::mutex> lock(progress_mutex);
          progress(d, static_cast<int>(n));
        }
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      if (!failure) failure = std::current_exception();
      next = n;  // the other workers stop after their current class
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t)
    pool.emplace_back(work);
  work();
  for (auto& t : pool)
    t.join();
  if (failure) std::rethrow_exception(failure);
  result.renders = static_cast<int>(n) * o.renders_per_class;
  result.truncated_renders = truncated;
  return result;
}

}  // namespace tribors::tools
