// Writing a segmentation to a directory: one mesh file per part, an
// assembly.3mf with every part as a separate coloured object, optionally an
// exploded.3mf (each part moved out along its extraction direction), and
// report.json (schema: docs/report.md).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "volseg/delivery.h"
#include "volseg/io.h"
#include "volseg/pipeline.h"
#include "volseg/plate.h"

namespace volseg {

struct ExportOptions {
  MeshFormat format = MeshFormat::kStl;  // part files: stl, ply, obj, 3mf or drc
  WriteOptions write;                    // binary/ascii, Draco quantization
  std::string input_file;                // recorded in report.json
  bool assembly_3mf = true;              // also write assembly.3mf
  bool exploded = false;                 // also write exploded.3mf (needs the extraction plan)
  double exploded_factor = 0.5;          // the first part off moves this × model diagonal
  bool plate = false;                    // also write plate.3mf: parts oriented and arranged
                                         // for printing (plate.h; plate-2.3mf ... when one bed is full)
  PlateOptions plate_options;            // the bed and the orientation thresholds
  bool check_delivery = true;            // read every part file back and check it (delivery.h)
  DeliveryOptions delivery;              // its tolerances
};

struct ExportResult {
  std::vector<std::filesystem::path> part_files;  // in part order
  std::filesystem::path assembly, report;
  std::filesystem::path exploded;  // empty unless ExportOptions::exploded
  std::vector<std::filesystem::path> plates;  // plate.3mf, plate-2.3mf, ... (ExportOptions::plate)
  PlateLayout plate;               // each part's placement (ExportOptions::plate)
  DeliveryCheck delivery;          // the part files as read back (empty when not checked)
  double seconds = 0;
};

// File name of part i: "part-<ii>-<label name>.<ext>", the name reduced to
// [a-z0-9-] so that it is safe on every file system.
std::string part_file_name(const Segmentation& seg, size_t part, MeshFormat format);

// One part as a single-label attributed mesh (its palette entry included).
AttributedMesh part_mesh(const Segmentation& seg, size_t part);

// Every part moved by its placement on its plate, one list per plate, as
// part_mesh does (layout from plan_plates on seg.parts).
std::vector<std::vector<AttributedMesh>> plate_part_meshes(const Segmentation& seg,
                                                           const PlateLayout& layout);

// Every part moved out along its extraction direction (extract.h's
// exploded_view), as part_mesh does. kInvalidOption without a plan.
Result<std::vector<AttributedMesh>> exploded_part_meshes(const Segmentation& seg, double factor);

Result<ExportResult> export_segmentation(const Segmentation& seg, const SegmentOptions& options,
                                         const ExportOptions& export_options,
                                         const std::filesystem::path& outdir);

// report.json's text. part_files may be empty (no files written, e.g. a
// server job before export); export_seconds is recorded under timings_s;
// delivery (when given) is recorded under "delivery", plate (when given)
// under "plate" and in each part's "plate" entry.
std::string report_json(const Segmentation& seg, const SegmentOptions& options,
                        const std::string& input_file,
                        const std::vector<std::string>& part_files, double export_seconds,
                        const DeliveryCheck* delivery = nullptr,
                        const PlateLayout* plate = nullptr);

}  // namespace volseg
