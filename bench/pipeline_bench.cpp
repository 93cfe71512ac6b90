// Per-stage times of the pipeline next to TetGen alone on the same input and
// switches, measured in the same run so that the ratios survive a noisy machine.
//
//   build-release/bench/volseg_bench --benchmark_filter=Pipeline
//
// Counters: seconds per stage, tets, peak RSS, and the ratios the issues set
// goals for (partition / TetGen <= 0.5 at 1M tets).
#include <benchmark/benchmark.h>

#include <filesystem>

#include "volseg/discretize.h"
#include "volseg/io.h"
#include "volseg/paint.h"
#include "volseg/pipeline.h"

namespace {

using namespace volseg;

// elephant.off (libcgal-demo) painted with 4 geodesic patches.
const AttributedMesh& model() {
  static AttributedMesh m = [] {
    auto read = read_mesh(std::filesystem::path(VOLSEG_TESTDATA_DIR) / "elephant.off");
    if (!read) {
      std::fprintf(stderr, "bench: %s (configure with libcgal-demo installed)\n",
                   read.error().to_string().c_str());
      std::exit(1);
    }
    return paint(read->mesh, {PaintMethod::kGeodesic, 4});
  }();
  return m;
}

double stage(const Segmentation& s, const char* name) {
  for (const auto& t : s.timings)
    if (t.stage == name) return t.seconds;
  return 0;
}

void BM_Pipeline(benchmark::State& state) {
  SegmentOptions options;
  options.discretize.target_tets = static_cast<uint64_t>(state.range(0));
  for (auto _ : state) {
    Context ctx;
    // TetGen alone, same input and switches (validated input first: TetGen needs it).
    ValidationResult v = validate(model(), options.validate, ctx);
    auto t0 = std::chrono::steady_clock::now();
    auto alone = run_tetgen(v.mesh.mesh, options.discretize, ctx);
    double tetgen_alone =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!alone) {
      state.SkipWithError(alone.error().to_string().c_str());
      return;
    }
    auto seg = segment(model(), options, ctx);
    if (!seg) {
      state.SkipWithError(seg.error().to_string().c_str());
      return;
    }
    state.counters["tets"] = static_cast<double>(seg->tets);
    state.counters["tetgen_alone_s"] = tetgen_alone;
    state.counters["validate_s"] = stage(*seg, "validate");
    state.counters["discretize_s"] = stage(*seg, "tetrahedralize");
    state.counters["partition_s"] = stage(*seg, "partition");
    state.counters["parts_s"] = stage(*seg, "parts");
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

}  // namespace

BENCHMARK_MAIN();
