#include "tools/cad/load_cad.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <system_error>

#include "tools/cad/cad_internal.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"

namespace tribors::tools {
namespace {

std::string Num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

}  // namespace

bool CadOptions::IsValid(std::string* error) const {
  // 1e300 overflowed the coordinates and the file was blamed ("side 0 has zero length").
  if (!(std::isfinite(scale) && scale >= 1e-9 && scale <= 1e9)) {
    if (error) *error = "--scale: expected a factor in 1e-9..1e9, got " + Num(scale);
    return false;
  }
  if (!(crease_angle_deg >= 0 && crease_angle_deg < 180)) {
    if (error) {
      *error = "--crease-angle: expected degrees in [0, 180), got " + Num(crease_angle_deg);
    }
    return false;
  }
  return true;
}

namespace cad {

std::string ReadFile(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    throw InputError(Where(path, 0, "is a directory, expected a CAD file"));
  }
  if (const std::string why = NotARegularFile(path); !why.empty())
    throw InputError(Where(path, 0, why));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(Where(path, 0, std::string("cannot open: ") + std::strerror(errno)));
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) throw InputError(Where(path, 0, "cannot determine the file size"));
  if (static_cast<std::uint64_t>(size) > kMaxFileBytes) {
    throw InputError(Where(path, 0,
                           "file of " + std::to_string(size) + " bytes exceeds the limit of " +
                               std::to_string(kMaxFileBytes) + " bytes"));
  }
  in.seekg(0, std::ios::beg);
  std::string data(static_cast<std::size_t>(size), '\0');
  if (size > 0 && !in.read(data.data(), size)) {
    throw InputError(Where(path, 0, "read error"));
  }
  return data;
}

bool LineReader::Next(std::string_view* line) {
  if (pos_ >= text_.size()) return false;
  std::size_t end = text_.find('\n', pos_);
  if (end == std::string_view::npos) end = text_.size();
  std::string_view l = text_.substr(pos_, end - pos_);
  if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
  // Past the terminator; a last line without one ends at the end (position() <= size).
  pos_ = end < text_.size() ? end + 1 : end;
  ++line_;
  *line = l;
  return true;
}

