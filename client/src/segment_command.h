// `volseg segment`: the whole pipeline in this process, the part files, the
// report and the optional plots, exploded view and plate written to a folder.
#pragma once

#include <memory>
#include <optional>

namespace CLI {
class App;
}

namespace volseg::cli {

class SegmentCommand {
 public:
  struct Args;  // the parsed options (the .cpp defines them)
  SegmentCommand();
  ~SegmentCommand();
  // Registers `segment` and its options on the `volseg` app.
  void add_to(CLI::App& app);
  // After parsing: the exit code when `segment` was chosen, else nullopt.
  std::optional<int> run();

 private:
  std::unique_ptr<Args> args_;
  CLI::App* command_ = nullptr;
};

}  // namespace volseg::cli
