// `tribors refine` (tools/refine/refine.hpp): real probability models from feature logs. The
// "real" frames are renders with known poses under a site setting that training did not use,
// observed exactly as training observes its renders (RenderObserver), so the tests know what
// the refined statistics must be. The logs are built in memory (FeatureLog), independent of the
// .trfl writer.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <nlohmann/json.hpp>
#include <numbers>

#include "core/model/model_view.hpp"
#include "core/model/model_writer.hpp"
#include "core/recognizer.hpp"
#include "core/util/crc32.hpp"
#include "tests/support/cube_model.hpp"
#include "tools/common/error.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/loaded_file.hpp"
#include "tools/common/steady_clock.hpp"
#include "tools/eval/pose_eval.hpp"
#include "tools/refine/refine.hpp"
#include "tools/render/random.hpp"
#include "tools/train/model_builder.hpp"
#include "tools/train/trainer.hpp"

namespace tribors::tools {
namespace {

// The synthetic model: the cube over the full sphere, 0.4..0.65 m (TrainCubeModel).
constexpr int kViews = 60;
constexpr int kRendersPerClass = 8;
// The site.
constexpr int kRefinedClasses = 4;       ///< classes 0..3 get logged frames; the others none
constexpr int kFramesPerClass = 18;      ///< logged frames per refined class (the paper's 18)
constexpr int kHeldOut = 6;              ///< held-out site renders per refined class
constexpr double kTypicalSpreadDeg = 8;  ///< typical directions: +-4 deg around the class centre
constexpr int kTrialK = 4;               ///< the paper: the 4 best image triplets per triplet
constexpr double kCorrectPx = 5.0;       ///< pose criterion (tribors eval's default)

/// The site's lighting: one directional light fixed in the model frame, between the +x and +y
/// faces and a little above, and little ambient light. The faces facing away from it are all
/// nearly black, so the creases between them vanish, as do creases between two equally lit
/// faces; training's randomized lights seldom show that. Plain faces, light clutter.
SceneParams SiteScene(Rng& rng) {
  SceneParams s;
  s.seed = rng.Next();
  Light sun;
  sun.kind = Light::Kind::kDirectional;
  sun.frame = Light::Frame::kModel;
  sun.direction = {1.0, 1.0, 0.3};
  sun.intensity = 0.9;
  s.lights = {sun};
  s.ambient = 0.1;
  s.albedo = 0.7;
  s.albedo_variation = 0.03;
  s.specular = 0;
  s.texture = false;
  s.clutter = true;
  s.clutter_items = 20;
  s.background = 0.3;
  s.blur_sigma_px = 0.8;
  s.noise_sigma = 2.0;
  s.noise_gain = 0.02;
  return s;
}

struct SiteRender {
  std::size_t view_class = 0;
  Pose pose;
  SceneParams scene;
  ImageObservations obs;  ///< as training observes a render
};

/// Site renders under SiteScene: logged frames and held-out renders for classes
/// 0..kRefinedClasses-1.
struct SiteData {
  FeatureLog log;
  std::vector<SiteRender> held_out;
};

struct Fixture {
  test::CubeModel m;
  model::ModelView view;
  ViewClasses classes;
  SiteData typical;  ///< the site's lighting and typical directions (near each class centre)
  SiteData wide;     ///< the site's lighting over the whole class (training's directions)
};

Fixture* g_fixture = nullptr;

/// `n` renders of class `c` under the site lighting, at directions drawn as training draws them
/// (RandomPoseInClass) from the whole class or, when `spread_deg` > 0, from a cone of that width
/// around the class centre; `salt` separates logged frames from held-out renders.
std::vector<SiteRender> SiteRenders(RenderObserver& observer, const Fixture& f, std::size_t c,
                                    int n, double spread_deg, std::uint64_t salt) {
  ViewClasses classes = f.classes;
  ViewClass cls = f.classes.classes[c];
  if (spread_deg > 0) {
    cls.members = {cls.centre};
    classes.spacing_deg = spread_deg;  // RandomPoseInClass jitters by half the spacing
  }
  std::vector<SiteRender> out;
  for (int i = 0; i < n; ++i) {
    Rng rng(MixSeed(MixSeed(0x517E + salt, c), static_cast<std::uint64_t>(i)));
    SiteRender r;
    r.view_class = c;
    r.pose = RandomPoseInClass(classes, cls, f.m.options.range, f.m.camera,
                               observer.renderer().model_radius(), rng);
    r.scene = SiteScene(rng);
    r.obs = observer.Observe(r.pose, r.scene);
    out.push_back(std::move(r));
  }
  return out;
}

SiteData MakeSite(RenderObserver& observer, const Fixture& f, double spread_deg,
                  std::uint64_t salt) {
  SiteData d;
  d.log.info.model_crc = Crc32(f.m.bytes.data(), f.m.bytes.size_bytes);
  d.log.info.model_bytes = f.m.bytes.size_bytes;
  d.log.info.model_name = "cube.trbm";
  d.log.info.image_width = f.m.camera.width();
  d.log.info.image_height = f.m.camera.height();
  for (std::size_t c = 0; c < static_cast<std::size_t>(kRefinedClasses); ++c) {
    for (SiteRender& r : SiteRenders(observer, f, c, kFramesPerClass, spread_deg, salt)) {
      FeatureFrame fr;
      fr.image = "site/class" + std::to_string(c) + "/" + std::to_string(d.log.frames.size());
      fr.frame_id = d.log.frames.size();
      fr.object = 0;
      fr.view_class = static_cast<std::uint32_t>(c);
      fr.camera_from_model = r.pose;
      fr.score = 0.9f;
      fr.segments = r.obs.segments;
      for (const auto& mt : r.obs.matches)
        fr.matches.push_back({mt.edge, mt.segment});
      d.log.frames.push_back(std::move(fr));
    }
    for (SiteRender& r : SiteRenders(observer, f, c, kHeldOut, spread_deg, salt + 1))
      d.held_out.push_back(std::move(r));
  }
  return d;
}

class Refine : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (g_fixture) return;
    auto* f = new Fixture;
    const auto t0 = std::chrono::steady_clock::now();
    f->m = test::TrainCubeModel(0.65, kViews, kRendersPerClass);
    const auto t1 = std::chrono::steady_clock::now();
    std::string error;
    ASSERT_TRUE(f->view.Open({f->m.bytes.data(), f->m.bytes.size_bytes}, &error)) << error;
    // The trainer's view classes, recomputed (deterministic): class c of the model is class c.
    f->classes =
        ComputeViewClasses(f->m.cube, f->m.camera, f->m.options.range, f->m.options.classes);
    ASSERT_EQ(f->classes.classes.size(), f->view.view_classes().size());
    ASSERT_GT(f->classes.classes.size(), static_cast<std::size_t>(kRefinedClasses));
    RenderObserver observer(f->m.cube, f->m.camera, f->m.options);
    f->typical = MakeSite(observer, *f, kTypicalSpreadDeg, 10);
    f->wide = MakeSite(observer, *f, 0, 20);
    const auto t2 = std::chrono::steady_clock::now();
    std::printf(
        "synthetic model: %zu classes, %zu triplets, trained in %.1f s; 2 x (%zu site frames + "
        "%zu held-out renders) in %.1f s\n",
        f->view.view_classes().size(), f->view.triplets().size(),
        std::chrono::duration<double>(t1 - t0).count(), f->typical.log.frames.size(),
        f->typical.held_out.size(), std::chrono::duration<double>(t2 - t1).count());
    g_fixture = f;
  }

