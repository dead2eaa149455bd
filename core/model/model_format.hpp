#pragma once
/// The binary model file (.trbm): what `tribors train` writes and the recognizer maps read-only.
///
/// Layout (all little-endian, every offset a multiple of 8 from the start of the file):
///   FileHeader (64 bytes)
///   SectionEntry[section_count] (32 bytes each)      } the "payload": everything after the
///   section data, each section an array of records    } header, covered by payload_crc32
/// A section holds `count` records of `record_size` bytes. Readers check that record_size equals
/// the size they know: a version bump is required to change any record. Indices inside records
/// refer to other sections and are all validated by the loader (model_view.hpp) before use.
///
/// Version history: 1 = first release.

#include <bit>
#include <cstdint>
#include <type_traits>

namespace tribors::model {

static_assert(std::endian::native == std::endian::little, "model files are little-endian");

inline constexpr char kMagic[8] = {'T', 'R', 'B', 'M', 'O', 'D', 'E', 'L'};
inline constexpr std::uint32_t kFormatVersion = 1;
inline constexpr std::uint32_t kMaxSections = 64;
inline constexpr std::uint32_t kNameBytes = 48;  ///< object names, NUL-padded

struct FileHeader {
  char magic[8];
  std::uint32_t version;
  std::uint32_t header_size;    ///< sizeof(FileHeader)
  std::uint64_t file_size;      ///< [bytes] of the whole file
  std::uint32_t section_count;  ///< entries in the section table that follows the header
  std::uint32_t payload_crc32;  ///< CRC-32 of bytes [header_size, file_size)
  std::uint32_t flags;          ///< reserved, 0
  std::uint8_t reserved[28];
};
static_assert(sizeof(FileHeader) == 64, "model file ABI");

enum class SectionKind : std::uint32_t {
  kObjects = 1,
  kVertices = 2,
  kEdges = 3,
  kFaces = 4,
  kFaceVertices = 5,
  kTriangles = 6,
  kCamera = 7,
  kViewClasses = 8,
  kTriplets = 9,
  kEdgeStats = 10,
  kMetadata = 11,     ///< UTF-8 JSON text (training parameters, tool version, provenance)
  kViewMembers = 12,  ///< the viewpoints of every view class, class by class
};

struct SectionEntry {
  std::uint32_t kind;         ///< SectionKind
  std::uint32_t record_size;  ///< [bytes] per record (1 for byte sections)
  std::uint64_t offset;       ///< [bytes] from the start of the file, multiple of 8
  std::uint64_t count;        ///< records
  std::uint64_t reserved;
};
static_assert(sizeof(SectionEntry) == 32, "model file ABI");

/// One object (a part; several objects form a product family). Ranges index the global arrays.
struct ObjectRecord {
  char name[kNameBytes];  ///< NUL-padded, at least one NUL
  std::uint32_t vertex_begin, vertex_count;
  std::uint32_t edge_begin, edge_count;
  std::uint32_t face_begin, face_count;
  std::uint32_t triangle_begin, triangle_count;
  std::uint32_t view_class_begin, view_class_count;
  std::uint32_t symmetry;  ///< 0 none, 1 cube (24 rotations); informative for evaluation
  std::uint32_t reserved;
};
static_assert(sizeof(ObjectRecord) == 96, "model file ABI");

struct VertexRecord {
  double x, y, z;  ///< [m] model frame
};
static_assert(sizeof(VertexRecord) == 24, "model file ABI");

/// Vertex indices are relative to the object's vertex_begin; faces to its face_begin.
struct EdgeRecord {
  std::uint32_t a, b;
  std::int32_t face0, face1;  ///< -1 = none
};
static_assert(sizeof(EdgeRecord) == 16, "model file ABI");

/// A planar polygon: `count` entries of the face-vertex section from `first` (relative indices).
struct FaceRecord {
  std::uint32_t first, count;
};
static_assert(sizeof(FaceRecord) == 8, "model file ABI");

struct TriangleRecord {
  std::uint32_t v[3];  ///< relative to the object's vertex_begin
  std::uint32_t face;  ///< relative to the object's face_begin
};
static_assert(sizeof(TriangleRecord) == 16, "model file ABI");

/// The camera the model was trained for (OpenCV pinhole + distortion).
struct CameraRecord {
  std::uint32_t width, height;  ///< [px]
  double fx, fy, cx, cy;        ///< [px]
  double k1, k2, p1, p2, k3;
  double min_distance, max_distance;    ///< [m] trained distance range
  double azimuth_min, azimuth_max;      ///< [deg] trained view range
  double elevation_min, elevation_max;  ///< [deg]
  double roll_min, roll_max;            ///< [deg]
};
static_assert(sizeof(CameraRecord) == 144, "model file ABI");

/// A view class: viewpoints whose structural descriptions are alike.
struct ViewClassRecord {
  std::uint32_t object;      ///< index into the object section
  std::uint32_t view_count;  ///< training viewpoints in the class
  float prior;               ///< share of viewpoints, in [0, 1]
  float spread_deg;          ///< [deg] RMS angle of member viewpoints to the centre
  double rvec[3];            ///< camera_from_model rotation (axis-angle) of the centre view
  double t[3];               ///< [m] camera_from_model translation of the centre view
  std::uint32_t triplet_begin, triplet_count;      ///< this class's triplets (ranked)
  std::uint32_t edge_stat_begin, edge_stat_count;  ///< this class's per-edge statistics
  float accept_min_matched;                        ///< verifier thresholds learned in training
  float accept_min_explained;
  float accept_max_residual_px;
  std::uint32_t reserved;
};
static_assert(sizeof(ViewClassRecord) == 96, "model file ABI");

/// A model triplet with its statistics over the view class.
struct TripletRecord {
  std::uint32_t edge[3];  ///< object-relative edge indices, in the kept ordering (base first)
  std::uint32_t rank;     ///< 0 = try first
  float mu[8];            ///< parameter means (core/triplet/triplet.hpp order)
  float sigma[8];         ///< parameter standard deviations, > 0
  float mu_abs[5];        ///< [px] mean absolute l1, l2, l3, d2, d3 at training
  float p_t;              ///< probability that all three lines are extracted
  float distinctiveness;  ///< mean count of false image triplets cheaper than the true one
  std::uint32_t reserved;
};
static_assert(sizeof(TripletRecord) == 112, "model file ABI");

/// How an edge of a view class verifies: its detection rate in training renders.
struct EdgeStatRecord {
  std::uint32_t edge;    ///< object-relative edge index
  float detection_rate;  ///< in [0, 1]
};
static_assert(sizeof(EdgeStatRecord) == 8, "model file ABI");

/// One training viewpoint of a view class. The records of class i follow those of class i - 1,
/// `view_count` of them per class.
struct ViewMemberRecord {
  std::uint32_t view_class;  ///< global view class index
  float azimuth_deg;         ///< viewing direction (tools/render/view_sampling.hpp convention)
  float elevation_deg;
  std::uint32_t reserved;
};
static_assert(sizeof(ViewMemberRecord) == 16, "model file ABI");

static_assert(std::is_trivially_copyable_v<FileHeader> &&
              std::is_trivially_copyable_v<SectionEntry> &&
              std::is_trivially_copyable_v<ObjectRecord> &&
              std::is_trivially_copyable_v<TripletRecord> &&
              std::is_trivially_copyable_v<ViewClassRecord> &&
              std::is_trivially_copyable_v<CameraRecord>);

}  // namespace tribors::model
