// TetGen on one input as discretize() runs it: the measured surface, the
// boundary choice and its reason, the switches, the count against the
// target, and the time, per target (docs/method.md §3.1 "Size"; bench/README.md).
//
//   tetgen_probe MESH [--ratio Q] [--boundary auto|refine|keep] TARGET...
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "tetrahedralize/surface_features.h"
#include "tetrahedralize/tetgen_plan.h"
#include "volseg/discretize.h"
#include "volseg/io.h"

using namespace volseg;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: tetgen_probe MESH [--ratio Q] [--boundary auto|refine|keep] [--dry] TARGET...\n");
    return 2;
  }
  auto m = read_mesh(argv[1]);
  if (!m) {
    std::fprintf(stderr, "%s\n", m.error().to_string().c_str());
    return 1;
  }
  DiscretizeOptions o;
  std::vector<uint64_t> targets;
  bool dry = false;  // only the choice, no TetGen
  for (int i = 2; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--ratio") && i + 1 < argc) o.radius_edge_ratio = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--dry")) dry = true;
    else if (!std::strcmp(argv[i], "--boundary") && i + 1 < argc) {
      std::string b = argv[++i];
      o.boundary = b == "keep" ? TetgenBoundary::kKeep : b == "refine" ? TetgenBoundary::kRefine
                                                                         : TetgenBoundary::kAuto;
    } else targets.push_back(std::strtoull(argv[i], nullptr, 10));
  }
  const auto f = tetra::measure_surface(m->mesh);
  std::printf("V %.0f mm3, S %.0f mm2, %zu faces, edges %.3g..%.3g (median %.3g) mm, smallest corner "
              "%.2f deg, %zu slivers\n",
              f.volume_mm3, f.area_mm2, f.faces, f.edge_min_mm, f.edge_max_mm, f.edge_median_mm,
              f.min_angle_deg, f.sliver_faces);
  for (uint64_t t : targets) {
    o.target_tets = t;
    if (dry) {
      const double a = tetra::max_volume_for(tetra::Boundary::kRefine, f, t / tetra::kSplitGrowth,
                                             o.radius_edge_ratio);
      const auto c = tetra::choose_boundary(f, tetra::tet_edge_for(a));
      std::printf("target %llu: %s%s: %s\n", (unsigned long long)t, c.race ? "race, prefer " : "",
                  tetra::boundary_name(c.boundary), c.reason.c_str());
      continue;
    }
    Context ctx;
    DiscretizeStats st;
    const auto t0 = std::chrono::steady_clock::now();
    auto r = run_tetgen(m->mesh, o, ctx, &st);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!r) {
      std::printf("target %llu: FAILED %s\n", (unsigned long long)t, r.error().to_string().c_str());
      continue;
    }
    std::printf("target %llu: %zu tets (x1.1 = %.2f of target) in %.2f s (TetGen %.2f s), -%s, %s, "
                "attempts %d, discarded %.2f s, race loser %.2f s%s\n  reason: %s\n",
                (unsigned long long)t, r->num_tets(), 1.1 * r->num_tets() / t, s, st.tetgen_seconds,
                st.tetgen_switches.c_str(), st.tetgen_boundary.c_str(), st.tetgen_attempts,
                st.discarded_seconds, st.race_loser_seconds, st.recalibrated ? ", recalibrated" : "",
                st.tetgen_choice_reason.c_str());
    for (const auto& w : ctx.warnings()) std::printf("  warning: %s\n", w.c_str());
    std::fflush(stdout);
  }
}
