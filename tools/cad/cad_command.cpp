// `tribors cad info FILE [--scale S] [--crease-angle DEG] [--json]`: what tribors reads from a
// CAD file -- counts, bounds and diameter in metres; notes about ignored content on stderr.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "tools/cad/load_cad.hpp"
#include "tools/cli/commands.hpp"
#include "tools/common/error.hpp"
#include "tools/common/json_text.hpp"

namespace tribors::tools {
namespace {

struct CadInfoArgs {
  std::string file;
  CadOptions options;
  bool json = false;
};

void RunCadInfo(const CadInfoArgs& args) {
  std::string error;
  if (!args.options.IsValid(&error)) throw InputError(error);
  std::vector<std::string> notes;
  const Wireframe w = LoadCad(args.file, args.options, &notes);
  const Eigen::Vector3d lo = w.BoundsMin(), hi = w.BoundsMax();
  if (args.json) {
    nlohmann::json j;
    j["file"] = args.file;
    j["name"] = w.name;
    j["vertices"] = w.vertices.size();
    j["edges"] = w.edges.size();
    j["faces"] = w.faces.size();
    j["triangles"] = w.triangles.size();
    j["bounds_min_m"] = {lo.x(), lo.y(), lo.z()};
    j["bounds_max_m"] = {hi.x(), hi.y(), hi.z()};
    j["diameter_m"] = w.Diameter();
    j["notes"] = notes;
    std::printf("%s\n", JsonText(j).c_str());
    return;
  }
  for (const auto& n : notes)
    std::fprintf(stderr, "note: %s\n", n.c_str());
  std::printf("file       %s\n", args.file.c_str());
  std::printf("name       %s\n", w.name.c_str());
  std::printf("vertices   %zu\n", w.vertices.size());
  std::printf("edges      %zu\n", w.edges.size());
  std::printf("faces      %zu\n", w.faces.size());
  std::printf("triangles  %zu\n", w.triangles.size());
  std::printf("bounds     [%.6g, %.6g, %.6g] .. [%.6g, %.6g, %.6g] m\n", lo.x(), lo.y(), lo.z(),
              hi.x(), hi.y(), hi.z());
  std::printf("diameter   %.6g m\n", w.Diameter());
}

}  // namespace

void AddCadCommand(CLI::App& app) {
  CLI::App* cad = app.add_subcommand("cad", "CAD models (.cao, STL, OBJ, PLY)");
  cad->require_subcommand(1);
  CLI::App* info = cad->add_subcommand("info",
                                       "Print the vertex/edge/face/triangle counts, bounds [m] and "
                                       "diameter [m] of the wireframe read from FILE");
  auto args = std::make_shared<CadInfoArgs>();
  info->add_option("file", args->file, "Model file: .cao, .stl, .obj or .ply")->required();
  info->add_option("--scale", args->options.scale,
                   "Multiply coordinates by S (0.001 for models in mm)")
      ->capture_default_str();
  info->add_option("--crease-angle", args->options.crease_angle_deg,
                   "Meshes: keep edges whose dihedral angle exceeds DEG degrees")
      ->capture_default_str();
  info->add_flag("--json", args->json, "Print one JSON object");
  info->callback([args] { RunCadInfo(*args); });
}

}  // namespace tribors::tools
