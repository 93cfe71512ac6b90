// volseg: the command line. Local commands run the core in this process;
// exit codes: 0 success, 2 bad input or options, 1 any other failure.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <map>
#include <optional>

#include "cli_checks.h"
#include "health_command.h"
#include "plots.h"
#include "progress.h"
#include "remote_commands.h"
#include "volseg/export.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"
#include "volseg/paint.h"
#include "volseg/pipeline.h"
#include "volseg/regions.h"
#include "volseg/validate.h"

namespace {

using namespace volseg;
using nlohmann::json;

Context* g_context = nullptr;

void on_signal(int) {
  if (g_context) g_context->cancel();
}

int exit_code(const Error& e) { return is_input_error(e.code) ? 2 : 1; }

int fail(const Error& e) {
  std::fprintf(stderr, "volseg: error: %s\n", e.to_string().c_str());
  return exit_code(e);
}

// ---- inspect ---------------------------------------------------------------

struct InspectArgs {
  std::string input;
  bool json = false;
  uint32_t max_labels = ValidateOptions{}.max_labels;
  bool no_self_intersections = false;
  bool allow_single_label = false;
  bool repair = false;
};

int run_inspect(const InspectArgs& args) {
  auto read = read_mesh(args.input);
  if (!read) return fail(read.error());
  Context ctx;
  ValidateOptions vopts;
  vopts.max_labels = args.max_labels;
  vopts.check_self_intersections = !args.no_self_intersections;
  vopts.allow_single_label = args.allow_single_label;
  vopts.repair = args.repair;
  const size_t input_vertices = read->mesh.num_vertices();
  ValidationResult v = validate(std::move(read.value()), vopts, ctx);
  const TriMesh& m = v.mesh.mesh;

  std::map<uint32_t, size_t> faces_per_label;
  std::map<uint32_t, size_t> patches_per_label;
  for (uint32_t l : m.face_labels) faces_per_label[l]++;
  const bool topology_ok = std::none_of(v.report.problems.begin(), v.report.problems.end(),
                                        [](const ValidationProblem& p) {
                                          return p.code == ErrorCode::kIndexOutOfRange ||
                                                 p.code == ErrorCode::kNoFaces ||
                                                 p.code == ErrorCode::kParseError;
                                        });
  if (topology_ok) {
    auto regions = find_regions(m);
    if (regions)
      for (const auto& r : regions->regions) patches_per_label[r.label]++;
  }
  BoundingBox box = bounding_box(m.positions);

  json j;
  j["file"] = args.input;
  j["format"] = format_name(format_from_path(args.input));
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
                      {"patches", patches_per_label.count(label) ? patches_per_label[label] : 0}});
  }
  j["labels"] = labels;
  j["valid"] = v.report.ok();
  json problems = json::array();
  for (const auto& p : v.report.problems)
    problems.push_back({{"code", error_code_name(p.code)}, {"message", p.message}, {"where", p.where}});
  j["problems"] = problems;
  j["warnings"] = v.report.warnings;

  if (args.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("%s (%s)\n", args.input.c_str(), j["format"].get<std::string>().c_str());
    std::printf("  vertices %zu, faces %zu, components %zu\n", input_vertices, m.num_faces(),
                v.report.components);
    std::printf("  bounding box [%.3f %.3f %.3f] .. [%.3f %.3f %.3f] mm\n", box.min[0], box.min[1],
                box.min[2], box.max[0], box.max[1], box.max[2]);
    std::printf("  volume %.3f mm^3, area %.3f mm^2\n", j["volume_mm3"].get<double>(),
                j["area_mm2"].get<double>());
    std::printf("  labels %zu:\n", faces_per_label.size());
    for (const auto& l : labels)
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
  if (!v.report.ok()) return exit_code(v.report.first_error());
  return 0;
}

// ---- segment ---------------------------------------------------------------