  static const Fixture& fx() { return *g_fixture; }
  static const FeatureLog& log() { return g_fixture->typical.log; }

  /// The observations of the logged frames of global class `c`.
  static std::vector<ImageObservations> FramesOf(const FeatureLog& log, std::size_t c) {
    std::vector<ImageObservations> out;
    for (const FeatureFrame& f : log.frames)
      if (f.view_class == c) {
        ImageObservations o;
        o.segments = f.segments;
        for (const auto& mt : f.matches)
          o.matches.push_back({mt.edge, mt.segment});
        out.push_back(std::move(o));
      }
    return out;
  }

  static model::ModelData RefineWith(const RefineOptions& o, RefineReport* r = nullptr,
                                     const FeatureLog* other = nullptr) {
    return RefineModel(fx().view, {other ? *other : log()}, {"site.trfl"}, "cube.trbm", o, r);
  }
};

template <typename T>
bool BytesEqual(std::span<const T> a, std::span<const T> b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size_bytes()) == 0);
}
template <typename T>
bool BytesEqual(const std::vector<T>& a, std::span<const T> b) {
  return BytesEqual(std::span<const T>(a), b);
}

std::span<const model::TripletRecord> ClassTriplets(std::span<const model::TripletRecord> all,
                                                    const model::ViewClassRecord& vc) {
  return all.subspan(vc.triplet_begin, vc.triplet_count);
}
std::span<const model::EdgeStatRecord> ClassEdgeStats(std::span<const model::EdgeStatRecord> all,
                                                      const model::ViewClassRecord& vc) {
  return all.subspan(vc.edge_stat_begin, vc.edge_stat_count);
}

