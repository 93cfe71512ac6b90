// The commands that run the core in this process: `volseg inspect` (counts,
// labels, patches, bounding box, volume and a validity verdict, as text or
// JSON; inspect_command.cpp) and `volseg segment` (the whole pipeline, the
// part files, the report and the optional plots, exploded view and plate
// written to a folder; segment_command.cpp), and `volseg fixture`, `paint`
// and `convert` (mesh_commands.cpp).
#pragma once

#include "cli_errors.h"

namespace CLI {
class App;
}

namespace volseg::cli {

// Each registers its command and options on the `volseg` app; the returned
// function, called after parsing, runs the command when it was chosen.
CommandRun add_inspect_command(CLI::App& app);
CommandRun add_segment_command(CLI::App& app);
CommandRun add_fixture_command(CLI::App& app);
CommandRun add_paint_command(CLI::App& app);
CommandRun add_convert_command(CLI::App& app);

}  // namespace volseg::cli