struct SegmentArgs {
  std::string input, outdir, format = "stl", proposal = "harmonic";
  uint64_t target_tets = DiscretizeOptions{}.target_tets;
  double max_edge = 0;
  double radius_edge_ratio = DiscretizeOptions{}.radius_edge_ratio;
  uint32_t rbf_max_points = PartitionOptions{}.rbf_max_control_points;
  uint64_t seed = SegmentOptions{}.seed;
  uint32_t max_labels = ValidateOptions{}.max_labels;
  std::string smoothing = "de";
  std::string interface = PartitionOptions{}.interface == InterfaceMethod::kLevelSet ? "level-set" : "staircase";
  double min_thickness = SmoothOptions{}.min_thickness_mm;
  std::string extraction = "on";
  int max_splits = ExtractOptions{}.max_splits;
  double min_feature = ExtractOptions{}.min_feature_mm;
  double min_feature_rel = ExtractOptions{}.min_feature_rel;
  double min_edge = ExtractOptions{}.collapse_min_edge_mm;
  std::string thin_walls = PartitionOptions{}.min_thickness_mm > 0 ? "on" : "off";
  std::string flips = ExtractOptions{}.collapse_flips ? "on" : "off";
  std::string trim = ExtractOptions{}.trim ? "on" : "off";
  bool ascii = false, quiet = false, plots = false, exploded = false;
  bool allow_single_label = false, repair = false;
  bool plate = false;
  std::string bed_size = "250,210", plate_orient = "best";
  double clearance = 0;
};

// "X,Y" (mm, both positive and finite); nullopt otherwise.
std::optional<std::array<double, 2>> parse_bed_size(const std::string& text) {
  const size_t comma = text.find(',');
  if (comma == std::string::npos) return std::nullopt;
  std::array<double, 2> v{};
  const std::string parts[2] = {text.substr(0, comma), text.substr(comma + 1)};
  for (int i = 0; i < 2; ++i) {
    size_t used = 0;
    try {
      v[i] = std::stod(parts[i], &used);
    } catch (const std::exception&) {
      return std::nullopt;
    }
    if (used != parts[i].size() || !(v[i] > 0) || !std::isfinite(v[i])) return std::nullopt;
  }
  return v;
}