/// Opens serialized bytes; the refined model must pass the loader's checks.
struct Opened {
  model::SerializedModel bytes;
  model::ModelView view;
};
std::unique_ptr<Opened> Open(const model::ModelData& d) {
  auto o = std::make_unique<Opened>();
  o->bytes = model::Serialize(d);
  std::string error;
  EXPECT_TRUE(o->view.Open({o->bytes.data(), o->bytes.size_bytes}, &error)) << error;
  return o;
}

TEST_F(Refine, ToModelDataReproducesATrainedModelFile) {
  const std::string path = test::TempDir() + "/synthetic.trbm";
  WriteModelFile(path, model::ToModelData(fx().view));
  const LoadedFile file(path);
  ASSERT_EQ(file.bytes().size(), fx().m.bytes.size_bytes);
  EXPECT_EQ(std::memcmp(file.bytes().data(), fx().m.bytes.data(), file.bytes().size()), 0);
  std::uint32_t crc = 0;
  std::uint64_t bytes = 0;
  HashFile(path, &crc, &bytes);
  EXPECT_EQ(crc, log().info.model_crc);  // what RefineModel compares the logs with
}

TEST_F(Refine, BlendOneKeepsTheSyntheticStatisticsExactly) {
  RefineOptions o;
  o.blend = 1;
  RefineReport r;
  const auto refined = Open(RefineWith(o, &r));
  const model::ModelView& v = refined->view;
  const model::ModelView& s = fx().view;
  EXPECT_EQ(r.classes_refined, kRefinedClasses);
  EXPECT_TRUE(BytesEqual(v.triplets(), s.triplets()));
  EXPECT_TRUE(BytesEqual(v.edge_stats(), s.edge_stats()));
  EXPECT_TRUE(BytesEqual(v.view_classes(), s.view_classes()));
  EXPECT_TRUE(BytesEqual(v.edges(), s.edges()));
  EXPECT_TRUE(BytesEqual(v.view_members(), s.view_members()));
  EXPECT_EQ(r.triplets_before, r.triplets_after);
}

TEST_F(Refine, BlendZeroIsTrainingStatisticsOfTheFramesAndOtherClassesStay) {
  RefineReport r;
  const auto refined = Open(RefineWith({}, &r));
  const model::ModelView& v = refined->view;
  const model::ModelView& s = fx().view;
  ASSERT_EQ(v.view_classes().size(), s.view_classes().size());
  EXPECT_EQ(r.frames, kRefinedClasses * kFramesPerClass);
  EXPECT_EQ(r.classes_refined, kRefinedClasses);
  EXPECT_EQ(r.classes_kept, static_cast<int>(s.view_classes().size()) - kRefinedClasses);
  ASSERT_EQ(r.frames_per_class.size(), s.view_classes().size());
  int before = 0, after = 0;
  for (std::size_t c = 0; c < v.view_classes().size(); ++c) {
    const auto& vc = v.view_classes()[c];
    const auto& sc = s.view_classes()[c];
    // Everything but the two ranges is the synthetic class.
    model::ViewClassRecord a = vc, b = sc;
    a.triplet_begin = b.triplet_begin = a.triplet_count = b.triplet_count = 0;
    a.edge_stat_begin = b.edge_stat_begin = a.edge_stat_count = b.edge_stat_count = 0;
    EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0) << "class " << c;
    if (c < static_cast<std::size_t>(kRefinedClasses)) {
      EXPECT_EQ(r.frames_per_class[c], kFramesPerClass);
      const ClassStatistics expected =
          BuildClassStatistics(FramesOf(log(), c), 12, StatisticsOptions{});
      ASSERT_FALSE(expected.triplets.empty());
      model::ModelData scratch;
      model::ViewClassRecord range{};
      AppendClassStatistics(expected, &scratch, &range);
      EXPECT_TRUE(BytesEqual(scratch.triplets, ClassTriplets(v.triplets(), vc))) << "class " << c;
      EXPECT_TRUE(BytesEqual(scratch.edge_stats, ClassEdgeStats(v.edge_stats(), vc)))
          << "class " << c;
      std::printf("class %zu: %u synthetic -> %u real triplets\n", c, sc.triplet_count,
                  vc.triplet_count);
      before += static_cast<int>(sc.triplet_count);
      after += static_cast<int>(vc.triplet_count);
    } else {
      EXPECT_EQ(r.frames_per_class[c], 0);
      EXPECT_TRUE(BytesEqual(ClassTriplets(v.triplets(), vc), ClassTriplets(s.triplets(), sc)))
          << "class " << c;
      EXPECT_TRUE(
          BytesEqual(ClassEdgeStats(v.edge_stats(), vc), ClassEdgeStats(s.edge_stats(), sc)))
          << "class " << c;
    }
  }
  EXPECT_EQ(r.triplets_before, static_cast<int>(s.triplets().size()));
  EXPECT_EQ(r.triplets_after, static_cast<int>(v.triplets().size()));
  EXPECT_EQ(r.triplets_after - r.triplets_before, after - before);
  // Geometry, camera and view members are copied.
  EXPECT_TRUE(BytesEqual(v.vertices(), s.vertices()));
  EXPECT_TRUE(BytesEqual(v.edges(), s.edges()));
  EXPECT_TRUE(BytesEqual(v.faces(), s.faces()));
  EXPECT_TRUE(BytesEqual(v.triangles(), s.triangles()));
  EXPECT_TRUE(BytesEqual(v.objects(), s.objects()));
  EXPECT_TRUE(BytesEqual(v.view_members(), s.view_members()));
  EXPECT_EQ(std::memcmp(&v.camera(), &s.camera(), sizeof(model::CameraRecord)), 0);

  // A recognizer takes the refined model.
  SteadyClock clock;
  Recognizer rec(v, fx().m.camera, {}, {}, clock);
  EXPECT_TRUE(rec.ok()) << rec.error();
}