bool TokenStream::Next(std::string_view* token) {
  while (pos_ < text_.size()) {
    const char c = text_[pos_];
    if (c == '\n') {
      ++line_;
    } else if (!(c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v')) {
      break;
    }
    ++pos_;
  }
  if (pos_ >= text_.size()) {
    // At the end, name the last line of the text rather than the empty one after its newline.
    const bool newline_at_end = !text_.empty() && text_.back() == '\n';
    token_line_ = std::max(1, line_ - (newline_at_end ? 1 : 0));
    return false;
  }
  const std::size_t start = pos_;
  while (pos_ < text_.size()) {
    const char c = text_[pos_];
    if (c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v') break;
    ++pos_;
  }
  token_line_ = line_;
  *token = text_.substr(start, pos_ - start);
  return true;
}

void SplitTokens(std::string_view line, std::vector<std::string_view>* out) {
  out->clear();
  std::size_t i = 0;
  const auto space = [](char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
  };
  while (i < line.size()) {
    while (i < line.size() && space(line[i]))
      ++i;
    std::size_t j = i;
    while (j < line.size() && !space(line[j]))
      ++j;
    if (j > i) out->push_back(line.substr(i, j - i));
    i = j;
  }
}

bool ParseDouble(std::string_view token, double* value) {
  if (!token.empty() && token[0] == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  double v = 0;
  const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
  if (ec != std::errc() || ptr != token.data() + token.size() || !std::isfinite(v)) return false;
  *value = v;
  return true;
}

bool ParseInt(std::string_view token, std::int64_t* value) {
  if (!token.empty() && token[0] == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  std::int64_t v = 0;
  const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
  if (ec != std::errc() || ptr != token.data() + token.size()) return false;
  *value = v;
  return true;
}

std::string Quote(std::string_view token) {
  std::string s;
  for (const char c : token.substr(0, 40)) {
    s += (static_cast<unsigned char>(c) >= 0x20 && static_cast<unsigned char>(c) < 0x7f) ? c : '?';
  }
  if (token.size() > 40) s += "...";
  return "'" + s + "'";
}

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) {
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  }
  return out;
}

bool AddPolygon(TriangleMesh* mesh, const std::vector<std::uint32_t>& loop) {
  if (loop.size() < 3) return false;
  if (loop.size() == 3) {
    mesh->triangles.push_back({loop[0], loop[1], loop[2]});
    return true;
  }
  std::vector<Eigen::Vector3d> points;
  points.reserve(loop.size());
  for (const auto i : loop)
    points.push_back(mesh->vertices[i]);
  std::vector<std::array<std::uint32_t, 3>> local;
  if (!TriangulatePolygon(points, &local) || local.empty()) return false;
  for (const auto& t : local)
    mesh->triangles.push_back({loop[t[0]], loop[t[1]], loop[t[2]]});
  return true;
}

namespace {

/// "face 12: rest" -> ("face", 12, "rest"); false when the message has no such prefix.
bool SplitSubject(const std::string& message, std::string* kind, std::size_t* index,
                  std::string* rest) {
  for (const char* k : {"face", "edge", "vertex"}) {
    const std::string prefix = std::string(k) + " ";
    if (message.rfind(prefix, 0) != 0) continue;
    std::size_t i = prefix.size(), j = i;
    while (j < message.size() && message[j] >= '0' && message[j] <= '9')
      ++j;
    if (j == i || j >= message.size() || message[j] != ':') return false;
    *kind = k;
    *index = std::stoul(message.substr(i, j - i));
    *rest = message.substr(j + 1);
    return true;
  }
  return false;
}

// A face whose points are those of an earlier face (in any order or direction): a copy of a
// line, or a face given once from each side. It adds nothing and is dropped with a note.
void DropRepeatedFaces(cad::CaoModel* model, std::vector<std::string>* notes) {
  auto& faces = model->wireframe.faces;
  std::vector<std::vector<std::uint32_t>> keys;
  std::vector<WireFace> kept;
  std::vector<CaoOrigin> kept_origin;
  for (std::size_t f = 0; f < faces.size(); ++f) {
    std::vector<std::uint32_t> key = faces[f].vertices;
    std::sort(key.begin(), key.end());
    const auto it = std::find(keys.begin(), keys.end(), key);
    if (it != keys.end() && !key.empty()) {
      if (notes != nullptr) {
        const CaoOrigin& first = kept_origin[static_cast<std::size_t>(it - keys.begin())];
        notes->push_back(Where(model->face_origin[f].file, model->face_origin[f].line,
                               "face repeats the face of " + first.file + ":" +
                                   std::to_string(first.line) + " (the same points): dropped"));
      }
      continue;
    }
    keys.push_back(std::move(key));
    kept.push_back(std::move(faces[f]));
    kept_origin.push_back(model->face_origin[f]);
  }
  faces = std::move(kept);
  model->face_origin = std::move(kept_origin);
}

// .cao faces are accepted up to kCaoPlanarityRel of the part's size out of their plane; one
// more than 0.1% out is most likely a typing error in a point, so it is named in a note.
void NoteFacesOutOfPlane(const cad::CaoModel& model, double scale,
                         std::vector<std::string>* notes) {
  if (notes == nullptr) return;
  const Wireframe& w = model.wireframe;
  const double diameter = w.Diameter();
  const double note_at = std::max(1e-4 * scale, 1e-3 * diameter);
  for (std::size_t f = 0; f < w.faces.size() && f < model.face_origin.size(); ++f) {
    const Eigen::Vector3d normal = w.FaceNormal(f);
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const auto i : w.faces[f].vertices)
      centroid += w.vertices[i];
    centroid /= static_cast<double>(w.faces[f].vertices.size());
    double worst = 0;
    for (const auto i : w.faces[f].vertices)
      worst = std::max(worst, std::abs((w.vertices[i] - centroid).dot(normal)));
    if (worst <= note_at) continue;
    char text[200];
    std::snprintf(text, sizeof text,
                  "face is out of plane by %.3g m (%.2g%% of the part's size; accepted up to "
                  "%.3g%%): check its points",
                  worst, 100.0 * worst / diameter, 100.0 * kCaoPlanarityRel);
    notes->push_back(Where(model.face_origin[f].file, model.face_origin[f].line, text));
  }
}

Wireframe FinalizeCao(cad::CaoModel model, const std::string& path, double scale,
                      std::vector<std::string>* notes) {
  Wireframe& w = model.wireframe;
  for (auto& v : w.vertices)
    v *= scale;
  DropRepeatedFaces(&model, notes);
  const double tol = std::max(1e-4 * scale, kCaoPlanarityRel * w.Diameter());
  std::string error;
  if (!w.Finalize(&error, tol)) {
    std::string kind, rest;
    std::size_t index = 0;
    if (SplitSubject(error, &kind, &index, &rest)) {
      const auto& origins = kind == "face"   ? model.face_origin
                            : kind == "edge" ? model.edge_origin
                                             : model.vertex_origin;
      if (index < origins.size()) {
        const std::string& name = kind == "face"   ? w.faces[index].name
                                  : kind == "edge" ? w.edges[index].name
                                                   : std::string();
        throw InputError(Where(origins[index].file, origins[index].line,
                               kind + (name.empty() ? "" : " '" + name + "'") + ":" + rest));
      }
    }
    throw InputError(Where(path, 0, error));
  }
  NoteFacesOutOfPlane(model, scale, notes);
  return std::move(model.wireframe);
}

}  // namespace
}  // namespace cad

Wireframe LoadCad(const std::string& path, const CadOptions& options,
                  std::vector<std::string>* notes) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  const std::filesystem::path p(path);
  const std::string ext = cad::Lower(p.extension().string());
  Wireframe w;
  if (ext == ".cao") {
    w = cad::FinalizeCao(cad::ReadCao(path, notes), path, options.scale, notes);
  } else if (ext == ".stl" || ext == ".obj" || ext == ".ply") {
    const std::string data = cad::ReadFile(path);
    cad::TriangleMesh mesh = ext == ".stl"   ? cad::ReadStl(path, data, notes)
                             : ext == ".obj" ? cad::ReadObj(path, data, notes)
                                             : cad::ReadPly(path, data, notes);
    for (auto& v : mesh.vertices)
      v *= options.scale;
    w = cad::MeshToWireframe(std::move(mesh), options, path, notes);
  } else {
    throw InputError(Where(path, 0,
                           "unsupported CAD format " + cad::Quote(p.extension().string()) +
                               " (expected .cao, .stl, .obj or .ply)"));
  }
  w.name = p.stem().string();
  // Units are metres: a part tens of metres across is most likely a file in millimetres.
  if (notes != nullptr && w.Diameter() > 10.0) {
    char text[160];
    std::snprintf(text, sizeof text,
                  "the part is %.1f m across (units are metres): for a file in millimetres give "
                  "--scale 0.001",
                  w.Diameter());
    notes->push_back(Where(path, 0, text));
  }
  return w;
}

}  // namespace tribors::tools
