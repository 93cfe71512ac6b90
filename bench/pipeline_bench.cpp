// Per-stage times of the pipeline next to TetGen alone on the same input and
// switches, measured in the same run so that the ratios survive a noisy machine.
//
//   build-release/bench/volseg_bench --benchmark_filter=Pipeline
//
// Counters: seconds per stage, tets, peak RSS, and the ratios the issues set
// goals for (partition / TetGen <= 0.5 and smoothing / TetGen <= 0.5 at 1M
// tets). BM_Smoothing runs the paper's DE and the fairing option on the same
// unsmoothed parts, side by side: time, interface area and mean |H|.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <optional>
#include <string>

#include "volseg/discretize.h"
#include "volseg/io.h"
#include "volseg/paint.h"
#include "volseg/pipeline.h"
#include "volseg/smooth.h"

namespace {

using namespace volseg;

// elephant.off (libcgal-demo) scaled to a 100 mm longest side (it is about
// 1 mm across as shipped, thinner than the 1 mm minimum wall), painted with 4
// geodesic patches.
const AttributedMesh& model() {
  static AttributedMesh m = [] {
    auto read = read_mesh(std::filesystem::path(VOLSEG_TESTDATA_DIR) / "elephant.off");
    if (!read) {
      std::fprintf(stderr, "bench: %s (configure with libcgal-demo installed)\n",
                   read.error().to_string().c_str());
      std::exit(1);
    }
    TriMesh mesh = std::move(read->mesh);
    scale_to_longest_side(mesh.positions, 100);
    return paint(std::move(mesh), {PaintMethod::kGeodesic, 4});
  }();
  return m;
}

// Summed over every timing of that name (the thickness measure runs twice).
double stage(const Segmentation& s, const char* name) {
  double sum = 0;
  for (const auto& t : s.timings)
    if (t.stage == name) sum += t.seconds;
  return sum;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// TetGen alone on the validated input with the pipeline's switches (TetGen
// needs a valid input), then the whole pipeline on the same input, in one run.
// nullopt after SkipWithError.
struct Measured {
  double tetgen_alone_s = 0;
  Segmentation seg;
};
std::optional<Measured> tetgen_then_segment(benchmark::State& state, const SegmentOptions& options,
                                            Context& ctx) {
  ValidationResult v = validate(model(), options.validate, ctx);
  const auto t0 = std::chrono::steady_clock::now();
  auto alone = run_tetgen(v.mesh.mesh, options.discretize, ctx);
  const double tetgen_alone = seconds_since(t0);
  if (!alone) {
    state.SkipWithError(alone.error().to_string().c_str());
    return std::nullopt;
  }
  auto seg = segment(model(), options, ctx);
  if (!seg) {
    state.SkipWithError(seg.error().to_string().c_str());
    return std::nullopt;
  }
  state.counters["tets"] = static_cast<double>(seg->tets);
  state.counters["tetgen_alone_s"] = tetgen_alone;
  return Measured{tetgen_alone, std::move(seg.value())};
}

void BM_Pipeline(benchmark::State& state) {
  SegmentOptions options;
  options.discretize.target_tets = static_cast<uint64_t>(state.range(0));
  for (auto _ : state) {
    Context ctx;
    auto m = tetgen_then_segment(state, options, ctx);
    if (!m) return;
    const double tetgen_alone = m->tetgen_alone_s;
    const Segmentation* seg = &m->seg;
    state.counters["validate_s"] = stage(*seg, "validate");
    state.counters["discretize_s"] = stage(*seg, "tetrahedralize");
    state.counters["partition_s"] = stage(*seg, "partition");
    state.counters["parts_s"] = stage(*seg, "parts");
    state.counters["thickness_s"] = stage(*seg, "thickness");
    state.counters["smooth_s"] = stage(*seg, "smooth");
    state.counters["smooth_over_tetgen"] = stage(*seg, "smooth") / tetgen_alone;
    state.counters["verify_s"] = stage(*seg, "verify");
    state.counters["extract_s"] = stage(*seg, "extract");
    state.counters["extract_over_tetgen"] = stage(*seg, "extract") / tetgen_alone;
    state.counters["extract_splits"] = static_cast<double>(seg->extraction.splits.size());
    state.counters["extract_verified"] = seg->extraction.verified ? 1 : 0;
    state.counters["total_s"] = seg->total_seconds;
    state.counters["partition_over_tetgen"] = stage(*seg, "partition") / tetgen_alone;
    state.counters["total_over_tetgen"] = seg->total_seconds / tetgen_alone;
    state.counters["peak_rss_mb"] = peak_rss_mb();
    state.counters["verified"] = seg->check.ok() ? 1 : 0;
  }
}
BENCHMARK(BM_Pipeline)->Arg(300'000)->Arg(1'000'000)->Iterations(1)->Unit(benchmark::kSecond);

// DE (Algorithm 1) and fairing on the same unsmoothed partition, with TetGen
// alone in the same run. Area and |H| are summed / area-weighted over the
// interfaces that had free vertices.
void BM_Smoothing(benchmark::State& state) {
  SegmentOptions options;
  options.discretize.target_tets = static_cast<uint64_t>(state.range(0));
  options.smoothing = false;
  options.extraction = false;  // the partition's parts, as smoothing sees them in segment()
  options.verify = false;
  for (auto _ : state) {
    Context ctx;
    auto m = tetgen_then_segment(state, options, ctx);
    if (!m) return;
    const double tetgen_alone = m->tetgen_alone_s;
    const Segmentation* seg = &m->seg;
    std::chrono::steady_clock::time_point t0;
    for (SmoothMethod method : {SmoothMethod::kDifferentialEvolution, SmoothMethod::kFairing}) {
      const std::string name = method == SmoothMethod::kFairing ? "fairing" : "de";
      SmoothOptions sopts;
      sopts.method = method;
      t0 = std::chrono::steady_clock::now();
      auto r = smooth_interfaces(seg->tet_mesh, seg->parts, seg->input.mesh, sopts, ctx);
      const double secs = seconds_since(t0);
      if (!r) {
        state.SkipWithError(r.error().to_string().c_str());
        return;
      }
      double area0 = 0, area1 = 0, h0 = 0, h1 = 0;
      for (const auto& i : r->stats.interfaces) {
        if (i.free_vertices == 0) continue;
        area0 += i.area_before_mm2;
        area1 += i.area_after_mm2;
        h0 += i.mean_abs_h_before * i.area_before_mm2;
        h1 += i.mean_abs_h_after * i.area_after_mm2;
      }
      state.counters[name + "_s"] = secs;
      state.counters[name + "_over_tetgen"] = secs / tetgen_alone;
      state.counters[name + "_area_ratio"] = area0 > 0 ? area1 / area0 : 1;
      state.counters[name + "_abs_h_ratio"] = h0 > 0 ? (h1 / std::max(area1, 1e-300)) / (h0 / area0) : 1;
      state.counters[name + "_iterations"] = r->stats.iterations;
    }
    state.counters["peak_rss_mb"] = peak_rss_mb();
  }
}
BENCHMARK(BM_Smoothing)->Arg(300'000)->Arg(1'000'000)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