TEST_F(Refine, ClassesWithTooFewFramesKeepTheirSyntheticModel) {
  RefineOptions o;
  o.min_frames_per_class = kFramesPerClass + 1;
  RefineReport r;
  const auto refined = Open(RefineWith(o, &r));
  EXPECT_EQ(r.classes_refined, 0);
  EXPECT_EQ(r.classes_kept, static_cast<int>(fx().view.view_classes().size()));
  EXPECT_EQ(r.frames_per_class[0], kFramesPerClass);
  EXPECT_TRUE(BytesEqual(refined->view.triplets(), fx().view.triplets()));
  EXPECT_TRUE(BytesEqual(refined->view.edge_stats(), fx().view.edge_stats()));
  EXPECT_TRUE(BytesEqual(refined->view.view_classes(), fx().view.view_classes()));
}

TEST_F(Refine, BlendMixesTripletsOfBothModels) {
  RefineOptions o;
  o.blend = 0.5;
  const auto half = Open(RefineWith(o));
  const auto real = Open(RefineWith({}));
  const model::ModelView& s = fx().view;
  int both = 0, reordered = 0, synthetic_only = 0;
  for (std::size_t c = 0; c < static_cast<std::size_t>(kRefinedClasses); ++c) {
    const auto h = ClassTriplets(half->view.triplets(), half->view.view_classes()[c]);
    const auto rl = ClassTriplets(real->view.triplets(), real->view.view_classes()[c]);
    const auto sy = ClassTriplets(s.triplets(), s.view_classes()[c]);
    for (std::size_t j = 0; j < h.size(); ++j) {
      EXPECT_EQ(h[j].rank, j);
      if (j > 0) {
        EXPECT_GE(h[j - 1].p_t / (1 + h[j - 1].distinctiveness),
                  h[j].p_t / (1 + h[j].distinctiveness) * (1 - 1e-6f));
      }
    }
    auto same = [](const std::uint32_t* a, const std::uint32_t* b, bool ordered) {
      if (ordered) return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
      std::array<std::uint32_t, 3> x{a[0], a[1], a[2]}, y{b[0], b[1], b[2]};
      std::sort(x.begin(), x.end());
      std::sort(y.begin(), y.end());
      return x == y;
    };
    auto find = [&](std::span<const model::TripletRecord> in, const std::uint32_t* e,
                    bool ordered) {
      for (const auto& t : in)
        if (same(t.edge, e, ordered)) return &t;
      return static_cast<const model::TripletRecord*>(nullptr);
    };
    for (const auto& t : sy) {
      const auto* hr = find(h, t.edge, false);
      if (!hr) continue;  // capped at max_triplets
      const auto* rr = find(rl, t.edge, false);
      if (!rr) {
        ++synthetic_only;
        EXPECT_NEAR(hr->p_t, 0.5f * t.p_t, 1e-6f);
        EXPECT_EQ(std::memcmp(hr->mu, t.mu, sizeof t.mu), 0);
        continue;
      }
      EXPECT_NEAR(hr->p_t, 0.5f * (t.p_t + rr->p_t), 1e-6f);
      if (!same(t.edge, rr->edge, true)) {
        // Another base line in the real model: the synthetic parameters (weight 0.5) stay.
        ++reordered;
        EXPECT_TRUE(same(hr->edge, t.edge, true));
        EXPECT_EQ(std::memcmp(hr->mu, t.mu, sizeof t.mu), 0);
        continue;
      }
      ++both;
      EXPECT_NEAR(hr->sigma[0], 0.5f * (t.sigma[0] + rr->sigma[0]), 1e-6f);
      EXPECT_NEAR(hr->mu_abs[0], 0.5f * (t.mu_abs[0] + rr->mu_abs[0]), 1e-3f);
      EXPECT_NEAR(hr->distinctiveness, 0.5f * (t.distinctiveness + rr->distinctiveness), 1e-3f);
      for (int p = 0; p < kNumTripletParams; ++p)  // halfway along the shorter way round
        EXPECT_NEAR(ParamDifference(p, hr->mu[p], t.mu[p]),
                    0.5 * ParamDifference(p, rr->mu[p], t.mu[p]), 1e-5)
            << "param " << p;
    }
  }
  std::printf(
      "blend 0.5: %d triplets of both models (%d in another ordering), %d of the "
      "synthetic one alone\n",
      both + reordered, reordered, synthetic_only);
  EXPECT_GT(both, 0);
}

