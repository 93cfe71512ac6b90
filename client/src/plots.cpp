#include "plots.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <limits>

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

// PNG without zlib: the image data goes into stored (uncompressed) deflate
// blocks, which every PNG reader accepts.
uint32_t crc32(const uint8_t* data, size_t n, uint32_t crc = 0) {
  static const auto table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (size_t i = 0; i < n; ++i) crc = table[(crc ^ data[i]) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

void put_u32(std::vector<uint8_t>& out, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out.push_back(static_cast<uint8_t>(v >> s));
}

void put_chunk(std::vector<uint8_t>& out, const char* type, const std::vector<uint8_t>& data) {
  put_u32(out, static_cast<uint32_t>(data.size()));
  std::vector<uint8_t> body(type, type + 4);
  body.insert(body.end(), data.begin(), data.end());
  out.insert(out.end(), body.begin(), body.end());
  put_u32(out, crc32(body.data(), body.size()));
}

std::vector<uint8_t> encode_png(const std::vector<uint8_t>& rgb, int w, int h) {
  std::vector<uint8_t> raw;  // filter byte 0 before every row
  raw.reserve(static_cast<size_t>(h) * (3 * w + 1));
  for (int y = 0; y < h; ++y) {
    raw.push_back(0);
    raw.insert(raw.end(), rgb.begin() + static_cast<std::ptrdiff_t>(3) * w * y,
               rgb.begin() + static_cast<std::ptrdiff_t>(3) * w * (y + 1));
  }
  std::vector<uint8_t> z{0x78, 0x01};
  for (size_t pos = 0; pos < raw.size() || pos == 0;) {
    const size_t n = std::min<size_t>(65535, raw.size() - pos);
    const bool last = pos + n == raw.size();
    z.push_back(last ? 1 : 0);
    z.push_back(static_cast<uint8_t>(n));
    z.push_back(static_cast<uint8_t>(n >> 8));
    z.push_back(static_cast<uint8_t>(~n));
    z.push_back(static_cast<uint8_t>(~n >> 8));
    z.insert(z.end(), raw.begin() + static_cast<std::ptrdiff_t>(pos),
             raw.begin() + static_cast<std::ptrdiff_t>(pos + n));
    pos += n;
    if (last) break;
  }
  uint32_t a = 1, b = 0;  // Adler-32 of the uncompressed data
  for (uint8_t c : raw) a = (a + c) % 65521, b = (b + a) % 65521;
  put_u32(z, (b << 16) | a);
  std::vector<uint8_t> png{0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  std::vector<uint8_t> ihdr;
  put_u32(ihdr, static_cast<uint32_t>(w));
  put_u32(ihdr, static_cast<uint32_t>(h));
  ihdr.insert(ihdr.end(), {8, 2, 0, 0, 0});  // 8-bit RGB, deflate, no filter, no interlace
  put_chunk(png, "IHDR", ihdr);
  put_chunk(png, "IDAT", z);
  put_chunk(png, "IEND", {});
  return png;
}

}  // namespace

Status write_exploded_png(const std::vector<AttributedMesh>& parts,
                          const std::filesystem::path& path, int width, int height) {
  if (width < 16 || height < 16 || width > 8192 || height > 8192)
    return make_error(ErrorCode::kInvalidOption, "exploded.png: size must be 16..8192 pixels");
  // View basis: looking along -eye; right and up span the image plane.
  const double az = -50 * M_PI / 180, el = 25 * M_PI / 180;
  const Vec3 eye{std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
  const Vec3 right{-std::sin(az), std::cos(az), 0};
  const Vec3 up{eye[1] * right[2] - eye[2] * right[1], eye[2] * right[0] - eye[0] * right[2],
                eye[0] * right[1] - eye[1] * right[0]};
  auto dot = [](const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
  double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
  for (const auto& m : parts)
    for (const Vec3& p : m.mesh.positions) {
      xmin = std::min(xmin, dot(p, right)), xmax = std::max(xmax, dot(p, right));
      ymin = std::min(ymin, dot(p, up)), ymax = std::max(ymax, dot(p, up));
    }
  if (xmin > xmax) return make_error(ErrorCode::kInvalidOption, "exploded.png: no vertices");
  const double margin = 0.05;
  const double scale = std::min((1 - 2 * margin) * width / std::max(xmax - xmin, 1e-12),
                                (1 - 2 * margin) * height / std::max(ymax - ymin, 1e-12));
  const double ox = 0.5 * (width - scale * (xmax - xmin)), oy = 0.5 * (height - scale * (ymax - ymin));
  std::vector<uint8_t> rgb(static_cast<size_t>(3) * width * height, 255);
  std::vector<double> depth(static_cast<size_t>(width) * height,
                            -std::numeric_limits<double>::infinity());
  const Vec3 light{0.3 * eye[0] + 0.5 * up[0] + 0.2 * right[0],
                   0.3 * eye[1] + 0.5 * up[1] + 0.2 * right[1],
                   0.3 * eye[2] + 0.5 * up[2] + 0.2 * right[2]};
  const double ll = std::sqrt(dot(light, light));
  for (const auto& m : parts) {
    for (size_t f = 0; f < m.mesh.num_faces(); ++f) {
      const Tri& t = m.mesh.triangles[f];
      std::array<std::array<double, 3>, 3> s{};  // pixel x, pixel y, depth (larger: nearer)
      for (int k = 0; k < 3; ++k) {
        const Vec3& p = m.mesh.positions[t[k]];
        s[k] = {ox + scale * (dot(p, right) - xmin), height - (oy + scale * (dot(p, up) - ymin)),
                dot(p, eye)};
      }
      const Vec3 &a = m.mesh.positions[t[0]], &b = m.mesh.positions[t[1]], &c = m.mesh.positions[t[2]];
      const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
      const Vec3 n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
      const double nl = std::sqrt(dot(n, n));
      if (nl == 0) continue;
      const double shade = 0.35 + 0.65 * std::fabs(dot(n, light)) / (nl * ll);
      const PaletteEntry* e = m.palette.find(m.mesh.face_labels[f]);
      const Rgba col = e ? e->color : default_color(m.mesh.face_labels[f]);
      const double area = (s[1][0] - s[0][0]) * (s[2][1] - s[0][1]) -
                          (s[2][0] - s[0][0]) * (s[1][1] - s[0][1]);
      if (area == 0) continue;
      const int x0 = std::max(0, static_cast<int>(std::floor(std::min({s[0][0], s[1][0], s[2][0]}))));
      const int x1 = std::min(width - 1, static_cast<int>(std::ceil(std::max({s[0][0], s[1][0], s[2][0]}))));
      const int y0 = std::max(0, static_cast<int>(std::floor(std::min({s[0][1], s[1][1], s[2][1]}))));
      const int y1 = std::min(height - 1, static_cast<int>(std::ceil(std::max({s[0][1], s[1][1], s[2][1]}))));
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          const double px = x + 0.5, py = y + 0.5;
          const double w0 = ((s[1][0] - px) * (s[2][1] - py) - (s[2][0] - px) * (s[1][1] - py)) / area;
          const double w1 = ((s[2][0] - px) * (s[0][1] - py) - (s[0][0] - px) * (s[2][1] - py)) / area;
          const double w2 = 1 - w0 - w1;
          if (w0 < 0 || w1 < 0 || w2 < 0) continue;
          const double z = w0 * s[0][2] + w1 * s[1][2] + w2 * s[2][2];
          const size_t i = static_cast<size_t>(y) * width + x;
          if (z <= depth[i]) continue;
          depth[i] = z;
          rgb[3 * i] = static_cast<uint8_t>(col.r * shade);
          rgb[3 * i + 1] = static_cast<uint8_t>(col.g * shade);
          rgb[3 * i + 2] = static_cast<uint8_t>(col.b * shade);
        }
    }
  }
  const std::vector<uint8_t> png = encode_png(rgb, width, height);
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  if (!out) return make_error(ErrorCode::kIoError, "cannot write " + path.string());
  return {};
}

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
