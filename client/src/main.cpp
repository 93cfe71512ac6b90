// volseg: the command line. Local commands run the core in this process;
// exit codes: 0 success, 2 bad input or options, 1 any other failure
// (cli_errors.h).
#include <CLI/CLI.hpp>

#include "cli_errors.h"
#include "health_command.h"
#include "local_commands.h"
#include "remote_commands.h"

int main(int argc, char** argv) {
  using namespace volseg;
  CLI::App app{
      "volseg: split a coloured (multi-material) closed mesh into single-colour solid "
      "parts that print separately and assemble (see README.md)."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "volseg 0.1.0");

  const cli::CommandRun local[] = {
      cli::add_inspect_command(app),  // counts, labels, validity
      cli::add_segment_command(app),  // the pipeline in this process
      cli::add_fixture_command(app), cli::add_paint_command(app), cli::add_convert_command(app)};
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
  for (const cli::CommandRun& run : local)
    if (auto rc = run()) return *rc;
  return 1;
}