TEST_F(Refine, ProvenanceGoesIntoTheMetadata) {
  RefineOptions o;
  o.blend = 0.25;
  o.command_line = "tribors refine --model cube.trbm --features site.trfl -o real.trbm";
  const auto refined = Open(RefineWith(o));
  const auto meta = nlohmann::json::parse(refined->view.metadata());
  const auto synthetic = nlohmann::json::parse(fx().view.metadata());
  for (const auto& [key, value] : synthetic.items())
    EXPECT_EQ(meta.at(key), value) << key;  // the training metadata stays
  const auto& r = meta.at("refined");
  EXPECT_EQ(r.at("source_model"), "cube.trbm");
  EXPECT_EQ(r.at("source_crc").get<std::uint32_t>(), log().info.model_crc);
  EXPECT_EQ(r.at("logs"), nlohmann::json::array({"site.trfl"}));
  EXPECT_EQ(r.at("frames").get<int>(), kRefinedClasses * kFramesPerClass);
  EXPECT_EQ(r.at("frames_per_class").size(), fx().view.view_classes().size());
  EXPECT_EQ(r.at("frames_per_class")[0].get<int>(), kFramesPerClass);
  EXPECT_DOUBLE_EQ(r.at("blend").get<double>(), 0.25);
  EXPECT_EQ(r.at("classes_refined").get<int>(), kRefinedClasses);
  EXPECT_EQ(r.at("classes_kept").get<int>(),
            static_cast<int>(fx().view.view_classes().size()) - kRefinedClasses);
  EXPECT_EQ(r.at("command_line"), o.command_line);
  EXPECT_EQ(r.at("max_image_segments").get<int>(), fx().m.options.max_image_segments);
}

