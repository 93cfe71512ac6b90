#include "plots.h"

#include <cmath>
#include <cstdlib>
#include <fstream>

namespace volseg::cli {
namespace {

Status run_gnuplot(const std::filesystem::path& script) {
  std::string cmd = "gnuplot '" + script.string() + "' 2>&1";
  int rc = std::system(cmd.c_str());
  if (rc != 0)
    return make_error(ErrorCode::kIoError,
                      "gnuplot failed on " + script.string() +
                          " (is gnuplot installed? scripts/install-deps.sh installs gnuplot-nox)");
  return {};
}

}  // namespace

Result<std::vector<std::filesystem::path>> write_plots(const Segmentation& seg,
                                                       double min_thickness_mm,
                                                       const std::filesystem::path& outdir) {
  std::vector<std::filesystem::path> written;
  // Fig. 18: fitness f* (Eq. 11) per outer iteration, one curve per interface.
  {
    auto dat = outdir / "fitness.dat";
    std::ofstream f(dat);
    for (size_t k = 0; k < seg.smoothing.interfaces.size(); ++k) {
      const auto& st = seg.smoothing.interfaces[k];
      f << "# interface " << k << " parts " << st.a << " " << st.b << "\n";
      for (size_t t = 0; t < st.fitness.size(); ++t) f << t << " " << st.fitness[t] << "\n";
      f << "\n\n";
    }
    auto gp = outdir / "fitness.gp";
    std::ofstream g(gp);
    g << "set terminal pngcairo size 900,600\nset output '" << (outdir / "fitness.png").string()
      << "'\nset title 'DE smoothing: fitness f* = A + {/Symbol g} {/Symbol S}|d_i| per interface'\n"
         "set xlabel 'outer iteration'\nset ylabel 'f* (mm^2)'\nset key outside right\n";
    if (seg.smoothing.interfaces.empty()) {
      g << "set label 'no smoothing ran' at graph 0.4, graph 0.5\nplot [0:1][0:1] 1/0 notitle\n";
    } else {
      g << "plot for [i=0:" << seg.smoothing.interfaces.size() - 1 << "] '" << dat.string()
        << "' index i with linespoints title sprintf('interface %d', i)\n";
    }
    f.close();
    g.close();
    if (auto st = run_gnuplot(gp); !st) return st.error();
    written.push_back(outdir / "fitness.png");
  }
  // Fig. 20: thickness against distance from the region boundary, per part.
  {
    auto dat = outdir / "thickness.dat";
    std::ofstream f(dat);
    for (const auto& t : seg.thickness_after) {
      f << "# part " << t.part << "\n";
      for (const auto& s : t.samples)
        if (std::isfinite(s.thickness_mm)) f << s.distance_mm << " " << s.thickness_mm << "\n";
      f << "\n\n";
    }
    auto gp = outdir / "thickness.gp";
    std::ofstream g(gp);
    g << "set terminal pngcairo size 900,600\nset output '" << (outdir / "thickness.png").string()
      << "'\nset title 'Wall thickness on contour lines (after smoothing)'\n"
         "set xlabel 'distance from the region boundary (mm)'\nset ylabel 'thickness (mm)'\n"
         "set logscale y\nset key outside right\n";
    g << "plot for [i=0:" << (seg.thickness_after.empty() ? 0 : seg.thickness_after.size() - 1)
      << "] '" << dat.string() << "' index i with points pt 7 ps 0.4 title sprintf('part %d', i), "
      << min_thickness_mm << " with lines lw 2 dt 2 title 'minimum thickness'\n";
    f.close();
    g.close();
    if (auto st = run_gnuplot(gp); !st) return st.error();
    written.push_back(outdir / "thickness.png");
  }
  return written;
}

}  // namespace volseg::cli
