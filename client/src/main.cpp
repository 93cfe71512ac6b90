// volseg: the command line. Local commands run the core in this process;
// exit codes: 0 success, 2 bad input or options, 1 any other failure
// (cli_errors.h).
#include <CLI/CLI.hpp>
#include <string>

#include "cli_errors.h"
#include "health_command.h"
#include "local_commands.h"
#include "remote_commands.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"
#include "volseg/paint.h"

namespace {

using namespace volseg;
using cli::fail_error;

int write_or_fail(const std::string& path, const AttributedMesh& mesh) {
  auto st = write_mesh(path, mesh);
  if (!st) return fail_error(st.error());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "volseg: split a coloured (multi-material) closed mesh into single-colour solid "
      "parts that print separately and assemble (see README.md)."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "volseg 0.1.0");

  const cli::CommandRun inspect = cli::add_inspect_command(app);  // counts, labels, validity
  const cli::CommandRun segment = cli::add_segment_command(app);  // the pipeline in this process

  std::string fixture_name, fixture_out;
  auto* fixture = app.add_subcommand("fixture", "Write a procedural test model");
  fixture
      ->add_option("NAME", fixture_name,
                   "sphere-cap, cube, torus, dumbbell (painted band) or collar (dumbbell "
                   "with a locked raised ring)")
      ->required()
      ->check(CLI::IsMember({"sphere-cap", "cube", "torus", "dumbbell", "collar"}));
  fixture->add_option("-o,--output", fixture_out, "Output file (format from extension)")
      ->required();

  std::string paint_in, paint_out, paint_method = "geodesic";
  uint32_t paint_labels = 4;
  auto* paint_cmd = app.add_subcommand("paint", "Label an uncoloured mesh deterministically");
  paint_cmd->add_option("INPUT", paint_in, "Mesh file")->required();
  paint_cmd->add_option("-o,--output", paint_out, "Output file (format from extension)")
      ->required();
  paint_cmd->add_option("--labels", paint_labels, "Number of labels")->capture_default_str();
  paint_cmd
      ->add_option("--method", paint_method,
                   "geodesic (patches from farthest seeds) or bands "
                   "(equal-count z bands)")
      ->check(CLI::IsMember({"geodesic", "bands"}))
      ->capture_default_str();

  std::string conv_in, conv_out;
  auto* convert = app.add_subcommand("convert", "Convert between mesh formats, keeping labels");
  convert->add_option("INPUT", conv_in, "Mesh file")->required();
  convert
      ->add_option("-o,--output", conv_out,
                   "Output file (format from extension; .3mf keeps labels as basematerials and as "
                   "PrusaSlicer paint, one extruder per label)")
      ->required();

  cli::RemoteCommands remote;  // submit, jobs ...: through volseg-server
  remote.add_to(app);
  cli::HealthCommand health;  // health: grpc.health.v1 probe of a volseg-server
  health.add_to(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }

  if (auto rc = remote.run()) return *rc;
  if (auto rc = health.run()) return *rc;
  if (auto rc = inspect()) return *rc;
  if (auto rc = segment()) return *rc;
  if (*fixture) {
    AttributedMesh m = fixture_name == "sphere-cap" ? fixtures::sphere_with_cap()
                       : fixture_name == "cube"     ? fixtures::cube_six_colors()
                       : fixture_name == "torus"    ? fixtures::torus_two_bands()
                       : fixture_name == "collar"   ? fixtures::dumbbell_with_collar()
                                                    : fixtures::dumbbell_with_ring();
    return write_or_fail(fixture_out, m);
  }
  if (*paint_cmd) {
    auto read = read_mesh(paint_in);
    if (!read) return fail_error(read.error());
    PaintOptions po;
    po.labels = paint_labels;
    po.method = paint_method == "bands" ? PaintMethod::kHeightBands : PaintMethod::kGeodesic;
    return write_or_fail(paint_out, paint(std::move(read->mesh), po));
  }
  if (*convert) {
    auto read = read_mesh(conv_in);
    if (!read) return fail_error(read.error());
    return write_or_fail(conv_out, read.value());
  }
  return 1;
}
