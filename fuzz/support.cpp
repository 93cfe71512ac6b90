#include "support.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "harness.h"

namespace volseg::fuzz {

void fuzz_fail(const std::string& what) {
  std::fprintf(stderr, "fuzz property broken: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

void check_mesh(const AttributedMesh& m, const char* who) {
  const TriMesh& t = m.mesh;
  const std::string w = who;
  if (t.triangles.empty()) fuzz_fail(w + ": a result without triangles");
  if (t.face_labels.size() != t.triangles.size())
    fuzz_fail(w + ": " + std::to_string(t.triangles.size()) + " triangles but " +
              std::to_string(t.face_labels.size()) + " labels");
  for (size_t f = 0; f < t.triangles.size(); ++f)
    for (uint32_t v : t.triangles[f])
      if (v >= t.positions.size())
        fuzz_fail(w + ": face " + std::to_string(f) + " names vertex " + std::to_string(v) +
                  " of " + std::to_string(t.positions.size()));
  const std::vector<uint32_t> used = used_labels(t);
  if (used.size() != m.palette.entries.size())
    fuzz_fail(w + ": " + std::to_string(used.size()) + " labels used but " +
              std::to_string(m.palette.entries.size()) + " palette entries");
  for (size_t i = 0; i < used.size(); ++i)
    if (m.palette.entries[i].label != used[i])
      fuzz_fail(w + ": palette entry " + std::to_string(i) + " has label " +
                std::to_string(m.palette.entries[i].label) + ", the used label is " +
                std::to_string(used[i]));
}

void check_refusal(const Error& e, const char* who) {
  if (e.message.empty()) fuzz_fail(std::string(who) + ": an error without a message");
  if (!is_input_error(e.code))
    fuzz_fail(std::string(who) + ": bad bytes gave a processing error " +
              error_code_name(e.code) + ": " + e.message);
}

int fuzz_read(const uint8_t* data, size_t size, MeshFormat format) {
  ReadOptions options;
  options.format = format;
  // Small limits: a header's count is checked against them and against the
  // bytes that follow before anything is allocated.
  options.max_faces = 1'000'000;
  options.max_vertices = 1'000'000;
  options.max_bytes = 16u << 20;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  auto r = read_mesh_from_memory(bytes, format, options);
  if (r) check_mesh(*r, format_name(format));
  else check_refusal(r.error(), format_name(format));
  return 0;
}

}  // namespace volseg::fuzz
