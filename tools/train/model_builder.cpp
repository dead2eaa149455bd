#include "tools/train/model_builder.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "core/model/model_view.hpp"
#include "core/util/crc32.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/common/json_text.hpp"

namespace tribors::tools {

void AppendClassStatistics(const ClassStatistics& statistics, model::ModelData* data,
                           model::ViewClassRecord* vc) {
  using namespace model;
  ModelData& d = *data;
  vc->triplet_begin = static_cast<std::uint32_t>(d.triplets.size());
  vc->triplet_count = static_cast<std::uint32_t>(statistics.triplets.size());
  vc->edge_stat_begin = static_cast<std::uint32_t>(d.edge_stats.size());
  for (const TrainedTriplet& t : statistics.triplets) {
    TripletRecord rec{};
    for (int i = 0; i < 3; ++i)
      rec.edge[i] = t.edges[i];
    rec.rank = t.rank;
    for (int p = 0; p < kNumTripletParams; ++p) {
      rec.mu[p] = static_cast<float>(t.stats.mu[p]);
      rec.sigma[p] = static_cast<float>(t.stats.sigma[p]);
    }
    for (int p = 0; p < 5; ++p)
      rec.mu_abs[p] = static_cast<float>(t.stats.mu_abs[p]);
    rec.p_t = static_cast<float>(t.p_t);
    rec.distinctiveness = static_cast<float>(t.distinctiveness);
    d.triplets.push_back(rec);
  }
  const auto& rates = statistics.edge_rates;
  for (std::size_t e = 0; e < rates.size(); ++e)
    if (rates[e] > 0)
      d.edge_stats.push_back({static_cast<std::uint32_t>(e), static_cast<float>(rates[e])});
  vc->edge_stat_count = static_cast<std::uint32_t>(d.edge_stats.size()) - vc->edge_stat_begin;
}

model::ModelData BuildModelData(const Wireframe& w, const Camera& camera, const TrainOptions& o,
                                const TrainResult& r, const ModelProvenance& prov,
                                std::uint32_t symmetry) {
  using namespace model;
  ModelData d;
  ObjectRecord obj{};
  SetName(&obj, w.name.empty() ? "object" : w.name);
  obj.vertex_count = static_cast<std::uint32_t>(w.vertices.size());
  obj.edge_count = static_cast<std::uint32_t>(w.edges.size());
  obj.face_count = static_cast<std::uint32_t>(w.faces.size());
  obj.triangle_count = static_cast<std::uint32_t>(w.triangles.size());
  obj.symmetry = symmetry;
  for (const auto& v : w.vertices)
    d.vertices.push_back({v.x(), v.y(), v.z()});
  for (const auto& e : w.edges)
    d.edges.push_back({e.a, e.b, e.face0, e.face1});
  for (const auto& f : w.faces) {
    d.faces.push_back({static_cast<std::uint32_t>(d.face_vertices.size()),
                       static_cast<std::uint32_t>(f.vertices.size())});
    d.face_vertices.insert(d.face_vertices.end(), f.vertices.begin(), f.vertices.end());
  }
  for (const auto& t : w.triangles)
    d.triangles.push_back({{t.v[0], t.v[1], t.v[2]}, t.face});

  const Distortion& k = camera.distortion();
  const ViewRange& vr = o.range;
  d.camera = CameraRecord{static_cast<std::uint32_t>(camera.width()),
                          static_cast<std::uint32_t>(camera.height()),
                          camera.fx(),
                          camera.fy(),
                          camera.cx(),
                          camera.cy(),
                          k.k1,
                          k.k2,
                          k.p1,
                          k.p2,
                          k.k3,
                          vr.distance_min_m,
                          vr.distance_max_m,
                          vr.azimuth_min_deg,
                          vr.azimuth_max_deg,
                          vr.elevation_min_deg,
                          vr.elevation_max_deg,
                          vr.roll_min_deg,
                          vr.roll_max_deg};

  std::uint32_t classes = 0;
  for (const TrainedClass& tc : r.classes) {
    ViewClassRecord vc{};
    vc.object = 0;
    vc.view_count = static_cast<std::uint32_t>(tc.view_class.members.size());
    vc.prior = static_cast<float>(tc.view_class.prior);
    vc.spread_deg = static_cast<float>(tc.view_class.spread_deg);
    const Pose centre = ViewPose(vr.centre, vr.up, tc.centre);
    const Eigen::Vector3d rv = centre.rvec();
    for (int i = 0; i < 3; ++i) {
      vc.rvec[i] = rv[i];
      vc.t[i] = centre.t[i];
    }
    AppendClassStatistics(tc.statistics, &d, &vc);
    for (const ViewAngles& m : tc.members)
      d.view_members.push_back(
          {classes, static_cast<float>(m.azimuth_deg), static_cast<float>(m.elevation_deg), 0});
    // Verifier thresholds from what training renders showed.
    vc.accept_min_matched =
        static_cast<float>(std::max(3.0, std::floor(0.5 * tc.mean_matched_edges)));
    vc.accept_min_explained = static_cast<float>(std::clamp(0.5 * tc.mean_explained, 0.2, 0.8));
    vc.accept_max_residual_px =
        static_cast<float>(std::clamp(3.0 * tc.mean_match_distance_px, 1.0, 3.0));
    d.view_classes.push_back(vc);
    ++classes;
  }
  obj.view_class_count = classes;
  d.objects.push_back(obj);

  nlohmann::json meta;
  meta["tool"] = std::string("tribors ") + TRIBORS_VERSION;
  meta["format_version"] = kFormatVersion;
  meta["source"] = {
      {"path", prov.source_path}, {"crc32", prov.source_crc32}, {"bytes", prov.source_bytes}};
  meta["command_line"] = prov.command_line;
  meta["seed"] = o.seed;
  meta["threads"] = o.threads;
  meta["views"] = r.views;
  meta["renders"] = r.renders;
  meta["renders_per_class"] = o.renders_per_class;
  meta["view_spacing_deg"] = r.spacing_deg;
  meta["view_class_merge_distance"] = o.classes.merge_distance;
  meta["min_p_t"] = o.statistics.min_p_t;
  meta["max_triplets_per_class"] = o.statistics.max_triplets;
  meta["max_image_segments"] = o.max_image_segments;
  meta["up"] = {vr.up.x(), vr.up.y(), vr.up.z()};
  meta["centre"] = {vr.centre.x(), vr.centre.y(), vr.centre.z()};
  d.metadata = JsonText(meta);
  return d;
}

void WriteModelFile(const std::string& path, const model::ModelData& data) {
  const model::SerializedModel bytes = model::Serialize(data);
  // Read back as every reader will: a model the loader refuses is not written (train wrote
  // one with --azimuth 800:820, and detect, model info and the cell refused it).
  model::ModelView check;
  std::string why;
  if (!check.Open({bytes.data(), bytes.size_bytes}, &why))
    throw std::runtime_error(path + ": the model built fails its own checks (" + why +
                             "); nothing written");
  WriteFileWhole(path, bytes.data(), bytes.size_bytes, "model file");
}

void HashFile(const std::string& path, std::uint32_t* crc, std::uint64_t* bytes) {
  if (const std::string why = NotARegularFile(path); !why.empty())
    throw InputError(Where(path, 0, why));
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(Where(path, 0, "cannot read"));
  std::uint32_t c = 0;
  std::uint64_t n = 0;
  char buf[65536];
  while (f) {
    f.read(buf, sizeof(buf));
    const std::streamsize got = f.gcount();
    if (got <= 0) break;
    c = Crc32(buf, static_cast<std::size_t>(got), c);
    n += static_cast<std::uint64_t>(got);
  }
  *crc = c;
  *bytes = n;
}

}  // namespace tribors::tools
