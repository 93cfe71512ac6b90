// `volseg inspect`: counts, labels, patches, bounding box, volume and a
// validity verdict for a mesh file, as text or JSON.
#pragma once

#include <memory>
#include <optional>

namespace CLI {
class App;
}

namespace volseg::cli {

class InspectCommand {
 public:
  struct Args;  // the parsed options (the .cpp defines them)
  InspectCommand();
  ~InspectCommand();
  // Registers `inspect` on the `volseg` app.
  void add_to(CLI::App& app);
  // After parsing: the exit code when `inspect` was chosen, else nullopt.
  std::optional<int> run();

 private:
  std::unique_ptr<Args> args_;
  CLI::App* command_ = nullptr;
};

}  // namespace volseg::cli
