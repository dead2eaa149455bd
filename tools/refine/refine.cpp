#include "tools/refine/refine.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <numeric>
#include <optional>

#include "core/model/model_wireframe.hpp"
#include "core/util/crc32.hpp"
#include "tools/common/error.hpp"
#include "tools/common/json_text.hpp"
#include "tools/eval/pose_eval.hpp"
#include "tools/train/model_builder.hpp"
#include "tools/train/trainer.hpp"

namespace tribors::tools {
namespace {

constexpr double kPi = std::numbers::pi;

std::string Hex(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", v);
  return buf;
}

std::string LogName(const std::vector<std::string>& paths, std::size_t i) {
  return i < paths.size() ? paths[i] : "log " + std::to_string(i);
}

/// A mean back into its parameter's canonical range (as ParameterStatistics leaves it).
double Canonical(int p, double mu) {
  if (p == kGamma2 || p == kGamma3) {
    while (mu > 0)
      mu -= kPi;
    while (mu <= -kPi)
      mu += kPi;
  } else if (p == kTheta2 || p == kTheta3) {
    while (mu < 0)
      mu += 2 * kPi;
    while (mu >= 2 * kPi)
      mu -= 2 * kPi;
  }
  return mu;
}

/// The synthetic class as statistics (float records widened to double).
ClassStatistics FromRecords(const model::ModelView& v, const model::ViewClassRecord& vc,
                            int num_edges) {
  ClassStatistics s;
  s.edge_rates.assign(static_cast<std::size_t>(num_edges), 0.0);
  for (std::uint32_t j = 0; j < vc.edge_stat_count; ++j) {
    const model::EdgeStatRecord& e = v.edge_stats()[vc.edge_stat_begin + j];
    s.edge_rates[e.edge] = e.detection_rate;
  }
  for (std::uint32_t j = 0; j < vc.triplet_count; ++j) {
    const model::TripletRecord& r = v.triplets()[vc.triplet_begin + j];
    TrainedTriplet t;
    for (int i = 0; i < 3; ++i)
      t.edges[i] = r.edge[i];
    for (int p = 0; p < kNumTripletParams; ++p) {
      t.stats.mu[p] = r.mu[p];
      t.stats.sigma[p] = r.sigma[p];
    }
    for (int p = 0; p < 5; ++p)
      t.stats.mu_abs[p] = r.mu_abs[p];
    t.stats.mu_l1 = t.stats.mu_abs[0];
    t.p_t = r.p_t;
    t.distinctiveness = r.distinctiveness;
    t.rank = r.rank;
    s.triplets.push_back(t);
  }
  return s;
}

std::array<std::uint32_t, 3> SortedEdges(const TrainedTriplet& t) {
  std::array<std::uint32_t, 3> e = t.edges;
  std::sort(e.begin(), e.end());
  return e;
}

/// RefineOptions::blend between the synthetic (weight w) and the real statistics of one class.
ClassStatistics Blend(const ClassStatistics& synthetic, const ClassStatistics& real, double w,
                      int max_triplets) {
  ClassStatistics out = real;
  for (std::size_t e = 0; e < out.edge_rates.size(); ++e)
    out.edge_rates[e] = w * synthetic.edge_rates[e] + (1 - w) * real.edge_rates[e];
  std::map<std::array<std::uint32_t, 3>, const TrainedTriplet*> real_by_edges;
  for (const TrainedTriplet& t : real.triplets)
    real_by_edges[SortedEdges(t)] = &t;
  std::vector<TrainedTriplet> merged;
  for (const TrainedTriplet& s : synthetic.triplets) {
    const auto it = real_by_edges.find(SortedEdges(s));
    if (it == real_by_edges.end()) {
      TrainedTriplet t = s;
      t.p_t = w * s.p_t;
      if (t.p_t > 0) merged.push_back(t);
      continue;
    }
    const TrainedTriplet& r = *it->second;
    real_by_edges.erase(it);
    TrainedTriplet t;
    if (s.edges == r.edges) {
      t.edges = s.edges;
      for (int p = 0; p < kNumTripletParams; ++p) {
        t.stats.mu[p] = Canonical(
            p, s.stats.mu[p] + (1 - w) * ParamDifference(p, r.stats.mu[p], s.stats.mu[p]));
        t.stats.sigma[p] = w * s.stats.sigma[p] + (1 - w) * r.stats.sigma[p];
      }
      for (int p = 0; p < 5; ++p)
        t.stats.mu_abs[p] = w * s.stats.mu_abs[p] + (1 - w) * r.stats.mu_abs[p];
      t.stats.mu_l1 = t.stats.mu_abs[0];
      t.distinctiveness = w * s.distinctiveness + (1 - w) * r.distinctiveness;
    } else {
      // Another base line: the parameters do not compare; the heavier side's are kept.
      t = w >= 0.5 ? s : r;
    }
    t.p_t = w * s.p_t + (1 - w) * r.p_t;
    merged.push_back(t);
  }
  for (const TrainedTriplet& r : real.triplets) {
    if (!real_by_edges.contains(SortedEdges(r))) continue;  // merged above
    TrainedTriplet t = r;
    t.p_t = (1 - w) * r.p_t;
    if (t.p_t > 0) merged.push_back(t);
  }
  RankTriplets(&merged, max_triplets);
  out.triplets = std::move(merged);
  return out;
}

/// A logged frame as training's observations: the longest `max_segments` segments (in their
/// logged order) and the matches to them.
ImageObservations Observations(const FeatureFrame& f, int max_segments) {
  ImageObservations obs;
  const std::size_t n = f.segments.size();
  const std::size_t keep = std::min(n, static_cast<std::size_t>(std::max(0, max_segments)));
  if (keep == n) {
    obs.segments = f.segments;
    for (const auto& m : f.matches)
      obs.matches.push_back({m.edge, m.segment});
    return obs;
  }
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  auto length = [&](std::size_t i) {
    const Line2& l = f.segments[i];
    return std::hypot(l.x2 - l.x1, l.y2 - l.y1);
  };
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return length(a) > length(b); });
  order.resize(keep);
  std::sort(order.begin(), order.end());
  std::vector<std::int64_t> index(n, -1);
  for (std::size_t k = 0; k < keep; ++k) {
    index[order[k]] = static_cast<std::int64_t>(k);
    obs.segments.push_back(f.segments[order[k]]);
  }
  for (const auto& m : f.matches)
    if (index[m.segment] >= 0)
      obs.matches.push_back({m.edge, static_cast<std::uint32_t>(index[m.segment])});
  return obs;
}