TEST_F(Refine, AWrittenLogRefinesAsItsFramesSay) {
  // Through the .trfl writer and reader: segments are stored as float32, so the reference is
  // the statistics of the frames as read back.
  const std::string path = test::TempDir() + "/site.trfl";
  {
    FeatureLogWriter writer(path, log().info);
    for (const FeatureFrame& f : log().frames)
      writer.Append(f);
    writer.Close();
  }
  const FeatureLog loaded = LoadFeatureLog(path);
  ASSERT_EQ(loaded.frames.size(), log().frames.size());
  EXPECT_EQ(loaded.info.model_crc, log().info.model_crc);
  RefineReport r;
  const auto refined =
      Open(RefineModel(fx().view, {loaded}, {path}, "cube.trbm", RefineOptions{}, &r));
  EXPECT_EQ(r.classes_refined, kRefinedClasses);
  for (std::size_t c = 0; c < static_cast<std::size_t>(kRefinedClasses); ++c) {
    model::ModelData expected;
    model::ViewClassRecord range{};
    AppendClassStatistics(BuildClassStatistics(FramesOf(loaded, c), 12, StatisticsOptions{}),
                          &expected, &range);
    const auto& vc = refined->view.view_classes()[c];
    EXPECT_TRUE(BytesEqual(expected.triplets, ClassTriplets(refined->view.triplets(), vc)))
        << "class " << c;
  }
  EXPECT_EQ(nlohmann::json::parse(refined->view.metadata())["refined"]["logs"][0], path);
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST_F(Refine, ALogOfAnotherModelIsRejectedNamingTheLogAndBothCrcs) {
  FeatureLog other = log();
  other.info.model_crc ^= 0x1234;
  char mine[16], theirs[16];
  std::snprintf(mine, sizeof mine, "0x%08x", log().info.model_crc);
  std::snprintf(theirs, sizeof theirs, "0x%08x", other.info.model_crc);
  const std::string e = ErrorOf([&] {
    RefineModel(fx().view, {log(), other}, {"a.trfl", "b.trfl"}, "cube.trbm", {}, nullptr);
  });
  std::printf("%s\n", e.c_str());
  EXPECT_EQ(e.rfind("b.trfl: ", 0), 0u) << e;
  EXPECT_NE(e.find(mine), std::string::npos) << e;
  EXPECT_NE(e.find(theirs), std::string::npos) << e;
  EXPECT_NE(e.find("cube.trbm"), std::string::npos) << e;
}

TEST_F(Refine, IndicesOutOfRangeNameTheLogAndTheRecord) {
  struct Case {
    const char* name;
    void (*mutate)(FeatureFrame*);
    const char* expect;
  };
  const Case cases[] = {
      {"object", [](FeatureFrame* f) { f->object = 1; }, "object 1 out of range"},
      {"view class", [](FeatureFrame* f) { f->view_class = 999; }, "view class 999 out of range"},
      {"edge", [](FeatureFrame* f) { f->matches[0].edge = 12; }, "edge 12 out of range"},
      {"segment",
       [](FeatureFrame* f) {
         f->matches[0].segment = static_cast<std::uint32_t>(f->segments.size());
       },
       "segment"},
      {"image size", nullptr, "px, the model's camera is"},
  };
  for (const Case& c : cases) {
    FeatureLog bad = log();
    if (c.mutate)
      c.mutate(&bad.frames[5]);
    else
      bad.info.image_width += 1;
    const std::string e =
        ErrorOf([&] { RefineModel(fx().view, {bad}, {"site.trfl"}, "cube.trbm", {}, nullptr); });
    EXPECT_NE(e.find(c.expect), std::string::npos) << c.name << ": " << e;
    EXPECT_EQ(e.rfind("site.trfl: ", 0), 0u) << c.name << ": " << e;
    if (c.mutate) {
      EXPECT_NE(e.find("record 5 ("), std::string::npos) << c.name << ": " << e;
    }
  }
}

TEST_F(Refine, OnlyTheLongestSegmentsOfAFrameCountAsTrainingKeepsThem) {
  // Frames with more segments than training keeps: the extra (short) segments and the matches
  // to them are dropped, so the statistics are those of the frames cut as training cuts them.
  RefineOptions o;
  o.max_image_segments = 1 << 30;
  for (const FeatureFrame& f : log().frames)
    o.max_image_segments = std::min(o.max_image_segments, static_cast<int>(f.segments.size()));
  ASSERT_GE(o.max_image_segments, 20);
  FeatureLog padded = log();
  for (FeatureFrame& f : padded.frames) {
    for (int k = 0; k < 150; ++k) {
      const double x = 5 + 3 * (k % 40), y = 5 + 4 * (k / 40);
      f.segments.insert(f.segments.begin(), Line2{x, y, x + 1.5, y + 0.5});  // short, first
    }
    for (auto& mt : f.matches)
      mt.segment += 150;
  }
  const auto a = Open(RefineWith(o));
  const auto b = Open(RefineModel(fx().view, {padded}, {"site.trfl"}, "cube.trbm", o, nullptr));
  EXPECT_TRUE(BytesEqual(a->view.triplets(), b->view.triplets()));
  EXPECT_TRUE(BytesEqual(a->view.edge_stats(), b->view.edge_stats()));
  const auto meta = nlohmann::json::parse(b->view.metadata());
  EXPECT_EQ(meta["refined"]["max_image_segments"].get<int>(), o.max_image_segments);
}

TEST_F(Refine, NearestClassPutsFramesWhereTheirPoseIs) {
  // The class-0 frames (site directions near class 0's centre) logged as if matched via the
  // class without frames farthest from it.
  const auto dir = [&](std::size_t c) {
    const model::ViewClassRecord& vc = fx().view.view_classes()[c];
    const Pose p =
        Pose::FromRvecT({vc.rvec[0], vc.rvec[1], vc.rvec[2]}, {vc.t[0], vc.t[1], vc.t[2]});
    const Eigen::Vector3d centre = 0.5 * (fx().m.cube.BoundsMin() + fx().m.cube.BoundsMax());
    return ViewDirection(p, centre);
  };
  std::size_t far = kRefinedClasses;  // of the classes without logged frames
  for (std::size_t c = kRefinedClasses; c < fx().view.view_classes().size(); ++c)
    if (dir(c).dot(dir(0)) < dir(far).dot(dir(0))) far = c;
  ASSERT_LT(dir(far).dot(dir(0)), 0.7);  // > 45 degrees apart
  FeatureLog disguised = log();
  for (FeatureFrame& f : disguised.frames)
    if (f.view_class == 0) f.view_class = static_cast<std::uint32_t>(far);
  RefineOptions nearest;
  nearest.nearest_class = true;
  RefineReport as_logged, moved;
  RefineWith(RefineOptions{}, &as_logged, &disguised);
  EXPECT_EQ(as_logged.frames_per_class[0], 0);
  EXPECT_EQ(as_logged.frames_per_class[far], kFramesPerClass);
  EXPECT_EQ(as_logged.frames_reassigned, 0);
  const auto a = Open(RefineWith(nearest, &moved, &disguised));
  // Back where their poses are: most return to class 0 (a few near the border go to the
  // neighbour whose centre is nearer, which the logged class 0 kept by the 1-degree tie), at
  // most a stray frame of another class ends in the far class.
  EXPECT_LE(moved.frames_per_class[far], 2);
  EXPECT_GE(moved.frames_per_class[0], kFramesPerClass - 3);
  EXPECT_GE(moved.frames_reassigned, kFramesPerClass);
  int total = 0;
  for (int n : moved.frames_per_class)
    total += n;
  EXPECT_EQ(total, static_cast<int>(log().frames.size()));
  const auto meta = nlohmann::json::parse(a->view.metadata());
  EXPECT_TRUE(meta["refined"]["nearest_class"].get<bool>());
  EXPECT_EQ(meta["refined"]["frames_reassigned"].get<int>(), moved.frames_reassigned);
}

TEST_F(Refine, NearestClassUndoesASymmetricCopyOfTheView) {
  // The fixture's model, marked as having the cube's symmetry.
  model::ModelData data = model::ToModelData(fx().view);
  data.objects[0].symmetry = 1;
  const auto sym = Open(data);
  const Wireframe& cube = fx().m.cube;
  const Eigen::Vector3d centre = 0.5 * (cube.BoundsMin() + cube.BoundsMax());
  // T(x) = S (x - c) + c, a quarter turn about z: it maps the cube's vertices onto each other.
  const Eigen::Matrix3d S = Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitZ())
                                .toRotationMatrix()
                                .array()
                                .round()
                                .matrix();
  std::vector<std::uint32_t> inverse_edge(cube.edges.size());  // e -> T^-1(e)
  const auto vertex_of = [&](const Eigen::Vector3d& y) {
    for (std::size_t j = 0; j < cube.vertices.size(); ++j)
      if ((cube.vertices[j] - y).norm() < 1e-9) return static_cast<std::uint32_t>(j);
    ADD_FAILURE() << "not a vertex";
    return 0u;
  };
  for (std::size_t e = 0; e < cube.edges.size(); ++e) {
    const auto back = [&](std::uint32_t v) {
      return vertex_of(S.transpose() * (cube.vertices[v] - centre) + centre);
    };
    const std::uint32_t a = back(cube.edges[e].a), b = back(cube.edges[e].b);
    const std::pair<std::uint32_t, std::uint32_t> ends = std::minmax(a, b);
    for (std::size_t k = 0; k < cube.edges.size(); ++k)
      if (std::pair<std::uint32_t, std::uint32_t>(std::minmax(cube.edges[k].a, cube.edges[k].b)) ==
          ends)
        inverse_edge[e] = static_cast<std::uint32_t>(k);
  }
  // The same class-0 frames twice, both logged under class 1: as they are, and as seen through
  // the symmetry (pose P o T, edge e named T^-1(e): the same image).
  FeatureLog plain = log(), disguised = log();
  plain.info.model_crc = disguised.info.model_crc = Crc32(sym->bytes.data(), sym->bytes.size_bytes);
  for (std::size_t i = 0; i < disguised.frames.size(); ++i) {
    if (plain.frames[i].view_class != 0) continue;
    plain.frames[i].view_class = disguised.frames[i].view_class = 1;
    FeatureFrame& f = disguised.frames[i];
    const Pose p = f.camera_from_model;
    f.camera_from_model.R = p.R * S;
    f.camera_from_model.t = p.t + p.R * (centre - S * centre);
    for (auto& m : f.matches)
      m.edge = inverse_edge[m.edge];
  }
  RefineOptions nearest;
  nearest.nearest_class = true;
  RefineReport rp, rd;
  const auto a = Open(RefineModel(sym->view, {plain}, {"plain.trfl"}, "sym.trbm", nearest, &rp));
  const auto b =
      Open(RefineModel(sym->view, {disguised}, {"disguised.trfl"}, "sym.trbm", nearest, &rd));
  // The relabelled frames land in the same classes with the same edge ids: the same model.
  EXPECT_EQ(rd.frames_per_class, rp.frames_per_class);
  EXPECT_GT(rd.frames_per_class[0], 0);
  EXPECT_TRUE(BytesEqual(a->view.triplets(), b->view.triplets()));
  EXPECT_TRUE(BytesEqual(a->view.edge_stats(), b->view.edge_stats()));
}