int run_segment(const SegmentArgs& args) {
  SegmentOptions options;
  options.validate.max_labels = args.max_labels;
  options.validate.allow_single_label = args.allow_single_label;
  options.validate.repair = args.repair;
  options.discretize.target_tets = args.target_tets;
  options.discretize.max_edge_mm = args.max_edge;
  options.discretize.radius_edge_ratio = args.radius_edge_ratio;
  options.partition.rbf_max_control_points = args.rbf_max_points;
  options.seed = args.seed;
  if (args.proposal == "harmonic") {
    options.partition.method = ProposalMethod::kHarmonic;
  } else if (args.proposal == "rbf") {
    options.partition.method = ProposalMethod::kRbf;
  } else {
    return fail(make_error(ErrorCode::kInvalidOption,
                           "--proposal must be harmonic or rbf, got '" + args.proposal + "'"));
  }
  if (args.interface == "staircase") {
    options.partition.interface = InterfaceMethod::kStaircase;
  } else if (args.interface == "level-set") {
    options.partition.interface = InterfaceMethod::kLevelSet;
  } else {
    return fail(make_error(ErrorCode::kInvalidOption,
                           "--interface must be staircase or level-set, got '" + args.interface + "'"));
  }
  if (args.smoothing == "de") {
    options.smooth.method = SmoothMethod::kDifferentialEvolution;
  } else if (args.smoothing == "fairing") {
    options.smooth.method = SmoothMethod::kFairing;
  } else if (args.smoothing == "none") {
    options.smoothing = false;
  } else {
    return fail(make_error(ErrorCode::kInvalidOption,
                           "--smoothing must be de, fairing or none, got '" + args.smoothing + "'"));
  }
  if (!(args.min_thickness >= 0))
    return fail(make_error(ErrorCode::kInvalidOption, "--min-thickness must be >= 0 mm"));
  options.smooth.min_thickness_mm = args.min_thickness;
  if (args.thin_walls != "on" && args.thin_walls != "off")
    return fail(make_error(ErrorCode::kInvalidOption,
                           "--thin-walls must be on or off, got '" + args.thin_walls + "'"));
  set_thin_walls(options, args.thin_walls == "on");
  if (args.extraction != "on" && args.extraction != "off")
    return fail(make_error(ErrorCode::kInvalidOption,
                           "--extraction must be on or off, got '" + args.extraction + "'"));
  options.extraction = args.extraction == "on";
  if (args.max_splits < 0)
    return fail(make_error(ErrorCode::kInvalidOption,
                           "--max-splits must be >= 0, got " + std::to_string(args.max_splits)));
  options.extract.max_splits = args.max_splits;
  if (!(args.min_feature >= 0) || !std::isfinite(args.min_feature))
    return fail(make_error(ErrorCode::kInvalidOption, "--min-feature must be >= 0 mm"));
  if (!(args.min_feature_rel >= 0 && args.min_feature_rel < 0.5))
    return fail(make_error(ErrorCode::kInvalidOption, "--min-feature-rel must be in [0, 0.5)"));
  options.extract.min_feature_mm = args.min_feature;
  options.extract.min_feature_rel = args.min_feature_rel;
  if (!(args.min_edge >= 0) || !std::isfinite(args.min_edge))
    return fail(make_error(ErrorCode::kInvalidOption, "--min-edge must be >= 0 mm"));
  set_min_edge(options, args.min_edge);
  if (args.flips != "on" && args.flips != "off")
    return fail(make_error(ErrorCode::kInvalidOption, "--flips must be on or off, got '" + args.flips + "'"));
  options.extract.collapse_flips = args.flips == "on";
  if (args.trim != "on" && args.trim != "off")
    return fail(make_error(ErrorCode::kInvalidOption, "--trim must be on or off, got '" + args.trim + "'"));
  options.extract.trim = args.trim == "on";
  if (args.exploded && !options.extraction)
    return fail(make_error(ErrorCode::kInvalidOption,
                           "--exploded needs the extraction plan: drop --extraction off"));
  if (!(args.clearance >= 0) || !std::isfinite(args.clearance))
    return fail(make_error(ErrorCode::kInvalidOption, "--clearance must be >= 0 mm"));
  options.clearance.clearance_mm = args.clearance;
  ExportOptions eopts;
  eopts.exploded = args.exploded;
  eopts.plate = args.plate;
  eopts.plate_options.orient = args.plate_orient == "best";
  if (auto bed = parse_bed_size(args.bed_size)) {
    eopts.plate_options.bed_x_mm = (*bed)[0];
    eopts.plate_options.bed_y_mm = (*bed)[1];
  } else {
    return fail(make_error(ErrorCode::kInvalidOption,
                           "--bed-size must be X,Y in mm (two positive numbers), got '" +
                               args.bed_size + "'"));
  }
  eopts.format = parse_format(args.format);
  if (eopts.format == MeshFormat::kUnknown)
    return fail(make_error(ErrorCode::kInvalidOption,
                           "--format must be stl, ply, obj, 3mf or drc, got '" + args.format + "'"));
  eopts.write.binary = !args.ascii;
  eopts.input_file = args.input;

  auto read = read_mesh(args.input);
  if (!read) return fail(read.error());

  Context ctx;
  cli::ProgressPrinter progress(args.quiet);
  ctx.set_progress_callback([&](std::string_view stage, double f) { progress.update(stage, f); });
  g_context = &ctx;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  auto seg = segment(std::move(read.value()), options, ctx);
  progress.finish();
  if (!seg) return fail(seg.error());
  auto exported = export_segmentation(seg.value(), options, eopts, args.outdir);
  g_context = nullptr;
  if (!exported) return fail(exported.error());

  if (args.plots) {
    auto plots = cli::write_plots(seg.value(), options.smooth.min_thickness_mm, args.outdir);
    if (!plots) return fail(plots.error());
  }
  if (args.exploded) {
    auto moved = exploded_part_meshes(seg.value(), eopts.exploded_factor);
    if (!moved) return fail(moved.error());
    auto png = cli::write_exploded_png(moved.value(), std::filesystem::path(args.outdir) / "exploded.png");
    if (!png) return fail(png.error());
  }
  for (const auto& w : seg->warnings) std::fprintf(stderr, "volseg: warning: %s\n", w.c_str());
  if (!exported->delivery.ok()) {
    // A part file a slicer would reject or repair: the files stay for inspection.
    std::fprintf(stderr, "volseg: error: a part file as written is not clean: %s\n",
                 exported->delivery.message.c_str());
    return 1;
  }
  if (options.verify && !seg->check.ok()) {
    // Never claim success that the checks did not confirm: the files stay for inspection.
    std::fprintf(stderr, "volseg: error: parts written to %s but verification failed: %s\n",
                 args.outdir.c_str(), seg->check.message.c_str());
    return 1;
  }
  if (!args.quiet) {
    std::printf("%zu parts from %llu tets in %.2f s -> %s\n", seg->parts.parts.size(),
                static_cast<unsigned long long>(seg->tets), seg->total_seconds,
                args.outdir.c_str());
    for (size_t i = 0; i < seg->parts.parts.size(); ++i) {
      const auto& p = seg->parts.parts[i];
      std::printf("  %s  volume %.1f mm^3, outer %.1f mm^2, interface %.1f mm^2\n",
                  exported->part_files[i].filename().c_str(), p.volume_mm3, p.outer_area_mm2,
                  p.interface_area_mm2);
    }
    // On stderr: stdout's summary stays the one `volseg submit` prints.
    if (options.extraction) {
      const ExtractionPlan& plan = seg->extraction;
      std::fprintf(stderr, "volseg: assembly plan %s: %s\n",
                   plan.verified ? "verified" : "NOT verified", plan.message.c_str());
    }
  }
  return 0;
}

