// `volseg segment` (local_commands.h): the command line's options mapped
// to SegmentOptions and ExportOptions, the pipeline run with progress and
// Ctrl-C, the files written and checked, and a summary printed.
#include "local_commands.h"

#include <CLI/CLI.hpp>
#include <array>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <memory>
#include <optional>
#include <filesystem>
#include <initializer_list>
#include <string>

#include "cli_checks.h"
#include "cli_errors.h"
#include "plots.h"
#include "progress.h"
#include "volseg/export.h"
#include "volseg/io.h"
#include "volseg/pipeline.h"
#include "volseg/validate.h"

namespace volseg::cli {

namespace {

struct SegmentArgs {
  std::string input, outdir, format = "stl", proposal = "harmonic";
  uint64_t target_tets = DiscretizeOptions{}.target_tets;
  double max_edge = 0;
  double radius_edge_ratio = DiscretizeOptions{}.radius_edge_ratio;
  uint32_t rbf_max_points = PartitionOptions{}.rbf_max_control_points;
  uint64_t seed = SegmentOptions{}.seed;
  uint32_t max_labels = ValidateOptions{}.max_labels;
  std::string smoothing = "de";
  std::string interface =
      PartitionOptions{}.interface == InterfaceMethod::kLevelSet ? "level-set" : "staircase";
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


using Args = SegmentArgs;

Context* g_context = nullptr;

void on_signal(int) {
  if (g_context) g_context->cancel();
}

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

Error invalid(std::string message) {
  return make_error(ErrorCode::kInvalidOption, std::move(message));
}

// `value` as one of `choices` into `out`; otherwise an error naming the
// option and the choices ("--x must be a, b or c, got 'v'").
template <class T>
Status one_of(const char* option, const std::string& value,
              std::initializer_list<std::pair<const char*, T>> choices, T& out) {
  std::string names;
  size_t k = 0;
  for (const auto& [name, v] : choices) {
    if (value == name) {
      out = v;
      return {};
    }
    if (k > 0) names += k + 1 == choices.size() ? " or " : ", ";
    names += name;
    ++k;
  }
  return invalid(std::string(option) + " must be " + names + ", got '" + value + "'");
}

Status on_off(const char* option, const std::string& value, bool& out) {
  return one_of<bool>(option, value, {{"on", true}, {"off", false}}, out);
}

// --proposal, --interface and --smoothing: the stages' methods.
Status set_methods(const Args& args, SegmentOptions& options) {
  if (Status s = one_of<ProposalMethod>("--proposal", args.proposal,
                                        {{"harmonic", ProposalMethod::kHarmonic}, {"rbf", ProposalMethod::kRbf}},
                                        options.partition.method);
      !s.ok())
    return s;
  if (Status s = one_of<InterfaceMethod>(
          "--interface", args.interface,
          {{"staircase", InterfaceMethod::kStaircase}, {"level-set", InterfaceMethod::kLevelSet}},
          options.partition.interface);
      !s.ok())
    return s;
  std::optional<SmoothMethod> smoothing;  // nullopt: no smoothing
  if (Status s = one_of<std::optional<SmoothMethod>>(
          "--smoothing", args.smoothing,
          {{"de", SmoothMethod::kDifferentialEvolution}, {"fairing", SmoothMethod::kFairing}, {"none", std::nullopt}},
          smoothing);
      !s.ok())
    return s;
  options.smoothing = smoothing.has_value();
  if (smoothing) options.smooth.method = *smoothing;
  return {};
}

// The on/off switches.
Status set_switches(const Args& args, SegmentOptions& options) {
  bool thin_walls = false;
  if (Status s = on_off("--thin-walls", args.thin_walls, thin_walls); !s.ok()) return s;
  set_thin_walls(options, thin_walls);
  if (Status s = on_off("--extraction", args.extraction, options.extraction); !s.ok()) return s;
  if (Status s = on_off("--flips", args.flips, options.extract.collapse_flips); !s.ok()) return s;
  if (Status s = on_off("--trim", args.trim, options.extract.trim); !s.ok()) return s;
  if (args.exploded && !options.extraction)
    return invalid("--exploded needs the extraction plan: drop --extraction off");
  return {};
}

// The lengths and counts, each in its range.
Status set_numbers(const Args& args, SegmentOptions& options) {
  if (!(args.min_thickness >= 0)) return invalid("--min-thickness must be >= 0 mm");
  options.smooth.min_thickness_mm = args.min_thickness;
  if (args.max_splits < 0)
    return invalid("--max-splits must be >= 0, got " + std::to_string(args.max_splits));
  options.extract.max_splits = args.max_splits;
  if (!(args.min_feature >= 0) || !std::isfinite(args.min_feature))
    return invalid("--min-feature must be >= 0 mm");
  if (!(args.min_feature_rel >= 0 && args.min_feature_rel < 0.5))
    return invalid("--min-feature-rel must be in [0, 0.5)");
  options.extract.min_feature_mm = args.min_feature;
  options.extract.min_feature_rel = args.min_feature_rel;
  if (!(args.min_edge >= 0) || !std::isfinite(args.min_edge))
    return invalid("--min-edge must be >= 0 mm");
  set_min_edge(options, args.min_edge);
  if (!(args.clearance >= 0) || !std::isfinite(args.clearance))
    return invalid("--clearance must be >= 0 mm");
  options.clearance.clearance_mm = args.clearance;
  return {};
}

// The pipeline's options from the command line's, each checked.
Result<SegmentOptions> segment_options(const Args& args) {
  SegmentOptions options;
  options.validate.max_labels = args.max_labels;
  options.validate.allow_single_label = args.allow_single_label;
  options.validate.repair = args.repair;
  options.discretize.target_tets = args.target_tets;
  options.discretize.max_edge_mm = args.max_edge;
  options.discretize.radius_edge_ratio = args.radius_edge_ratio;
  options.partition.rbf_max_control_points = args.rbf_max_points;
  options.seed = args.seed;
  if (Status s = set_methods(args, options); !s.ok()) return s.error();
  if (Status s = set_switches(args, options); !s.ok()) return s.error();
  if (Status s = set_numbers(args, options); !s.ok()) return s.error();
  return options;
}

// The export's options from the command line's, each checked.
Result<ExportOptions> export_options(const Args& args) {
  ExportOptions eopts;
  eopts.exploded = args.exploded;
  eopts.plate = args.plate;
  eopts.plate_options.orient = args.plate_orient == "best";
  if (auto bed = parse_bed_size(args.bed_size)) {
    eopts.plate_options.bed_x_mm = (*bed)[0];
    eopts.plate_options.bed_y_mm = (*bed)[1];
  } else {
    return invalid("--bed-size must be X,Y in mm (two positive numbers), got '" + args.bed_size +
                   "'");
  }
  eopts.format = parse_format(args.format);
  if (eopts.format == MeshFormat::kUnknown)
    return invalid("--format must be stl, ply, obj, 3mf or drc, got '" + args.format + "'");
  eopts.write.binary = !args.ascii;
  eopts.input_file = args.input;

  return eopts;
}

// plots and the exploded view's picture, when asked for.
Status write_extras(const Args& args, const Segmentation& seg, const SegmentOptions& options,
                    const ExportOptions& eopts) {
  if (args.plots) {
    auto plots = write_plots(seg, options.smooth.min_thickness_mm, args.outdir);
    if (!plots) return plots.error();
  }
  if (args.exploded) {
    auto moved = exploded_part_meshes(seg, eopts.exploded_factor);
    if (!moved) return moved.error();
    auto png =
        write_exploded_png(moved.value(), std::filesystem::path(args.outdir) / "exploded.png");
    if (!png) return png.error();
  }
  return {};
}

void print_summary(const Args& args, const Segmentation& seg, const SegmentOptions& options,
                   const ExportResult& exported) {
  std::printf("%zu parts from %llu tets in %.2f s -> %s\n", seg.parts.parts.size(),
              static_cast<unsigned long long>(seg.tets), seg.total_seconds, args.outdir.c_str());
  for (size_t i = 0; i < seg.parts.parts.size(); ++i) {
    const auto& p = seg.parts.parts[i];
    std::printf("  %s  volume %.1f mm^3, outer %.1f mm^2, interface %.1f mm^2\n",
                exported.part_files[i].filename().c_str(), p.volume_mm3, p.outer_area_mm2,
                p.interface_area_mm2);
  }
  // On stderr: stdout's summary stays the one `volseg submit` prints.
  if (options.extraction) {
    const ExtractionPlan& plan = seg.extraction;
    std::fprintf(stderr, "volseg: assembly plan %s: %s\n",
                 plan.verified ? "verified" : "NOT verified", plan.message.c_str());
  }
}

// The pipeline with progress and Ctrl-C, then the files.
int run_segment(const Args& args) {
  auto options = segment_options(args);
  if (!options) return fail_error(options.error());
  auto eopts = export_options(args);
  if (!eopts) return fail_error(eopts.error());
  auto read = read_mesh(args.input);
  if (!read) return fail_error(read.error());

  Context ctx;
  ProgressPrinter progress(args.quiet);
  ctx.set_progress_callback([&](std::string_view stage, double f) { progress.update(stage, f); });
  g_context = &ctx;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  auto seg = segment(std::move(read.value()), options.value(), ctx);
  progress.finish();
  if (!seg) return fail_error(seg.error());
  auto exported = export_segmentation(seg.value(), options.value(), eopts.value(), args.outdir);
  g_context = nullptr;
  if (!exported) return fail_error(exported.error());
  if (Status s = write_extras(args, seg.value(), options.value(), eopts.value()); !s.ok())
    return fail_error(s.error());

  for (const auto& w : seg->warnings) std::fprintf(stderr, "volseg: warning: %s\n", w.c_str());
  if (!exported->delivery.ok()) {
    // A part file a slicer would reject or repair: the files stay for inspection.
    return fail_msg("a part file as written is not clean: " + exported->delivery.message);
  }
  if (options->verify && !seg->check.ok()) {
    // Never claim success that the checks did not confirm: the files stay for inspection.
    return fail_msg("parts written to " + args.outdir +
                    " but verification failed: " + seg->check.message);
  }
  if (!args.quiet) print_summary(args, seg.value(), options.value(), exported.value());
  return 0;
}

// The options in the order `segment --help` lists them: the input and the
// part files; the size; the methods; extraction; the extra outputs; the job.
void add_files(CLI::App* seg, SegmentArgs& sa) {
  seg->add_option("INPUT", sa.input, "Mesh file (obj, ply, off, stl, 3mf, drc)")->required();
  seg->add_option("-o,--output", sa.outdir, "Output directory (created)")->required();
  seg->add_option("--format", sa.format, "Part file format: stl, ply, obj, 3mf, drc")
      ->capture_default_str();
  seg->add_flag("--ascii", sa.ascii, "ASCII STL/PLY instead of binary");
}

void add_size(CLI::App* seg, SegmentArgs& sa) {
  auto* tt =
      seg->add_option("--target-tets", sa.target_tets,
                      "Tetrahedra delivered (resolution; stage 1's and 4's splits included): "
                      "within about 25%, or the fewest the surface allows (with a warning)")
          ->capture_default_str();
  seg->add_option("--max-edge", sa.max_edge, "Tet edge length in mm (overrides --target-tets)")
      ->check(finite_number())
      ->excludes(tt);
  seg->add_option("--radius-edge-ratio", sa.radius_edge_ratio,
                  "TetGen -q quality bound (circumradius / shortest edge, 1.1-100): larger adds "
                  "fewer Steiner points near the surface, so fewer tets over --target-tets")
      ->check(finite_number())
      ->check(CLI::Range(kMinRadiusEdgeRatio, kMaxRadiusEdgeRatio))
      ->capture_default_str();
}

void add_methods(CLI::App* seg, SegmentArgs& sa) {
  seg->add_option("--proposal", sa.proposal,
                  "Initial partition: harmonic (robust default) or rbf (paper §3.2 literally)")
      ->capture_default_str();
  seg->add_option(
         "--interface", sa.interface,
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
      ->check(finite_number())
      ->capture_default_str();
  seg->add_option(
         "--thin-walls", sa.thin_walls,
         "The partition's thickness step: on grows each part to --min-thickness under its "
         "paint, taking tets from its neighbours (docs/method-partition.md); off keeps the "
         "cleaned-up partition as it is")
      ->check(CLI::IsMember({"on", "off"}))
      ->capture_default_str();
}

void add_extraction(CLI::App* seg, SegmentArgs& sa) {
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
  seg->add_option(
         "--trim", sa.trim,
         "Before splitting a locked part, cut it to the convex hull of its painting: on "
         "(frees flat CAD labels in windows, e.g. slide switches) or off (faster on organic "
         "models, docs/method-extraction.md)")
      ->check(CLI::IsMember({"on", "off"}))
      ->capture_default_str();
}

void add_outputs(CLI::App* seg, SegmentArgs& sa) {
  seg->add_flag("--exploded", sa.exploded,
                "Also write exploded.3mf and exploded.png: every part moved out along its "
                "extraction direction");
  auto* plate =
      seg->add_flag("--plate", sa.plate,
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
      ->check(finite_number())
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  seg->add_flag("--plots", sa.plots,
                "Also write fitness.png (DE fitness history) and thickness.png (wall thickness "
                "samples) with gnuplot");
}

void add_job(CLI::App* seg, SegmentArgs& sa) {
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
}

}  // namespace

CommandRun add_segment_command(CLI::App& app) {
  auto args = std::make_shared<SegmentArgs>();
  auto* seg =
      app.add_subcommand("segment", "Segment a coloured mesh into single-label solid parts");
  for (auto add : {add_files, add_size, add_methods, add_extraction, add_outputs, add_job}) add(seg, *args);
  return [args, seg]() -> std::optional<int> {
    if (!*seg) return std::nullopt;
    return run_segment(*args);
  };
}

}  // namespace volseg::cli