/// The cube's 24 rotations about its centre: a pose rotated by one of them is also correct.
std::vector<Eigen::Matrix3d> CubeRotations() {
  std::vector<Eigen::Matrix3d> out;
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& p : perms)
    for (int signs = 0; signs < 8; ++signs) {
      Eigen::Matrix3d R = Eigen::Matrix3d::Zero();
      for (int i = 0; i < 3; ++i)
        R(i, p[i]) = (signs >> i) & 1 ? -1.0 : 1.0;
      if (R.determinant() > 0) out.push_back(R);
    }
  return out;
}

/// Largest image distance [px] of the cube's corners between `estimate` and the nearest
/// symmetric version of `truth`.
double CornerErrorPx(const Pose& estimate, const Pose& truth, const Wireframe& cube,
                     const Camera& camera, const std::vector<Eigen::Matrix3d>& symmetries) {
  const Eigen::Vector3d c = 0.5 * (cube.BoundsMin() + cube.BoundsMax());
  double best = INFINITY;
  for (const Eigen::Matrix3d& S : symmetries) {
    double worst = 0;
    for (const Eigen::Vector3d& x : cube.vertices) {
      const Eigen::Vector3d xs = S * (x - c) + c;
      worst = std::max(
          worst, (camera.Project(estimate.apply(x)) - camera.Project(truth.apply(xs))).norm());
    }
    best = std::min(best, worst);
  }
  return best;
}