// ---- fixture / paint / convert ----------------------------------------------

int write_or_fail(const std::string& path, const AttributedMesh& mesh) {
  auto st = write_mesh(path, mesh);
  if (!st) return fail(st.error());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"volseg: split a coloured (multi-material) closed mesh into single-colour solid "
               "parts that print separately and assemble (see README.md)."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "volseg 0.1.0");

  InspectArgs ia;
  auto* inspect = app.add_subcommand("inspect", "Counts, labels, patches, bounding box, volume and "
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

  SegmentArgs sa;
  auto* seg = app.add_subcommand("segment", "Segment a coloured mesh into single-label solid parts");
  seg->add_option("INPUT", sa.input, "Mesh file (obj, ply, off, stl, 3mf, drc)")->required();
  seg->add_option("-o,--output", sa.outdir, "Output directory (created)")->required();
  seg->add_option("--format", sa.format, "Part file format: stl, ply, obj, 3mf, drc")
      ->capture_default_str();
  seg->add_flag("--ascii", sa.ascii, "ASCII STL/PLY instead of binary");
  auto* tt = seg->add_option("--target-tets", sa.target_tets,
                             "Tetrahedra delivered (resolution; stage 1's and 4's splits included): "
                             "within about 25%, or the fewest the surface allows (with a warning)")
                 ->capture_default_str();
  seg->add_option("--max-edge", sa.max_edge, "Tet edge length in mm (overrides --target-tets)")
      ->check(cli::finite_number())
      ->excludes(tt);
  seg->add_option("--radius-edge-ratio", sa.radius_edge_ratio,
                  "TetGen -q quality bound (circumradius / shortest edge, 1.1-100): larger adds "
                  "fewer Steiner points near the surface, so fewer tets over --target-tets")
      ->check(cli::finite_number())
      ->check(CLI::Range(kMinRadiusEdgeRatio, kMaxRadiusEdgeRatio))
      ->capture_default_str();
  seg->add_option("--proposal", sa.proposal,
                  "Initial partition: harmonic (robust default) or rbf (paper §3.2 literally)")
      ->capture_default_str();
  seg->add_option("--interface", sa.interface,
                  "Interfaces from the harmonic fields: level-set (the mesh cut along their level sets, "
                  "marching tets) or staircase (whole tets, interfaces on tet faces)")
      ->capture_default_str();
  seg->add_option("--rbf-max-points", sa.rbf_max_points,
                  "Cap on RBF boundary control points per region (rbf proposal)")
      ->capture_default_str();
  seg->add_option("--smoothing", sa.smoothing,
                  "Interface smoothing (§3.3): de (the paper's differential evolution), fairing "
                  "(guarded Laplacian steps, faster) or none")
      ->capture_default_str();
  seg->add_option("--min-thickness", sa.min_thickness,
                  "Minimum wall thickness in mm: the partition grows parts to it under their "
                  "paint, and smoothing keeps interfaces this far from the outer surface")
      ->check(cli::finite_number())
      ->capture_default_str();
  seg->add_option("--thin-walls", sa.thin_walls,
                  "The partition's thickness step: on grows each part to --min-thickness under its "
                  "paint, taking tets from its neighbours (docs/method-partition.md); off keeps the "
                  "cleaned-up partition as it is")
      ->check(CLI::IsMember({"on", "off"}))
      ->capture_default_str();
  seg->add_option("--extraction", sa.extraction,
                  "Extraction refinement (§3.4): on (assembly order, a direction per part, "
                  "bi-splits of locked parts, verified collision-free) or off")
      ->check(CLI::IsMember({"on", "off"}))
      ->capture_default_str();
  seg->add_option("--max-splits", sa.max_splits,
                  "Most bi-splits extraction may make over the whole job")
      ->capture_default_str();
  seg->add_option("--min-feature", sa.min_feature,
                  "Minimum feature size of extraction's bi-split cuts (mm): a cut point this close "
                  "to an edge end goes through that end instead (docs/method.md)")
      ->capture_default_str();
  seg->add_option("--min-feature-rel", sa.min_feature_rel,
                  "The same as a fraction of the cut edge's length, for bi-split planes")
      ->capture_default_str();
  seg->add_option("--min-edge", sa.min_edge,
                  "After extraction, edges the cuts left shorter than this (mm) are collapsed, "
                  "and then part faces with an angle below 1 degree edited away, keeping the outer "
                  "surface, the parts and the plan; 0 keeps both (docs/method.md)")
      ->capture_default_str();
  seg->add_option("--flips", sa.flips,
                  "Let --min-edge's collapses flip tets inside one part (2-3 flips, edge removal) "
                  "when a collapse would turn a few tets over: on (fewer short edges left) or off "
                  "(faster stage 4)")
      ->check(CLI::IsMember({"on", "off"}))
      ->capture_default_str();
  seg->add_option("--trim", sa.trim,
                  "Before splitting a locked part, cut it to the convex hull of its painting: on "
                  "(frees flat CAD labels in windows, e.g. slide switches) or off (faster on organic "
                  "models, docs/method-extraction.md)")
      ->check(CLI::IsMember({"on", "off"}))
      ->capture_default_str();
  seg->add_flag("--exploded", sa.exploded,
                "Also write exploded.3mf and exploded.png: every part moved out along its "
                "extraction direction");
  auto* plate = seg->add_flag("--plate", sa.plate,
                               "Also write plate.3mf: every part laid flat (largest planar interface "
                               "down, else least overhang) and arranged 5 mm apart on the bed "
                               "(plate-2.3mf ... when one bed is full; docs/plate.md)");
  seg->add_option("--bed-size", sa.bed_size, "Bed size X,Y in mm for --plate")
      ->needs(plate)
      ->capture_default_str();
  seg->add_option("--plate-orient", sa.plate_orient,
                  "best (the rules above) or keep (each part as placed in the model, only dropped "
                  "onto the bed and arranged; for comparison)")
      ->check(CLI::IsMember({"best", "keep"}))
      ->needs(plate)
      ->capture_default_str();
  seg->add_option("--clearance", sa.clearance,
                  "Fit clearance in mm: each part gives up half of it across every interface, "
                  "the outer surface unchanged (docs/method.md)")
      ->check(cli::finite_number())
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  seg->add_flag("--plots", sa.plots,
                "Also write fitness.png (DE fitness history) and thickness.png (wall thickness "
                "samples) with gnuplot");
  seg->add_option("--seed", sa.seed, "Seed for anything random (results are deterministic)")
      ->capture_default_str();
  seg->add_option("--max-labels", sa.max_labels, "Refuse more distinct labels than this")
      ->capture_default_str();
  seg->add_flag("--allow-single-label", sa.allow_single_label,
                "Accept a mesh with one label and write it as one part (else SINGLE_LABEL: "
                "nothing to segment)");
  seg->add_flag("--repair", sa.repair,
                "Repair the input with CGAL before validation: zero-area faces removed, holes of "
                "up to 1000 edges filled, self-intersections re-meshed (report.json input.repair)");
  seg->add_flag("-q,--quiet", sa.quiet, "No progress and no summary");

  std::string fixture_name, fixture_out;
  auto* fixture = app.add_subcommand("fixture", "Write a procedural test model");
  fixture->add_option("NAME", fixture_name,
                      "sphere-cap, cube, torus, dumbbell (painted band) or collar (dumbbell "
                      "with a locked raised ring)")
      ->required()
      ->check(CLI::IsMember({"sphere-cap", "cube", "torus", "dumbbell", "collar"}));
  fixture->add_option("-o,--output", fixture_out, "Output file (format from extension)")->required();

  std::string paint_in, paint_out, paint_method = "geodesic";
  uint32_t paint_labels = 4;
  auto* paint_cmd = app.add_subcommand("paint", "Label an uncoloured mesh deterministically");
  paint_cmd->add_option("INPUT", paint_in, "Mesh file")->required();
  paint_cmd->add_option("-o,--output", paint_out, "Output file (format from extension)")->required();
  paint_cmd->add_option("--labels", paint_labels, "Number of labels")->capture_default_str();
  paint_cmd->add_option("--method", paint_method, "geodesic (patches from farthest seeds) or bands "
                                                  "(equal-count z bands)")
      ->check(CLI::IsMember({"geodesic", "bands"}))
      ->capture_default_str();

  std::string conv_in, conv_out;
  auto* convert = app.add_subcommand("convert", "Convert between mesh formats, keeping labels");
  convert->add_option("INPUT", conv_in, "Mesh file")->required();
  convert->add_option("-o,--output", conv_out,
                      "Output file (format from extension; .3mf keeps labels as basematerials and as "
                      "PrusaSlicer paint, one extruder per label)")
      ->required();

  cli::RemoteCommands remote;  // submit, jobs ...: through volseg-server
  remote.add_to(app);
  cli::HealthCommand health;  // health: grpc.health.v1 probe of a volseg-server
  health.add_to(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }

  if (auto rc = remote.run()) return *rc;
  if (auto rc = health.run()) return *rc;
  if (*inspect) return run_inspect(ia);
  if (*seg) return run_segment(sa);
  if (*fixture) {
    AttributedMesh m = fixture_name == "sphere-cap" ? fixtures::sphere_with_cap()
                       : fixture_name == "cube"     ? fixtures::cube_six_colors()
                       : fixture_name == "torus"    ? fixtures::torus_two_bands()
                       : fixture_name == "collar"   ? fixtures::dumbbell_with_collar()
                                                    : fixtures::dumbbell_with_ring();
    return write_or_fail(fixture_out, m);
  }
  if (*paint_cmd) {
    auto read = read_mesh(paint_in);
    if (!read) return fail(read.error());
    PaintOptions po;
    po.labels = paint_labels;
    po.method = paint_method == "bands" ? PaintMethod::kHeightBands : PaintMethod::kGeodesic;
    return write_or_fail(paint_out, paint(std::move(read->mesh), po));
  }
  if (*convert) {
    auto read = read_mesh(conv_in);
    if (!read) return fail(read.error());
    return write_or_fail(conv_out, read.value());
  }
  return 1;
}
