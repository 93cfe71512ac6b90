// The commands that talk to volseg-server: `volseg submit` and
// `volseg jobs list|get|watch|cancel|fetch` (docs/service.md).
#pragma once

#include <memory>
#include <optional>

namespace CLI {
class App;
}

namespace volseg::cli {

class RemoteCommands {
 public:
  RemoteCommands();
  ~RemoteCommands();
  // Registers the subcommands on the `volseg` app.
  void add_to(CLI::App& app);
  // After parsing: the exit code when one of them was chosen, else nullopt.
  std::optional<int> run();

 private:
  void add_jobs(CLI::App& app);  // `jobs` and its five subcommands
  struct Args;
  std::unique_ptr<Args> args_;
};

}  // namespace volseg::cli