/// Where a logged frame's observations belong. A verified match names the view class whose
/// triplet led to it, but for a symmetric object (the cube: 24 rotations) that may be any of the
/// classes that see a symmetric copy of the view. Training's classes are regions of viewing
/// directions, so a real frame goes to the class whose centre direction is nearest its pose's,
/// modulo the object's symmetry, with its edge ids relabelled by the symmetry that takes it there
/// (the image shows edge T(e) of the relabelled pose where it showed edge e).
class ClassAssigner {
 public:
  explicit ClassAssigner(const model::ModelView& v) {
    for (std::size_t o = 0; o < v.objects().size(); ++o) {
      Object ob;
      const Wireframe w = model::ToWireframe(v, o);
      ob.centre = 0.5 * (w.BoundsMin() + w.BoundsMax());
      const double tol = 1e-6 * std::max(1e-9, (w.BoundsMax() - w.BoundsMin()).norm());
      std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> edge_of;
      for (std::size_t e = 0; e < w.edges.size(); ++e)
        edge_of[std::minmax(w.edges[e].a, w.edges[e].b)] = static_cast<std::uint32_t>(e);
      const Symmetry sym = v.objects()[o].symmetry == 1 ? Symmetry::kCube : Symmetry::kNone;
      for (const Eigen::Matrix3d& S : SymmetryRotations(sym)) {
        std::vector<std::uint32_t> vmap(w.vertices.size());
        bool ok = true;
        for (std::size_t i = 0; i < w.vertices.size() && ok; ++i) {
          const Eigen::Vector3d y = S * (w.vertices[i] - ob.centre) + ob.centre;
          ok = false;
          for (std::size_t j = 0; j < w.vertices.size() && !ok; ++j)
            if ((w.vertices[j] - y).norm() <= tol) {
              vmap[i] = static_cast<std::uint32_t>(j);
              ok = true;
            }
        }
        std::vector<std::uint32_t> emap(w.edges.size());
        for (std::size_t e = 0; e < w.edges.size() && ok; ++e) {
          const auto it = edge_of.find(std::minmax(vmap[w.edges[e].a], vmap[w.edges[e].b]));
          ok = it != edge_of.end();
          if (ok) emap[e] = it->second;
        }
        if (!ok) continue;  // the mesh is not exactly symmetric under S: not used
        ob.rotations.push_back(S);
        ob.edge_maps.push_back(std::move(emap));
      }
      const model::ObjectRecord& rec = v.objects()[o];
      for (std::uint32_t c = 0; c < rec.view_class_count; ++c) {
        const model::ViewClassRecord& vc = v.view_classes()[rec.view_class_begin + c];
        const Pose centre_pose =
            Pose::FromRvecT({vc.rvec[0], vc.rvec[1], vc.rvec[2]}, {vc.t[0], vc.t[1], vc.t[2]});
        ob.class_dirs.push_back(ViewDirection(centre_pose, ob.centre));
      }
      objects_.push_back(std::move(ob));
    }
  }

