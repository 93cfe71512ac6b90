// One benchmark run: one model at one resolution, volseg and the baseline,
// TetGen alone in the same process (bench/README.md has the JSON fields).
//
//   volseg_eval --input bench/inputs/armadillo.off --labels 4 --painter geodesic
//               --target-tets 300000 --name armadillo-300k --out RUN.json [--parts-dir DIR]
//
// Order, so that the peak RSS is volseg's: paint + validate, segment() (its
// TetGen child counts), record the peak; then TetGen alone with the same
// switches (timed), then the baseline on that very TetGen mesh.
#include <sys/resource.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "volseg/baseline.h"
#include "volseg/delivery.h"
#include "volseg/discretize.h"
#include "volseg/export.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"
#include "volseg/paint.h"
#include "volseg/pipeline.h"

namespace {

using namespace volseg;
using json = nlohmann::json;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// This process's own peak RSS in MiB (VmHWM), without children.
double self_peak_mb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0;
}
double children_peak_mb() {
  struct rusage r{};
  return getrusage(RUSAGE_CHILDREN, &r) == 0 ? r.ru_maxrss / 1024.0 : 0;
}

// User + system CPU seconds of the children waited for (TetGen runs in one).
double children_cpu_s() {
  struct rusage r{};
  if (getrusage(RUSAGE_CHILDREN, &r) != 0) return 0;
  auto s = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
  return s(r.ru_utime) + s(r.ru_stime);
}

double load_average() {
  std::ifstream in("/proc/loadavg");
  double l = 0;
  in >> l;
  return l;
}

int fail(const std::string& what) {
  std::fprintf(stderr, "volseg_eval: %s\n", what.c_str());
  return 1;
}

// Writes each part as STL into dir; the files, in part order.
Result<std::vector<fs::path>> write_parts(const PartSet& set, const Palette& palette, const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return make_error(ErrorCode::kIoError, "cannot create " + dir.string());
  std::vector<fs::path> files;
  for (const Part& p : set.parts) {
    AttributedMesh m;
    m.mesh = p.mesh;
    m.palette = palette;
    char name[64];
    std::snprintf(name, sizeof name, "part-%04u-label-%u.stl", p.index, p.label);
    files.push_back(dir / name);
    if (Status s = write_mesh(files.back(), m, MeshFormat::kStl); !s.ok()) return s.error();
  }
  return files;
}

// volseg segment's delivered-file check (delivery.h) of the written parts:
// what the CLI would refuse with exit 1, and issue 21's feature figures.
json delivery_figures(const DeliveryCheck& c) {
  size_t faces = 0, small = 0, own = 0, shorts = 0;
  for (const DeliveredPart& p : c.parts)
    faces += p.faces, small += p.small_angle_faces, own += p.input_small_angle_faces, shorts += p.short_edges;
  return {{"ok", c.ok()},          {"failed_parts", c.failed_parts}, {"message", c.message},
          {"faces", faces},        {"small_angle_faces", small},     {"input_small_angle_faces", own},
          {"short_edges", shorts}};
}

json stage4(const json& report) {
  // Stage 4 (extraction refinement) adds "assembly"; until it lands the fields are null.
  json out = {{"available", false}, {"verified", nullptr}, {"splits", nullptr},
              {"parts_with_direction", nullptr}};
  if (report.contains("assembly") && report["assembly"].is_object()) {
    size_t directed = 0;
    for (const json& p : report["parts"])
      if (p.contains("extraction_direction") && !p["extraction_direction"].is_null()) ++directed;
    out["parts_with_direction"] = directed;  // parts that got an extraction_direction
    const json& a = report["assembly"];
    out["available"] = true;
    if (a.contains("verified")) out["verified"] = a["verified"];
    if (a.contains("splits")) out["splits"] = a["splits"].is_array() ? json(a["splits"].size())
                                                                      : a["splits"];
  }
  return out;
}

// The command line.
struct EvalArgs {
  std::string input, name, out, parts_dir, painter = "geodesic", smoothing = "de", interface = "staircase",
      thin_walls = "on", flips = "on", outer_flips = "on", trim = ExtractOptions{}.trim ? "on" : "off",
      trim_plane = ExtractOptions{}.trim_plane ? "on" : "off";
  uint32_t labels = 4;
  uint64_t target_tets = 300'000;
  bool no_baseline = false;
  double min_thickness = 1.0;
  double min_edge = ExtractOptions{}.collapse_min_edge_mm;
  double radius_edge_ratio = DiscretizeOptions{}.radius_edge_ratio;
  double small_patch_volume = PartitionOptions{}.small_patch_volume;
  int split_clean_tries = ExtractOptions{}.split_clean_tries;
};

