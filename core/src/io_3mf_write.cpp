// 3MF writing: the model XML and a zip, written directly (lib3mf 1.8.1 cannot
// write the slicers' attributes). Labels are written twice: as 3MF
// basematerials (any 3MF reader shows the colours) and as PrusaSlicer paint,
// `slic3rpe:mmu_segmentation` with one extruder per label, with the extruder
// colours in Metadata/Slic3r_PE.config, so PrusaSlicer slices a labelled file
// with one extruder per label. Our own comment lines in that config
// (`; volseg_label L #rrggbbaa name`, the k-th for extruder k) bring the label
// values and names back on reading.
#include <charconv>
#include <map>
#include <string>

#include "detail/io_formats.h"
#include "detail/slicer_paint.h"
#include "detail/zip_archive.h"

namespace volseg::detail {
namespace {

constexpr uint32_t kMaxExtruders = 255;  // PrusaSlicer's paint holds states up to 272

std::string xml_escape(std::string_view s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += c;
    }
  }
  return out;
}

void append_float(std::string& out, double v) {
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, static_cast<float>(v));
  out.append(buf, r.ptr);
}

void append_uint(std::string& out, uint64_t v) {
  char buf[24];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

std::string hex_rgb(Rgba c, bool alpha) {
  std::string h = to_hex(c);  // "#rrggbbaa"
  for (char& ch : h) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  return alpha ? h : h.substr(0, 7);
}

// Every distinct palette entry (label, name, colour) of the parts, in order of
// first appearance: extruder k + 1 is table[k]. Parts with different palettes
// that reuse a label value get different extruders. Also each part's map from
// label to table index.
struct ExtruderTable {
  std::vector<PaletteEntry> entries;
  std::vector<std::map<uint32_t, uint32_t>> index_of;  // per part
};

ExtruderTable extruder_table(const std::vector<NamedPart>& parts) {
  ExtruderTable t;
  for (const auto& p : parts) {
    Palette pal = p.mesh->palette;
    complete_palette(p.mesh->mesh, pal);
    auto& index = t.index_of.emplace_back();
    for (auto e : pal.entries) {
      if (e.name.empty()) e.name = "label " + std::to_string(e.label);
      size_t k = 0;
      while (k < t.entries.size() && !(t.entries[k].label == e.label && t.entries[k].name == e.name &&
                                       t.entries[k].color == e.color))
        ++k;
      if (k == t.entries.size()) t.entries.push_back(e);
      index[e.label] = static_cast<uint32_t>(k);
    }
  }
  return t;
}

void append_object(std::string& x, uint64_t id, const NamedPart& part,
                   const std::map<uint32_t, uint32_t>& index_of) {
  const TriMesh& m = part.mesh->mesh;
  x += "  <object id=\"";
  append_uint(x, id);
  x += "\" type=\"model\" name=\"" + xml_escape(part.name) + "\" pid=\"1\" pindex=\"";
  append_uint(x, m.face_labels.empty() ? 0 : index_of.at(m.face_labels[0]));
  x += "\">\n   <mesh>\n    <vertices>\n";
  for (const Vec3& p : m.positions) {
    x += "     <vertex x=\"";
    append_float(x, p[0]);
    x += "\" y=\"";
    append_float(x, p[1]);
    x += "\" z=\"";
    append_float(x, p[2]);
    x += "\"/>\n";
  }
  x += "    </vertices>\n    <triangles>\n";
  for (size_t f = 0; f < m.triangles.size(); ++f) {
    const uint32_t index = index_of.at(m.face_labels[f]);
    x += "     <triangle v1=\"";
    append_uint(x, m.triangles[f][0]);
    x += "\" v2=\"";
    append_uint(x, m.triangles[f][1]);
    x += "\" v3=\"";
    append_uint(x, m.triangles[f][2]);
    x += "\" pid=\"1\" p1=\"";
    append_uint(x, index);
    x += "\" slic3rpe:mmu_segmentation=\"" + encode_paint_state(index + 1) + "\"/>\n";
  }
  x += "    </triangles>\n   </mesh>\n  </object>\n";
}

std::string model_xml(const std::vector<NamedPart>& parts, const ExtruderTable& table) {
  std::string x =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<model unit=\"millimeter\" xml:lang=\"en-US\" "
      "xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\" "
      "xmlns:slic3rpe=\"http://schemas.slic3r.org/3mf/2017/06\">\n"
      " <metadata name=\"Application\">volseg</metadata>\n"
      " <metadata name=\"slic3rpe:Version3mf\">1</metadata>\n"
      " <metadata name=\"slic3rpe:MmPaintingVersion\">1</metadata>\n"
      " <resources>\n  <basematerials id=\"1\">\n";
  for (const auto& e : table.entries)
    x += "   <base name=\"" + xml_escape(e.name) + "\" displaycolor=\"" + hex_rgb(e.color, true) + "\"/>\n";
  x += "  </basematerials>\n";
  for (size_t i = 0; i < parts.size(); ++i) append_object(x, i + 2, parts[i], table.index_of[i]);
  x += " </resources>\n <build>\n";
  for (size_t i = 0; i < parts.size(); ++i) {
    x += "  <item objectid=\"";
    append_uint(x, i + 2);
    x += "\" printable=\"1\"/>\n";
  }
  x += " </build>\n</model>\n";
  return x;
}

std::string prusa_config(const std::vector<PaletteEntry>& table) {
  std::string colours, names;
  for (size_t i = 0; i < table.size(); ++i) {
    if (i) colours += ';', names += ';';
    colours += "\"" + hex_rgb(table[i].color, false) + "\"";
    std::string n;
    for (char c : table[i].name) n += (c == '"' || c == '\\') ? std::string("\\") + c : std::string(1, c);
    names += "\"" + n + "\"";
  }
  std::string s = "; generated by volseg: one extruder per label\n";
  for (const auto& e : table) s += "; " + palette_comment(e) + "\n";
  s += "; extruder_colour = " + colours + "\n";
  s += "; filament_colour = " + colours + "\n";
  return s;
}

std::string prusa_model_config(const std::vector<NamedPart>& parts) {
  std::string s = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<config>\n";
  for (size_t i = 0; i < parts.size(); ++i) {
    const size_t nt = parts[i].mesh->mesh.triangles.size();
    s += " <object id=\"" + std::to_string(i + 2) + "\" instances_count=\"1\">\n";
    s += "  <metadata type=\"object\" key=\"name\" value=\"" + xml_escape(parts[i].name) + "\"/>\n";
    s += "  <metadata type=\"object\" key=\"extruder\" value=\"1\"/>\n";
    s += "  <volume firstid=\"0\" lastid=\"" + std::to_string(nt == 0 ? 0 : nt - 1) + "\">\n";
    s += "   <metadata type=\"volume\" key=\"name\" value=\"" + xml_escape(parts[i].name) + "\"/>\n";
    s += "  </volume>\n </object>\n";
  }
  return s + "</config>\n";
}

const char* kContentTypes =
    "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    "<Types xmlns=\"http://schemas.openxmlformats.org/package/2006/content-types\">"
    "<Default Extension=\"rels\" ContentType=\"application/vnd.openxmlformats-package.relationships+xml\"/>"
    "<Default Extension=\"model\" ContentType=\"application/vnd.ms-package.3dmanufacturing-3dmodel+xml\"/>"
    "</Types>\n";
const char* kRels =
    "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    "<Relationships xmlns=\"http://schemas.openxmlformats.org/package/2006/relationships\">"
    "<Relationship Target=\"/3D/3dmodel.model\" Id=\"rel-1\" "
    "Type=\"http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel\"/></Relationships>\n";

}  // namespace

Result<std::string> write_3mf(const std::vector<NamedPart>& parts) {
  const ExtruderTable table = extruder_table(parts);
  if (table.entries.size() > kMaxExtruders)
    return make_error(ErrorCode::kInvalidOption, "3MF: " + std::to_string(table.entries.size()) +
                                                     " labels; slicer paint holds at most " +
                                                     std::to_string(kMaxExtruders) + " extruders");
  return write_zip({{"[Content_Types].xml", kContentTypes},
                    {"_rels/.rels", kRels},
                    {"3D/3dmodel.model", model_xml(parts, table)},
                    {"Metadata/Slic3r_PE.config", prusa_config(table.entries)},
                    {"Metadata/Slic3r_PE_model.config", prusa_model_config(parts)}});
}

}  // namespace volseg::detail