  /// The frame in the nearest class (local index) with relabelled edges and pose; true when that
  /// differs from the logged class.
  bool Assign(FeatureFrame* f) const {
    const Object& ob = objects_[f->object];
    if (ob.class_dirs.empty() || ob.rotations.empty()) return false;
    const Eigen::Vector3d d = ViewDirection(f->camera_from_model, ob.centre);
    // Per class, the symmetry that brings the view nearest its centre.
    double best = -2, logged = -2;
    std::size_t best_s = 0, best_c = f->view_class, logged_s = 0;
    for (std::size_t k = 0; k < ob.rotations.size(); ++k) {
      const Eigen::Vector3d ds = ob.rotations[k] * d;  // the view of the relabelled pose
      for (std::size_t c = 0; c < ob.class_dirs.size(); ++c) {
        const double dot = ob.class_dirs[c].dot(ds);
        if (dot > best + 1e-12) {
          best = dot;
          best_s = k;
          best_c = c;
        }
        if (c == f->view_class && dot > logged + 1e-12) {
          logged = dot;
          logged_s = k;
        }
      }
    }
    constexpr double kTieDeg = 1.0;  // as `tribors eval --triplet-rates` counts nearest classes
    const auto angle = [](double dot) {
      return std::acos(std::clamp(dot, -1.0, 1.0)) * 180.0 / std::numbers::pi;
    };
    if (logged > -2 && angle(logged) <= angle(best) + kTieDeg) {
      best_s = logged_s;
      best_c = f->view_class;
    }
    const Eigen::Matrix3d& S = ob.rotations[best_s];
    // Pose of the relabelled model: P o T^-1 with T(x) = S (x - c) + c.
    const Pose& p = f->camera_from_model;
    Pose q;
    q.R = p.R * S.transpose();
    q.t = p.t + p.R * (ob.centre - S.transpose() * ob.centre);
    f->camera_from_model = q;
    for (auto& m : f->matches)
      m.edge = ob.edge_maps[best_s][m.edge];
    const bool moved = best_c != f->view_class;
    f->view_class = static_cast<std::uint32_t>(best_c);
    return moved;
  }

 private:
  struct Object {
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    std::vector<Eigen::Matrix3d> rotations;             // the symmetries the mesh has exactly
    std::vector<std::vector<std::uint32_t>> edge_maps;  // per rotation: edge e -> T(e)
    std::vector<Eigen::Vector3d> class_dirs;            // per local class: centre direction
  };
  std::vector<Object> objects_;
};