/// The paper's synthetic-vs-real measure on held-out renders with known poses: per image, the
/// share of the model triplets of the image's view class whose 4 best image triplets led to a
/// full match (Recognizer::TryEveryTriplet: hypothesis, verification and acceptance as in
/// Recognize()) at the right pose (modulo the cube's symmetry); averaged over the images.
double TripletShare(const model::ModelView& model, const std::vector<SiteRender>& renders,
                    std::vector<double>* per_class) {
  const Fixture& f = *g_fixture;
  SteadyClock clock;
  RecognizerLimits limits;
  limits.time_budget_ms = 0;
  Recognizer rec(model, f.m.camera, limits, {}, clock);
  EXPECT_TRUE(rec.ok()) << rec.error();
  std::vector<TripletTrial> trials(rec.triplet_count());
  Renderer renderer(f.m.cube, f.m.camera);
  const auto symmetries = CubeRotations();
  per_class->assign(kRefinedClasses, 0.0);
  double sum = 0;
  for (const SiteRender& r : renders) {
    const cv::Mat& image = renderer.Render(r.pose, r.scene);
    EXPECT_EQ(rec.TryEveryTriplet(View(image), kTrialK, trials), static_cast<int>(trials.size()));
    const model::ViewClassRecord& vc = model.view_classes()[r.view_class];
    int led_to_match = 0;
    for (std::uint32_t j = 0; j < vc.triplet_count; ++j) {
      const TripletTrial& t = trials[vc.triplet_begin + j];
      led_to_match += t.verified &&
                      CornerErrorPx(t.pose, r.pose, f.m.cube, f.m.camera, symmetries) <= kCorrectPx;
    }
    const double share = vc.triplet_count > 0 ? double(led_to_match) / vc.triplet_count : 0.0;
    (*per_class)[r.view_class] += share / kHeldOut;
    sum += share;
  }
  return sum / static_cast<double>(renders.size());
}

void CompareShares(const SiteData& site, const char* what, double* synthetic, double* real) {
  const auto refined =
      Open(RefineModel(g_fixture->view, {site.log}, {"site.trfl"}, "cube.trbm", {}, nullptr));
  std::vector<double> ps, pr;
  *synthetic = TripletShare(g_fixture->view, site.held_out, &ps);
  *real = TripletShare(refined->view, site.held_out, &pr);
  for (int c = 0; c < kRefinedClasses; ++c)
    std::printf("  %s, class %d: synthetic %5.1f%% of %2u triplets, real %5.1f%% of %2u\n", what, c,
                100 * ps[c], g_fixture->view.view_classes()[c].triplet_count, 100 * pr[c],
                refined->view.view_classes()[c].triplet_count);
  std::printf(
      "%s: triplet share on %zu held-out site renders: synthetic %.1f%%, real %.1f%% "
      "(the paper: 14.98%% -> 21.92%%)\n",
      what, site.held_out.size(), 100 * *synthetic, 100 * *real);
}

TEST_F(Refine, RefinementOnSiteRendersRaisesTheTripletShareOnHeldOutSiteRenders) {
  // The site's lighting alone (directions drawn over the whole class, as training draws them).
  // Measured: synthetic 3.7%, real 24.5% of the triplets lead to a match.
  double synthetic = 0, real = 0;
  CompareShares(fx().wide, "site lighting, training's directions", &synthetic, &real);
  EXPECT_GT(real, synthetic + 0.08);
  // The paper's setting: the site's lighting and its typical directions. Measured: synthetic
  // 48.5%, real 83.0%.
  CompareShares(fx().typical, "site lighting, typical directions", &synthetic, &real);
  EXPECT_GT(real, synthetic + 0.15);
}

}  // namespace
}  // namespace tribors::tools