// The input, the run's name and files.
void add_run_flags(CLI::App& app, EvalArgs& a) {
  app.add_option("--input", a.input, "Prepared mesh (bench/inputs/*), or fixture:NAME (sphere-cap, cube, torus, dumbbell)")->required();
  app.add_option("--labels", a.labels, "Labels to paint (2-6)")->check(CLI::Range(1, 64));
  app.add_option("--painter", a.painter, "geodesic, bands, or none (keep the file's labels)")
      ->check(CLI::IsMember({"geodesic", "bands", "none"}));
  app.add_option("--name", a.name, "Run name recorded in the JSON")->required();
  app.add_option("--out", a.out, "Run JSON to write")->required();
  app.add_option("--parts-dir", a.parts_dir, "Also write each method's part STLs under DIR/{volseg,baseline}");
  app.add_flag("--no-baseline", a.no_baseline, "Only volseg and TetGen alone (scaling runs)");
}

// The pipeline's switches that a run may change.
void add_pipeline_flags(CLI::App& app, EvalArgs& a) {
  app.add_option("--target-tets", a.target_tets, "Approximate tet count");
  app.add_option("--radius-edge-ratio", a.radius_edge_ratio,
                 "TetGen -q quality bound (volseg's default 1.6; looser bounds add fewer Steiner points)")
      ->check(CLI::Range(kMinRadiusEdgeRatio, kMaxRadiusEdgeRatio));
  app.add_option("--interface", a.interface, "staircase or level-set (PartitionOptions::interface)")
      ->check(CLI::IsMember({"staircase", "level-set"}));
  app.add_option("--smoothing", a.smoothing, "de, fairing or none")
      ->check(CLI::IsMember({"de", "fairing", "none"}));
  app.add_option("--min-thickness", a.min_thickness, "Minimum wall thickness, mm");
  app.add_option("--thin-walls", a.thin_walls, "The partition's thickness step: on or off (as volseg segment)")
      ->check(CLI::IsMember({"on", "off"}));
  app.add_option("--small-patch-volume", a.small_patch_volume,
                 "Bound each patch whose hull holds at most this share of the mesh to that hull "
                 "(PartitionOptions::small_patch_volume; 0: off, the default)")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--min-edge", a.min_edge, "Collapse edges shorter than this after the plan, mm (0: off)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--outer-flips", a.outer_flips, "Coplanar flips of the parts' outer faces: on or off")
      ->check(CLI::IsMember({"on", "off"}));
  app.add_option("--flips", a.flips, "Flips for those collapses: on or off (as volseg segment)")
      ->check(CLI::IsMember({"on", "off"}));
  app.add_option("--trim", a.trim, "Stage 4's trim to the hull of a part's painting: on or off")
      ->check(CLI::IsMember({"on", "off"}));
  app.add_option("--trim-plane", a.trim_plane,
                 "Trim a locked part whose hull has too many facets along the plane of its loop "
                 "(ExtractOptions::trim_plane): on or off")
      ->check(CLI::IsMember({"on", "off"}));
  app.add_option("--split-clean-tries", a.split_clean_tries,
                 "Usable runner-up split planes cut in search of one without walls below the minimum "
                 "at the cut (ExtractOptions::split_clean_tries; 0: off)")
      ->check(CLI::Range(0, 100));
}

SegmentOptions eval_options(const EvalArgs& a) {
  SegmentOptions options;
  options.discretize.target_tets = a.target_tets;
  options.discretize.radius_edge_ratio = a.radius_edge_ratio;
  options.smooth.min_thickness_mm = a.min_thickness;
  options.smoothing = a.smoothing != "none";
  options.partition.interface = a.interface == "level-set" ? InterfaceMethod::kLevelSet : InterfaceMethod::kStaircase;
  if (a.smoothing == "fairing") options.smooth.method = SmoothMethod::kFairing;
  set_thin_walls(options, a.thin_walls == "on");
  options.partition.small_patch_volume = a.small_patch_volume;
  set_min_edge(options, a.min_edge);
  options.extract.collapse_flips = a.flips == "on";
  options.outer_flips = a.outer_flips == "on";
  options.extract.trim = a.trim == "on";
  options.extract.split_clean_tries = a.split_clean_tries;
  options.extract.trim_plane = a.trim_plane == "on";
  return options;
}