int TrainedSegments(const model::ModelView& v, int requested) {
  if (requested > 0) return requested;
  const nlohmann::json meta = nlohmann::json::parse(v.metadata(), nullptr, false);
  if (meta.is_object() && meta.contains("max_image_segments") &&
      meta["max_image_segments"].is_number_integer()) {
    const int n = meta["max_image_segments"].get<int>();
    if (n > 0) return n;
  }
  return TrainOptions{}.max_image_segments;
}

}  // namespace

model::ModelData RefineModel(const model::ModelView& synthetic, const std::vector<FeatureLog>& logs,
                             const std::vector<std::string>& log_paths,
                             const std::string& synthetic_path, const RefineOptions& options,
                             RefineReport* report_out) {
  if (!(options.blend >= 0 && options.blend <= 1))
    throw InputError("refine: blend " + std::to_string(options.blend) + " is not in [0, 1]");
  const model::ModelView& v = synthetic;
  const std::uint32_t model_crc = Crc32(&v.header(), v.header().file_size);
  const auto& objects = v.objects();

  // Every frame, checked, by global view class: the class it was matched with or, with
  // nearest_class, a relabelled copy in the class nearest its pose (ClassAssigner).
  std::vector<std::vector<const FeatureFrame*>> by_class(v.view_classes().size());
  std::optional<ClassAssigner> assigner;
  std::vector<FeatureFrame> assigned;
  if (options.nearest_class) {
    assigner.emplace(v);
    std::size_t total_frames = 0;
    for (const FeatureLog& log : logs)
      total_frames += log.frames.size();
    assigned.reserve(total_frames);  // no reallocation: by_class points into it
  }
  int frames = 0, reassigned = 0;
  for (std::size_t li = 0; li < logs.size(); ++li) {
    const FeatureLog& log = logs[li];
    const std::string name = LogName(log_paths, li);
    if (log.info.model_crc != model_crc)
      throw InputError(name + ": made with a model of CRC " + Hex(log.info.model_crc) + ", but " +
                       synthetic_path + " has CRC " + Hex(model_crc) +
                       " (refine the model the frames were matched with)");
    const auto& cam = v.camera();
    if ((log.info.image_width != 0 || log.info.image_height != 0) &&
        (log.info.image_width != static_cast<int>(cam.width) ||
         log.info.image_height != static_cast<int>(cam.height)))
      throw InputError(name + ": frames of " + std::to_string(log.info.image_width) + "x" +
                       std::to_string(log.info.image_height) + " px, the model's camera is " +
                       std::to_string(cam.width) + "x" + std::to_string(cam.height));
    for (std::size_t fi = 0; fi < log.frames.size(); ++fi) {
      const FeatureFrame& f = log.frames[fi];
      auto bad = [&](const std::string& what) {
        throw InputError(name + ": record " + std::to_string(fi) + " (" + f.image + "): " + what);
      };
      if (f.object >= objects.size())
        bad("object " + std::to_string(f.object) + " out of range (the model has " +
            std::to_string(objects.size()) + ")");
      const model::ObjectRecord& o = objects[f.object];
      if (f.view_class >= o.view_class_count)
        bad("view class " + std::to_string(f.view_class) + " out of range (object " +
            std::string(v.ObjectName(f.object)) + " has " + std::to_string(o.view_class_count) +
            ")");
      for (const auto& m : f.matches) {
        if (m.edge >= o.edge_count)
          bad("edge " + std::to_string(m.edge) + " out of range (object " +
              std::string(v.ObjectName(f.object)) + " has " + std::to_string(o.edge_count) +
              " edges)");
        if (m.segment >= f.segments.size())
          bad("segment " + std::to_string(m.segment) + " out of range (" +
              std::to_string(f.segments.size()) + " segments)");
      }
      const FeatureFrame* g = &f;
      if (assigner) {
        assigned.push_back(f);
        reassigned += assigner->Assign(&assigned.back());
        g = &assigned.back();
      }
      by_class[o.view_class_begin + g->view_class].push_back(g);
      ++frames;
    }
  }

  RefineReport report;
  report.frames = frames;
  report.frames_reassigned = reassigned;
  report.triplets_before = static_cast<int>(v.triplets().size());
  const int max_segments = TrainedSegments(v, options.max_image_segments);
  const double w = options.blend;

  model::ModelData out = model::ToModelData(v);
  out.triplets.clear();
  out.edge_stats.clear();
  for (std::size_t ci = 0; ci < out.view_classes.size(); ++ci) {
    model::ViewClassRecord& vc = out.view_classes[ci];
    const model::ViewClassRecord& old = v.view_classes()[ci];
    const int num_edges = static_cast<int>(objects[vc.object].edge_count);
    const int n = static_cast<int>(by_class[ci].size());
    report.frames_per_class.push_back(n);
    bool refined = false;
    if (n >= options.min_frames_per_class && n > 0) {
      std::vector<ImageObservations> images;
      images.reserve(by_class[ci].size());
      for (const FeatureFrame* f : by_class[ci])
        images.push_back(Observations(*f, max_segments));
      const ClassStatistics real = BuildClassStatistics(images, num_edges, options.statistics);
      if (real.triplets.empty()) {
        report.notes.push_back("object " + std::string(v.ObjectName(vc.object)) + " class " +
                               std::to_string(ci - objects[vc.object].view_class_begin) + ": " +
                               std::to_string(n) +
                               " real frames kept no triplet; the synthetic model stays");
      } else if (w < 1) {
        AppendClassStatistics(w == 0 ? real
                                     : Blend(FromRecords(v, old, num_edges), real, w,
                                             options.statistics.max_triplets),
                              &out, &vc);
        refined = true;
      } else {
        refined = true;  // blend 1: the synthetic records, unchanged (below)
      }
    }
    if (refined)
      ++report.classes_refined;
    else
      ++report.classes_kept;
    if (!refined || w >= 1) {
      vc.triplet_begin = static_cast<std::uint32_t>(out.triplets.size());
      vc.edge_stat_begin = static_cast<std::uint32_t>(out.edge_stats.size());
      out.triplets.insert(out.triplets.end(), v.triplets().begin() + old.triplet_begin,
                          v.triplets().begin() + old.triplet_begin + old.triplet_count);
      out.edge_stats.insert(out.edge_stats.end(), v.edge_stats().begin() + old.edge_stat_begin,
                            v.edge_stats().begin() + old.edge_stat_begin + old.edge_stat_count);
    }
  }
  report.triplets_after = static_cast<int>(out.triplets.size());

  nlohmann::json meta = nlohmann::json::parse(v.metadata(), nullptr, false);
  if (!meta.is_object()) {
    nlohmann::json wrapped = nlohmann::json::object();
    if (!v.metadata().empty()) wrapped["synthetic_metadata"] = std::string(v.metadata());
    meta = wrapped;
  }
  nlohmann::json refined;
  refined["tool"] = std::string("tribors ") + TRIBORS_VERSION;
  refined["source_model"] = synthetic_path;
  refined["source_crc"] = model_crc;
  refined["source_bytes"] = v.header().file_size;
  refined["logs"] = log_paths;
  refined["frames"] = report.frames;
  refined["frames_per_class"] = report.frames_per_class;
  refined["nearest_class"] = options.nearest_class;
  refined["frames_reassigned"] = report.frames_reassigned;
  refined["blend"] = w;
  refined["min_frames_per_class"] = options.min_frames_per_class;
  refined["max_image_segments"] = max_segments;
  refined["classes_refined"] = report.classes_refined;
  refined["classes_kept"] = report.classes_kept;
  refined["triplets_before"] = report.triplets_before;
  refined["triplets_after"] = report.triplets_after;
  if (!options.command_line.empty()) refined["command_line"] = options.command_line;
  if (meta.contains("refined")) refined["previous"] = meta["refined"];  // a refined model refined
  meta["refined"] = refined;
  out.metadata = JsonText(meta);

  if (report_out) *report_out = std::move(report);
  return out;
}

}  // namespace tribors::tools
