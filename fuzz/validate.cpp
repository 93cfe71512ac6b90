// validate() on a small mesh decoded from the bytes (layout below), so that
// the fuzzer reaches every check: coincident points, shared and repeated
// indices, indices out of range, NaN and infinity, many labels.
//   byte 0        n, the number of vertices (0..255)
//   byte 1        flags: bit 0 skips the self-intersection test, bit 1 sets
//                 max_labels to 2, bit 2 turns on the parallel path
//   3n bytes      coordinates, int8 each in mm (-128: NaN, 127: +inf)
//   4 bytes each  a triangle: three vertex indices (>= n is out of range) and a label
#include <cmath>
#include <limits>

#include "harness.h"
#include "support.h"
#include "volseg/validate.h"

namespace {

double coordinate(uint8_t b) {
  const auto v = static_cast<int8_t>(b);
  if (v == -128) return std::numeric_limits<double>::quiet_NaN();
  if (v == 127) return std::numeric_limits<double>::infinity();
  return v;
}

}  // namespace

VOLSEG_FUZZ_TARGET(validate) {
  using namespace volseg;
  if (size < 2) return 0;
  const size_t n = data[0];
  const uint8_t flags = data[1];
  if (size < 2 + 3 * n) return 0;
  AttributedMesh m;
  for (size_t i = 0; i < n; ++i) {
    const uint8_t* p = data + 2 + 3 * i;
    m.mesh.positions.push_back({coordinate(p[0]), coordinate(p[1]), coordinate(p[2])});
  }
  for (size_t at = 2 + 3 * n; at + 4 <= size; at += 4) {
    m.mesh.triangles.push_back({data[at], data[at + 1], data[at + 2]});
    m.mesh.face_labels.push_back(data[at + 3] % 8);
  }
  complete_palette(m.mesh, m.palette);
  ValidateOptions options;
  options.check_self_intersections = !(flags & 1);
  if (flags & 2) options.max_labels = 2;
  options.parallel = (flags & 4) != 0;
  Context ctx;
  const size_t faces = m.mesh.triangles.size();
  ValidationResult v = validate(std::move(m), options, ctx);
  if (v.report.ok()) {
    fuzz::check_mesh(v.mesh, "validate");
    if (v.mesh.mesh.triangles.size() != faces) fuzz::fuzz_fail("validate changed the face count");
    if (v.report.components == 0) fuzz::fuzz_fail("a valid mesh with no components");
    // A closed sheet (a triangle and its reverse) is refused with or without
    // the self-intersection test (crashes/validate/ holds two such inputs).
    if (!(v.report.volume_mm3 > 0)) fuzz::fuzz_fail("a valid mesh of volume " + std::to_string(v.report.volume_mm3));
  } else {
    for (const ValidationProblem& p : v.report.problems) {
      if (p.message.empty()) fuzz::fuzz_fail("a problem without a message");
      if (!is_input_error(p.code))
        fuzz::fuzz_fail(std::string("validate gave ") + error_code_name(p.code) + ": " + p.message);
    }
  }
  return 0;
}
