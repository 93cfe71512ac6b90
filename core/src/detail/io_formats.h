// Internal: one reader and one writer per format, plus the helpers they share.
// Only io.cpp and io_<format>.cpp include this; third-party headers stay in the
// one io_<format>.cpp that uses them.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "volseg/io.h"

namespace volseg::detail {

// The bytes to parse and where they came from (for messages and for the OBJ
// reader's MTL lookup; `dir` is empty for uploads).
struct ReadInput {
  std::string_view bytes;
  std::string source;          // path or "<memory>", first word of every message
  std::filesystem::path dir;   // directory of the file, empty when from memory
};

Result<AttributedMesh> read_obj(const ReadInput& in, const ReadOptions& options);
Result<AttributedMesh> read_ply(const ReadInput& in, const ReadOptions& options);
Result<AttributedMesh> read_off(const ReadInput& in, const ReadOptions& options);
Result<AttributedMesh> read_stl(const ReadInput& in, const ReadOptions& options);
Result<std::vector<NamedMesh>> read_3mf(const ReadInput& in, const ReadOptions& options);
Result<AttributedMesh> read_draco(const ReadInput& in, const ReadOptions& options);

// `mesh` has passed check_writable; its palette is complete and sorted.
// OBJ: the .obj text; mtl_name (may be empty) goes into its mtllib line.
std::string write_obj(const AttributedMesh& mesh, const std::string& mtl_name);
std::string write_mtl(const AttributedMesh& mesh);
std::string write_ply(const AttributedMesh& mesh, const WriteOptions& options);
std::string write_off(const AttributedMesh& mesh);
std::string write_stl(const AttributedMesh& mesh, const WriteOptions& options);
Result<std::string> write_3mf(const std::vector<NamedPart>& parts);
Result<std::string> write_draco(const AttributedMesh& mesh, const WriteOptions& options);

// ---- shared helpers (io.cpp) ----

// "<source>: <what>" with the given code.
Error io_error(ErrorCode code, const std::string& source, const std::string& what);

// A number as the shortest text that reads back as the same double ("0.1",
// "1e+300", "nan"): out-of-range values are named exactly in messages.
std::string exact_number(double v);

// kTooLarge when a header announces more vertices/faces than the options allow,
// kParseError when the remaining `available` bytes cannot hold `count` items
// of at least `min_bytes_each` bytes. Checked before anything is allocated.
Status check_count(const std::string& source, const char* what, uint64_t count, uint64_t limit,
                   uint64_t available, uint64_t min_bytes_each);

// Appends the triangles of polygon `poly` (vertex indices, already range
// checked) to `out`: ear clipping in the polygon's best-fit plane, falling
// back to a fan when the polygon is degenerate. Triangles keep the polygon's
// winding.
void triangulate_polygon(const std::vector<Vec3>& positions, const std::vector<uint32_t>& poly,
                         std::vector<Tri>& out);
// Larger polygons are fanned: ear clipping is O(n^3) in the worst case.
constexpr size_t kEarClippingMaxCorners = 256;

// Final step of every reader: palette entries for unused labels dropped,
// missing ones added, sorted by label.
void finish_palette(AttributedMesh& mesh);

// Palette lines embedded as comments by our PLY and OFF writers:
//   "volseg_label <label> <#rrggbbaa> <name>"  (the text after the comment marker)
std::string palette_comment(const PaletteEntry& e);
bool parse_palette_comment(std::string_view text, PaletteEntry& out);

// Maps face colours (or other per-face keys) to labels. A colour listed in
// `known` (from palette comments) gets that entry's label and name; any other
// distinct key gets the smallest label value not yet taken.
class ColorLabeler {
 public:
  explicit ColorLabeler(const std::vector<PaletteEntry>& known = {});
  // A face colour; new colours are named by their hex code ("#rrggbbaa").
  uint32_t label_for(Rgba c);
  // Any other key (e.g. "colormap 3", "default"); new keys are named `name`.
  uint32_t label_for_key(const std::string& key, const std::string& name, Rgba c);
  Palette take_palette();

 private:
  std::unordered_map<std::string, PaletteEntry> known_;  // hex colour -> entry
  std::unordered_set<uint32_t> reserved_;                // labels taken
  std::unordered_map<std::string, uint32_t> label_of_;   // key -> label
  std::unordered_map<uint32_t, uint32_t> by_rgba_;       // packed colour -> label (fast path)
  Palette palette_;
  uint32_t next_ = 0;
};

// Byte helpers for binary formats.
bool host_is_little_endian();

}  // namespace volseg::detail