// The fixture or the file, painted unless --painter none.
Result<AttributedMesh> load_model(const EvalArgs& a) {
  AttributedMesh model;
  if (a.input.rfind("fixture:", 0) == 0) {
    // The procedural fixtures (volseg/fixtures.h), already labelled, default sizes.
    const std::string f = a.input.substr(8);
    if (f == "sphere-cap") model = fixtures::sphere_with_cap();
    else if (f == "cube") model = fixtures::cube_six_colors();
    else if (f == "torus") model = fixtures::torus_two_bands();
    else if (f == "dumbbell") model = fixtures::dumbbell_with_ring();
    else return make_error(ErrorCode::kInvalidOption, "unknown fixture " + f + " (sphere-cap, cube, torus, dumbbell)");
  } else {
    auto read = read_mesh(a.input);
    if (!read) return read.error();
    model = std::move(read.value());
  }
  if (a.painter != "none") {
    PaintOptions po;
    po.method = a.painter == "bands" ? PaintMethod::kHeightBands : PaintMethod::kGeodesic;
    po.labels = a.labels;
    model = paint(std::move(model.mesh), po);
  }
  return model;
}

// An error whose message is the whole line to print: "what" + "CODE: message".
Error in_context(const std::string& what, const Error& e) { return {e.code, what + e.to_string()}; }

// What volseg's run leaves for the rest: its JSON, its report, and the
// validated input (the segmentation itself is freed).
struct VolsegRun {
  json volseg, report;
  TriMesh validated;
  Palette palette;
};

Result<VolsegRun> run_volseg(const AttributedMesh& model, const SegmentOptions& options, const EvalArgs& a,
                             json& run, Context& ctx) {
  auto seg = segment(model, options, ctx);
  if (!seg) return in_context("segment: ", seg.error());
  const double volseg_self_peak = self_peak_mb(), volseg_child_peak = children_peak_mb();
  VolsegRun out;
  out.report = json::parse(report_json(*seg, options, a.input, {}, 0));
  const QualityFigures vq = quality_figures(seg->parts, seg->check, seg->thickness_after, a.min_thickness);
  const json st4 = stage4(out.report);
  run["input"]["volume_mm3"] = seg->validation.volume_mm3;
  run["input"]["regions"] = seg->regions.regions.size();
  json& volseg = out.volseg;
  volseg = {{"tets", seg->tets},
            {"tetgen_tets", seg->discretize.tetgen_tets},
            {"split_tets", seg->discretize.split_tets},
            {"parts", seg->parts.parts.size()},
            {"timings_s", out.report["timings_s"]},
            {"timings_cpu_s", out.report["timings_cpu_s"]},
            {"total_s", seg->total_seconds},
            {"peak_rss_mb", std::max(volseg_self_peak, volseg_child_peak)},
            {"peak_rss_self_mb", volseg_self_peak},
            {"peak_rss_tetgen_child_mb", volseg_child_peak},
            {"quality", json::parse(quality_figures_json(vq))},
            {"stage4", st4},
            {"warnings", seg->warnings},
            {"partition", out.report["partition"]},
            {"smoothing", out.report.contains("smoothing") ? out.report["smoothing"] : json(nullptr)}};
  volseg["quality"]["extractable_verified"] = st4["verified"];
  volseg["quality"]["splits"] = st4["splits"];
  if (!a.parts_dir.empty()) {
    auto files = write_parts(seg->parts, seg->input.palette, fs::path(a.parts_dir) / "volseg");
    if (!files) return in_context("", files.error());
    volseg["delivery"] = delivery_figures(check_delivered_files(*files, *seg));
  }
  out.validated = seg->input.mesh;
  out.palette = seg->input.palette;
  return out;
}

