#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "core/model/model_view.hpp"
#include "core/model/model_writer.hpp"
#include "core/util/crc32.hpp"
#include "core/util/printable.hpp"

namespace tribors::model {
namespace {

/// A small but complete model: a 0.1 m cube, two view classes with two triplets each.
ModelData SmallModel() {
  ModelData d;
  for (int i = 0; i < 8; ++i)
    d.vertices.push_back({0.1 * (i & 1), 0.1 * ((i >> 1) & 1), 0.1 * ((i >> 2) & 1)});
  const std::uint32_t faces[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1},
                                     {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
  for (auto& f : faces) {
    d.faces.push_back({static_cast<std::uint32_t>(d.face_vertices.size()), 4});
    const std::uint32_t fi = static_cast<std::uint32_t>(d.faces.size() - 1);
    for (std::uint32_t v : f)
      d.face_vertices.push_back(v);
    d.triangles.push_back({{f[0], f[1], f[2]}, fi});
    d.triangles.push_back({{f[0], f[2], f[3]}, fi});
  }
  const std::uint32_t edges[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                                      {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  for (auto& e : edges)
    d.edges.push_back({e[0], e[1], 0, 2});
  ObjectRecord o{};
  SetName(&o, "cube");
  o.vertex_count = 8;
  o.edge_count = 12;
  o.face_count = 6;
  o.triangle_count = 12;
  o.view_class_count = 2;
  o.symmetry = 1;
  d.objects.push_back(o);
  d.camera = CameraRecord{640, 480, 547.7, 542.1, 338.7, 234.5, 0,  0,    0,  0,
                          0,   0.3, 0.8,   -180,  180,   -90,   90, -180, 180};
  for (std::uint32_t c = 0; c < 2; ++c) {
    ViewClassRecord vc{};
    vc.object = 0;
    vc.view_count = 10 + c;
    vc.prior = 0.5f;
    vc.spread_deg = 12.5f;
    vc.rvec[0] = 0.1 * c;
    vc.t[2] = 0.5;
    vc.triplet_begin = 2 * c;
    vc.triplet_count = 2;
    vc.edge_stat_begin = 3 * c;
    vc.edge_stat_count = 3;
    vc.accept_min_matched = 5;
    vc.accept_min_explained = 0.5f;
    vc.accept_max_residual_px = 2.0f;
    d.view_classes.push_back(vc);
    for (std::uint32_t t = 0; t < 2; ++t) {
      TripletRecord r{};
      r.edge[0] = t;
      r.edge[1] = 4 + t;
      r.edge[2] = 8 + c;
      r.rank = t;
      for (int p = 0; p < 8; ++p) {
        r.mu[p] = 0.1f * static_cast<float>(p + t);
        r.sigma[p] = 0.05f;
      }
      for (int p = 0; p < 5; ++p)
        r.mu_abs[p] = 50.0f + static_cast<float>(p);
      r.p_t = 0.9f;
      r.distinctiveness = 1.5f;
      d.triplets.push_back(r);
    }
    for (std::uint32_t e = 0; e < 3; ++e)
      d.edge_stats.push_back({e + c, 0.75f});
    for (std::uint32_t m = 0; m < vc.view_count; ++m)
      d.view_members.push_back({c, 10.0f * static_cast<float>(m), 5.0f * static_cast<float>(c), 0});
  }
  d.metadata = R"({"tool":"tribors test","seed":1})";
  return d;
}

std::vector<std::uint8_t> Bytes(const SerializedModel& m) {
  return {m.data(), m.data() + m.size_bytes};
}

/// Aligned copy of bytes, opened.
bool OpenCopy(const std::vector<std::uint8_t>& bytes, std::vector<std::uint64_t>* storage,
              ModelView* view, std::string* error) {
  storage->assign((bytes.size() + 7) / 8, 0);
  if (!bytes.empty()) std::memcpy(storage->data(), bytes.data(), bytes.size());
  return view->Open({reinterpret_cast<const std::uint8_t*>(storage->data()), bytes.size()}, error);
}

/// Recompute the CRC so that a deliberately bad value reaches the semantic checks.
void Reseal(std::vector<std::uint8_t>* bytes) {
  FileHeader h;
  std::memcpy(&h, bytes->data(), sizeof(h));
  h.payload_crc32 = Crc32(bytes->data() + sizeof(h), bytes->size() - sizeof(h));
  std::memcpy(bytes->data(), &h, sizeof(h));
}

TEST(ModelFile, RoundTrip) {
  const ModelData d = SmallModel();
  const SerializedModel s = Serialize(d);
  ModelView v;
  std::string error;
  ASSERT_TRUE(v.Open({s.data(), s.size_bytes}, &error)) << error;
  EXPECT_EQ(s.size_bytes % 8, 0u);
  ASSERT_EQ(v.objects().size(), 1u);
  EXPECT_EQ(v.ObjectName(0), "cube");
  EXPECT_EQ(v.vertices().size(), 8u);
  EXPECT_EQ(v.edges().size(), 12u);
  EXPECT_EQ(v.triangles().size(), 12u);
  EXPECT_EQ(v.view_classes().size(), 2u);
  EXPECT_EQ(v.triplets().size(), 4u);
  EXPECT_EQ(v.camera().width, 640u);
  EXPECT_DOUBLE_EQ(v.camera().fx, 547.7);
  EXPECT_EQ(v.metadata(), d.metadata);
  EXPECT_EQ(std::memcmp(v.triplets().data(), d.triplets.data(), 4 * sizeof(TripletRecord)), 0);
  EXPECT_EQ(v.view_classes()[1].view_count, 11u);
  EXPECT_FLOAT_EQ(v.edge_stats()[4].detection_rate, 0.75f);
  ASSERT_EQ(v.view_members().size(), 21u);
  EXPECT_EQ(v.view_members()[20].view_class, 1u);
  EXPECT_FLOAT_EQ(v.view_members()[11].azimuth_deg, 10.0f);
}

TEST(ModelFile, ToModelDataReproducesTheFileByteForByte) {
  const SerializedModel s = Serialize(SmallModel());
  ModelView v;
  std::string error;
  ASSERT_TRUE(v.Open({s.data(), s.size_bytes}, &error)) << error;
  const ModelData d = ToModelData(v);
  EXPECT_EQ(d.triplets.size(), 4u);
  EXPECT_EQ(d.metadata, SmallModel().metadata);
  const SerializedModel again = Serialize(d);
  ASSERT_EQ(again.size_bytes, s.size_bytes);
  EXPECT_EQ(std::memcmp(again.data(), s.data(), s.size_bytes), 0);
}

TEST(ModelFile, EverySingleByteChangeIsRejectedOrHarmless) {
  const std::vector<std::uint8_t> good = Bytes(Serialize(SmallModel()));
  std::vector<std::uint64_t> storage;
  ModelView reference;
  std::string error;
  std::vector<std::uint64_t> ref_storage;
  ASSERT_TRUE(OpenCopy(good, &ref_storage, &reference, &error));
  int rejected = 0, identical = 0;
  for (std::size_t i = 0; i < good.size(); ++i) {
    for (std::uint8_t delta : {std::uint8_t{1}, std::uint8_t{0x80}, std::uint8_t{0xFF}}) {
      std::vector<std::uint8_t> bad = good;
      bad[i] = static_cast<std::uint8_t>(bad[i] ^ delta);
      ModelView v;
      if (!OpenCopy(bad, &storage, &v, &error)) {
        EXPECT_FALSE(error.empty());
        ++rejected;
      } else {
        // Accepted: it must be the same model.
        EXPECT_EQ(std::memcmp(storage.data(), ref_storage.data(), good.size()), 0) << "byte " << i;
        ++identical;
      }
    }
  }
  EXPECT_EQ(rejected + identical, static_cast<int>(3 * good.size()));
  EXPECT_GT(rejected, 0);
}

// Bytes after the last section, counted in file_size and sealed by the CRC: the writer never
// leaves any (it pads each section to 8 bytes).
TEST(ModelFile, BytesAfterTheLastSectionAreRejected) {
  for (std::size_t extra : {8u, 8000u}) {
    std::vector<std::uint8_t> bytes = Bytes(Serialize(SmallModel()));
    bytes.resize(bytes.size() + extra, 0xAB);
    reinterpret_cast<FileHeader*>(bytes.data())->file_size = bytes.size();
    Reseal(&bytes);
    std::vector<std::uint64_t> storage;
    ModelView v;
    std::string error;
    EXPECT_FALSE(OpenCopy(bytes, &storage, &v, &error)) << extra;
    EXPECT_NE(error.find(std::to_string(extra) + " bytes after the last section"),
              std::string::npos)
        << error;
  }
}

TEST(ModelFile, EveryTruncationIsRejected) {
  const std::vector<std::uint8_t> good = Bytes(Serialize(SmallModel()));
  std::vector<std::uint64_t> storage;
  std::string error;
  for (std::size_t n = 0; n < good.size(); ++n) {
    ModelView v;
    EXPECT_FALSE(OpenCopy({good.begin(), good.begin() + static_cast<std::ptrdiff_t>(n)}, &storage,
                          &v, &error))
        << n;
    EXPECT_FALSE(v.is_open());
  }
}

TEST(ModelFile, HostileButCorrectlySealedFilesAreRejectedWithAReason) {
  struct Case {
    const char* name;
    void (*mutate)(ModelData*);
    const char* expect;
  };
  const Case cases[] = {
      {"triplet edge out of range", [](ModelData* d) { d->triplets[1].edge[2] = 99; },
       "triplets[1]"},
      {"repeated triplet edge",
       [](ModelData* d) { d->triplets[0].edge[1] = d->triplets[0].edge[0]; }, "repeated"},
      {"zero sigma", [](ModelData* d) { d->triplets[2].sigma[3] = 0; }, "sigma"},
      {"NaN vertex", [](ModelData* d) { d->vertices[3].y = std::nan(""); }, "vertices[3]"},
      {"edge vertex out of range", [](ModelData* d) { d->edges[5].b = 8; }, "edges[5]"},
      {"edge face out of range", [](ModelData* d) { d->edges[2].face1 = 6; }, "edges[2]"},
      {"face vertex range", [](ModelData* d) { d->faces[5].count = 40; }, "faces[5]"},
      {"triangle index", [](ModelData* d) { d->triangles[0].v[1] = 100; }, "triangles[0]"},
      {"view class object", [](ModelData* d) { d->view_classes[1].object = 3; }, "view_classes[1]"},
      {"triplet range", [](ModelData* d) { d->view_classes[1].triplet_count = 7; },
       "view_classes[1]"},
      {"prior", [](ModelData* d) { d->view_classes[0].prior = 1.5f; }, "prior"},
      {"p_T", [](ModelData* d) { d->triplets[3].p_t = -0.1f; }, "p_T"},
      {"camera", [](ModelData* d) { d->camera.fx = -1; }, "camera"},
      {"distances", [](ModelData* d) { d->camera.min_distance = 2; }, "distance"},
      // Finite but nonsense: a 1e-300 px focal length, a 1e300 m distance, reversed or
      // impossible view ranges, thresholds no pose meets (the class accepted nothing).
      {"fx 1e-300", [](ModelData* d) { d->camera.fx = 1e-300; }, "focal lengths must be 1 .."},
      {"distance 1e300", [](ModelData* d) { d->camera.max_distance = 1e300; }, "beyond 1e6"},
      {"elevation", [](ModelData* d) { d->camera.elevation_min = -300; }, "view ranges"},
      {"azimuth reversed",
       [](ModelData* d) {
         d->camera.azimuth_min = 360;
         d->camera.azimuth_max = 0;
       },
       "view ranges"},
      {"negative residual limit",
       [](ModelData* d) { d->view_classes[0].accept_max_residual_px = -5; },
       "view_classes[0]: bad verifier thresholds"},
      {"explained above 1", [](ModelData* d) { d->view_classes[1].accept_min_explained = 7; },
       "view_classes[1]: bad verifier thresholds"},
      {"name", [](ModelData* d) { std::memset(d->objects[0].name, 'x', kNameBytes); }, "name"},
      // `detect` wrote no line at all for such a model (its JSON output threw on the name).
      {"name not UTF-8", [](ModelData* d) { std::strcpy(d->objects[0].name, "cube\xff"); },
       "objects[0]: name is not printable UTF-8 text"},
      {"name with a control character",
       [](ModelData* d) { std::strcpy(d->objects[0].name, "\x1b[31mcube"); },
       "objects[0]: name is not printable UTF-8 text"},
      {"object ranges", [](ModelData* d) { d->objects[0].edge_count = 11; }, "objects"},
      {"edge stat", [](ModelData* d) { d->edge_stats[0].detection_rate = 2; }, "edge_stats[0]"},
      {"view member class", [](ModelData* d) { d->view_members[3].view_class = 1; },
       "view_members[3]"},
      {"view member count", [](ModelData* d) { d->view_classes[1].view_count = 30; },
       "view_classes[1]"},
      {"view member elevation", [](ModelData* d) { d->view_members[0].elevation_deg = 91; },
       "view_members[0]"},
      // Finite, sealed and accepted until stop 43; then `detect` rejected every frame.
      {"metadata not UTF-8", [](ModelData* d) { d->metadata = "\xff\xfe not json"; },
       "section metadata: not UTF-8 text"},
      {"class rotation 1e300",
       [](ModelData* d) {
         d->view_classes[1].rvec[0] = 1e300;
         d->view_classes[1].rvec[1] = 1e300;
       },
       "view_classes[1]: pose out of range"},
      {"class translation 1e7", [](ModelData* d) { d->view_classes[0].t[1] = 1e7; },
       "view_classes[0]: pose out of range"},
      {"part behind the camera", [](ModelData* d) { d->view_classes[1].t[2] = -5; },
       "view_classes[1]: the part lies behind the camera"},
      {"vertex 1e300", [](ModelData* d) { d->vertices[2].z = 1e300; },
       "vertices[2]: coordinate beyond 1e6"},
      {"vertices coincide", [](ModelData* d) { d->vertices[1] = d->vertices[0]; }, "zero length"},
      {"sigma 1e-45", [](ModelData* d) { d->triplets[0].sigma[1] = 1e-45f; }, "sigma >= 1e-4"},
  };
  for (const Case& c : cases) {
    ModelData d = SmallModel();
    c.mutate(&d);
    std::vector<std::uint8_t> bytes = Bytes(Serialize(d));
    Reseal(&bytes);
    std::vector<std::uint64_t> storage;
    ModelView v;
    std::string error;
    EXPECT_FALSE(OpenCopy(bytes, &storage, &v, &error)) << c.name;
    EXPECT_NE(error.find(c.expect), std::string::npos) << c.name << ": " << error;
  }
}

// The writer stores what the loader takes: a CAD file name in another encoding or with control
// characters, or one longer than the field, becomes printable UTF-8 cut at a character boundary.
TEST(ModelFile, SetNameKeepsNamesPrintableUtf8) {
  ObjectRecord o{};
  SetName(&o, "W\xfcrfel");  // Latin-1
  EXPECT_STREQ(o.name, "W?rfel");
  SetName(&o, "a\tb\x1b");
  EXPECT_STREQ(o.name, "a\\tb\\x1b");
  const std::string euro = "\xe2\x82\xac";  // U+20AC, 3 bytes
  std::string long_name;
  while (long_name.size() < kNameBytes)
    long_name += euro;
  SetName(&o, long_name);
  const std::string kept(o.name);
  EXPECT_LE(kept.size(), kNameBytes - 1);
  EXPECT_EQ(kept.size() % 3, 0u);
  EXPECT_TRUE(IsValidUtf8(kept));
  ModelData d = SmallModel();
  SetName(&d.objects[0], "W\xfcrfel \xe2\x82\xac");
  std::vector<std::uint8_t> bytes = Bytes(Serialize(d));
  std::vector<std::uint64_t> storage;
  ModelView v;
  std::string error;
  EXPECT_TRUE(OpenCopy(bytes, &storage, &v, &error)) << error;
}

TEST(Printable, IsValidUtf8) {
  EXPECT_TRUE(IsValidUtf8(""));
  EXPECT_TRUE(IsValidUtf8("cube"));
  EXPECT_TRUE(IsValidUtf8("W\xc3\xbcrfel \xe2\x82\xac \xf0\x9f\x98\x80"));
  EXPECT_FALSE(IsValidUtf8("\xff"));
  EXPECT_FALSE(IsValidUtf8("\x80"));              // a stray continuation byte
  EXPECT_FALSE(IsValidUtf8("\xe2\x82"));          // truncated
  EXPECT_FALSE(IsValidUtf8("\xc0\xaf"));          // overlong '/'
  EXPECT_FALSE(IsValidUtf8("\xed\xa0\x80"));      // a surrogate
  EXPECT_FALSE(IsValidUtf8("\xf4\x90\x80\x80"));  // above U+10FFFF
  EXPECT_EQ(Utf8Prefix("\xe2\x82\xac\xe2\x82\xac", 4), "\xe2\x82\xac");
  EXPECT_EQ(Utf8Prefix("abc", 8), "abc");
}

TEST(ModelFile, HeaderChecksNameTheProblem) {
  const std::vector<std::uint8_t> good = Bytes(Serialize(SmallModel()));
  std::vector<std::uint64_t> storage;
  ModelView v;
  std::string error;
  std::vector<std::uint8_t> bad = good;
  bad[0] = 'X';
  EXPECT_FALSE(OpenCopy(bad, &storage, &v, &error));
  EXPECT_NE(error.find("magic"), std::string::npos);
  bad = good;
  bad[8] = 2;  // version
  EXPECT_FALSE(OpenCopy(bad, &storage, &v, &error));
  EXPECT_NE(error.find("version 2"), std::string::npos);
  bad = good;
  bad.push_back(0);
  EXPECT_FALSE(OpenCopy(bad, &storage, &v, &error));
  EXPECT_NE(error.find("file_size"), std::string::npos);
  bad = good;
  bad[bad.size() - 20] ^= 0x10;
  EXPECT_FALSE(OpenCopy(bad, &storage, &v, &error));
  EXPECT_NE(error.find("CRC"), std::string::npos);
}

}  // namespace
}  // namespace tribors::model
