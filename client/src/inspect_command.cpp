// `volseg inspect` (local_commands.h).
#include "local_commands.h"

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <memory>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "cli_errors.h"
#include "volseg/io.h"
#include "volseg/regions.h"
#include "volseg/validate.h"

namespace volseg::cli {

namespace {

struct InspectArgs {
  std::string input;
  bool json = false;
  uint32_t max_labels = ValidateOptions{}.max_labels;
  bool no_self_intersections = false;
  bool allow_single_label = false;
  bool repair = false;
};


using nlohmann::json;

// Patches (connected regions of one label) per label; none when the faces
// do not even index the vertices.
std::map<uint32_t, size_t> patches_per_label(const ValidationResult& v) {
  std::map<uint32_t, size_t> patches;
  const bool topology_ok = std::none_of(
      v.report.problems.begin(), v.report.problems.end(), [](const ValidationProblem& p) {
        return p.code == ErrorCode::kIndexOutOfRange || p.code == ErrorCode::kNoFaces ||
               p.code == ErrorCode::kParseError;
      });
  if (topology_ok) {
    auto regions = find_regions(v.mesh.mesh);
    if (regions)
      for (const auto& r : regions->regions) patches[r.label]++;
  }
  return patches;
}

json inspect_json(const std::string& file, size_t input_vertices, const ValidationResult& v) {
  const TriMesh& m = v.mesh.mesh;
  std::map<uint32_t, size_t> faces_per_label;
  for (uint32_t l : m.face_labels) faces_per_label[l]++;
  std::map<uint32_t, size_t> patches = patches_per_label(v);
  BoundingBox box = bounding_box(m.positions);

  json j;
  j["file"] = file;
  j["format"] = format_name(format_from_path(file));
  j["vertices"] = input_vertices;
  j["faces"] = m.num_faces();
  j["bounding_box_mm"] = {{"min", box.min}, {"max", box.max}};
  j["volume_mm3"] = v.report.ok() ? v.report.volume_mm3 : signed_volume(m);
  j["area_mm2"] = surface_area(m);
  j["components"] = v.report.components;
  json labels = json::array();
  for (const auto& [label, count] : faces_per_label) {
    const PaletteEntry* e = v.mesh.palette.find(label);
    labels.push_back({{"label", label},
                      {"name", e ? e->name : "label " + std::to_string(label)},
                      {"color", e ? to_hex(e->color) : to_hex(default_color(label))},
                      {"faces", count},
                      {"patches", patches.count(label) ? patches[label] : 0}});
  }
  j["labels"] = labels;
  j["valid"] = v.report.ok();
  json problems = json::array();
  for (const auto& p : v.report.problems)
    problems.push_back(
        {{"code", error_code_name(p.code)}, {"message", p.message}, {"where", p.where}});
  j["problems"] = problems;
  j["warnings"] = v.report.warnings;
  return j;
}

void print_text(const json& j, const ValidationResult& v) {
  const auto& box = j["bounding_box_mm"];
  std::printf("%s (%s)\n", j["file"].get<std::string>().c_str(),
              j["format"].get<std::string>().c_str());
  std::printf("  vertices %zu, faces %zu, components %zu\n", j["vertices"].get<size_t>(),
              j["faces"].get<size_t>(), v.report.components);
  std::printf("  bounding box [%.3f %.3f %.3f] .. [%.3f %.3f %.3f] mm\n",
              box["min"][0].get<double>(), box["min"][1].get<double>(), box["min"][2].get<double>(),
              box["max"][0].get<double>(), box["max"][1].get<double>(),
              box["max"][2].get<double>());
  std::printf("  volume %.3f mm^3, area %.3f mm^2\n", j["volume_mm3"].get<double>(),
              j["area_mm2"].get<double>());
  std::printf("  labels %zu:\n", j["labels"].size());
  for (const auto& l : j["labels"])
    std::printf("    %-4u %-20s %s  %zu faces, %zu patches\n", l["label"].get<uint32_t>(),
                l["name"].get<std::string>().c_str(), l["color"].get<std::string>().c_str(),
                l["faces"].get<size_t>(), l["patches"].get<size_t>());
  for (const auto& w : v.report.warnings) std::printf("  warning: %s\n", w.c_str());
  if (v.report.ok()) {
    std::printf("  valid: yes\n");
  } else {
    std::printf("  valid: no\n");
    for (const auto& p : v.report.problems)
      std::printf("    %s: %s\n", error_code_name(p.code), p.message.c_str());
  }
}

int run_inspect(const InspectArgs& args) {
  auto read = read_mesh(args.input);
  if (!read) return fail_error(read.error());
  Context ctx;
  ValidateOptions vopts;
  vopts.max_labels = args.max_labels;
  vopts.check_self_intersections = !args.no_self_intersections;
  vopts.allow_single_label = args.allow_single_label;
  vopts.repair = args.repair;
  const size_t input_vertices = read->mesh.num_vertices();
  ValidationResult v = validate(std::move(read.value()), vopts, ctx);
  const json j = inspect_json(args.input, input_vertices, v);
  if (args.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    print_text(j, v);
  }
  if (!v.report.ok()) return exit_code(v.report.first_error());
  return 0;
}

}  // namespace

CommandRun add_inspect_command(CLI::App& app) {
  auto args = std::make_shared<InspectArgs>();
  InspectArgs& ia = *args;
  auto* inspect = app.add_subcommand("inspect",
                                     "Counts, labels, patches, bounding box, volume and "
                                     "a validity verdict for a mesh file");
  inspect->add_option("INPUT", ia.input, "Mesh file (obj, ply, off, stl, 3mf, drc)")->required();
  inspect->add_flag("--json", ia.json, "Print JSON for machines");
  inspect->add_option("--max-labels", ia.max_labels, "Refuse more distinct labels than this")
      ->capture_default_str();
  inspect->add_flag("--no-self-intersection-check", ia.no_self_intersections,
                    "Skip the O(F log F) self-intersection test");
  inspect->add_flag("--allow-single-label", ia.allow_single_label,
                    "Accept a mesh with one label (else SINGLE_LABEL: nothing to segment)");
  inspect->add_flag("--repair", ia.repair,
                    "Repair with CGAL first (zero-area faces, small holes, self-intersections) "
                    "and inspect the result");
  return [args, inspect]() -> std::optional<int> {
    if (!*inspect) return std::nullopt;
    return run_inspect(*args);
  };
}

}  // namespace volseg::cli