// The baseline on TetGen alone's mesh.
Result<json> run_baseline(TetMesh alone, const VolsegRun& v, const SegmentOptions& options, const EvalArgs& a,
                          double tetgen_s, Context& ctx) {
  BaselineOptions bo;
  bo.thickness = options.thickness;
  bo.thickness.min_thickness_mm = a.min_thickness;
  bo.verify = options.verify_options;
  auto base = nearest_face_baseline(std::move(alone), v.validated, bo, ctx);
  if (!base) return in_context("baseline: ", base.error());
  const QualityFigures bq = quality_figures(base->parts, base->check, base->thickness, a.min_thickness);
  json b = {{"tets", base->tet_mesh.num_tets()},
            {"parts", base->parts.parts.size()},
            {"timings_s",
             {{"tetrahedralize", tetgen_s},
              {"label", base->label_seconds},
              {"parts", base->parts_seconds},
              {"thickness", base->thickness_seconds},
              {"verify", base->verify_seconds}}},
            {"total_s", tetgen_s + base->label_seconds + base->parts_seconds},
            {"quality", json::parse(quality_figures_json(bq))}};
  b["quality"]["extractable_verified"] = nullptr;  // no assembly plan: not attempted
  b["quality"]["splits"] = 0;
  if (!a.parts_dir.empty())
    if (auto files = write_parts(base->parts, v.palette, fs::path(a.parts_dir) / "baseline"); !files)
      return in_context("", files.error());
  return b;
}

// The run's JSON, through a temporary file so that a reader never sees half of it.
int write_run(const json& run, const std::string& out) {
  const fs::path tmp = fs::path(out).concat(".tmp");
  {
    std::ofstream os(tmp);
    os << run.dump(2) << "\n";
    if (!os) return fail("cannot write " + tmp.string());
  }
  fs::rename(tmp, out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"volseg benchmark run: volseg vs the nearest-face baseline on one input"};
  EvalArgs a;
  add_run_flags(app, a);
  add_pipeline_flags(app, a);
  CLI11_PARSE(app, argc, argv);

  json run;
  run["name"] = a.name;
  run["target_tets"] = a.target_tets;
  run["radius_edge_ratio"] = a.radius_edge_ratio;
  run["machine"] = {{"hardware_threads", std::thread::hardware_concurrency()},
                    {"load_average_start", load_average()}};
  auto model = load_model(a);
  if (!model) return fail(model.error().to_string());
  run["input"] = {{"file", a.input}, {"painter", a.painter}, {"labels", used_labels(model->mesh).size()}};
  run["input"]["vertices"] = model->mesh.num_vertices();
  run["input"]["faces"] = model->mesh.num_faces();

  const SegmentOptions options = eval_options(a);
  Context ctx;
  // ---- volseg ----
  auto v = run_volseg(model.value(), options, a, run, ctx);
  if (!v) return fail(v.error().message);

  // ---- TetGen alone, same validated input and switches ----
  auto t0 = Clock::now();
  const double cpu0 = children_cpu_s();
  DiscretizeStats alone_stats;
  auto alone = run_tetgen(v->validated, options.discretize, ctx, &alone_stats);
  const double tetgen_s = since(t0), tetgen_cpu_s = children_cpu_s() - cpu0;
  if (!alone) return fail("run_tetgen: " + alone.error().to_string());
  run["tetgen_alone"] = {{"seconds", tetgen_s},
                         {"cpu_seconds", tetgen_cpu_s},
                         {"tets", alone->num_tets()},
                         {"switches", alone_stats.tetgen_switches},
                         {"attempts", alone_stats.tetgen_attempts}};
  v->volseg["total_over_tetgen"] = v->volseg["total_s"].get<double>() / tetgen_s;
  run["volseg"] = v->volseg;

  // ---- baseline on the same TetGen mesh ----
  run["baseline"] = nullptr;
  if (!a.no_baseline) {
    auto b = run_baseline(std::move(alone.value()), v.value(), options, a, tetgen_s, ctx);
    if (!b) return fail(b.error().message);
    run["baseline"] = b.value();
  }
  run["machine"]["load_average_end"] = load_average();
  run["peak_rss_process_mb"] = std::max(self_peak_mb(), children_peak_mb());
  run["volseg_report"] = v->report;
  if (int rc = write_run(run, a.out)) return rc;
  std::printf("%s: %zu tets, volseg %.1f s (TetGen alone %.1f s, ratio %.2f), %s\n", a.name.c_str(),
              static_cast<size_t>(run["volseg"]["tets"].get<uint64_t>()),
              run["volseg"]["total_s"].get<double>(), tetgen_s,
              run["volseg"]["total_over_tetgen"].get<double>(), a.out.c_str());
  return 0;
}
