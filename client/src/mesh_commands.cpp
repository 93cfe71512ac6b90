// `volseg fixture`, `volseg paint` and `volseg convert` (local_commands.h):
// write a procedural model, label an uncoloured mesh, convert between
// formats with the labels kept.
#include <CLI/CLI.hpp>
#include <memory>
#include <string>

#include "local_commands.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"
#include "volseg/paint.h"

namespace volseg::cli {

namespace {

int write_or_fail(const std::string& path, const AttributedMesh& mesh) {
  auto st = write_mesh(path, mesh);
  if (!st) return fail_error(st.error());
  return 0;
}

AttributedMesh fixture_named(const std::string& name) {
  return name == "sphere-cap" ? fixtures::sphere_with_cap()
         : name == "cube"     ? fixtures::cube_six_colors()
         : name == "torus"    ? fixtures::torus_two_bands()
         : name == "collar"   ? fixtures::dumbbell_with_collar()
                              : fixtures::dumbbell_with_ring();
}

struct PaintArgs {
  std::string input, output, method = "geodesic";
  uint32_t labels = 4;
};

int run_paint(const PaintArgs& a) {
  auto read = read_mesh(a.input);
  if (!read) return fail_error(read.error());
  PaintOptions po;
  po.labels = a.labels;
  po.method = a.method == "bands" ? PaintMethod::kHeightBands : PaintMethod::kGeodesic;
  return write_or_fail(a.output, paint(std::move(read->mesh), po));
}

}  // namespace

CommandRun add_fixture_command(CLI::App& app) {
  auto name = std::make_shared<std::string>(), out = std::make_shared<std::string>();
  auto* cmd = app.add_subcommand("fixture", "Write a procedural test model");
  cmd->add_option("NAME", *name,
                  "sphere-cap, cube, torus, dumbbell (painted band) or collar (dumbbell "
                  "with a locked raised ring)")
      ->required()
      ->check(CLI::IsMember({"sphere-cap", "cube", "torus", "dumbbell", "collar"}));
  cmd->add_option("-o,--output", *out, "Output file (format from extension)")->required();
  return [cmd, name, out]() -> std::optional<int> {
    if (!*cmd) return std::nullopt;
    return write_or_fail(*out, fixture_named(*name));
  };
}

CommandRun add_paint_command(CLI::App& app) {
  auto a = std::make_shared<PaintArgs>();
  auto* cmd = app.add_subcommand("paint", "Label an uncoloured mesh deterministically");
  cmd->add_option("INPUT", a->input, "Mesh file")->required();
  cmd->add_option("-o,--output", a->output, "Output file (format from extension)")->required();
  cmd->add_option("--labels", a->labels, "Number of labels")->capture_default_str();
  cmd->add_option("--method", a->method,
                  "geodesic (patches from farthest seeds) or bands "
                  "(equal-count z bands)")
      ->check(CLI::IsMember({"geodesic", "bands"}))
      ->capture_default_str();
  return [cmd, a]() -> std::optional<int> {
    if (!*cmd) return std::nullopt;
    return run_paint(*a);
  };
}

CommandRun add_convert_command(CLI::App& app) {
  auto in = std::make_shared<std::string>(), out = std::make_shared<std::string>();
  auto* cmd = app.add_subcommand("convert", "Convert between mesh formats, keeping labels");
  cmd->add_option("INPUT", *in, "Mesh file")->required();
  cmd->add_option("-o,--output", *out,
                  "Output file (format from extension; .3mf keeps labels as basematerials and as "
                  "PrusaSlicer paint, one extruder per label)")
      ->required();
  return [cmd, in, out]() -> std::optional<int> {
    if (!*cmd) return std::nullopt;
    auto read = read_mesh(*in);
    if (!read) return fail_error(read.error());
    return write_or_fail(*out, read.value());
  };
}

}  // namespace volseg::cli
