// What volseg-server and volseg-worker share around their work: the log flags
// and the shutdown signals (SIGTERM/SIGINT blocked in every thread and taken
// by sigwait, so that they never land on a gRPC or worker thread).
#pragma once

#include <CLI/CLI.hpp>
#include <pthread.h>

#include <csignal>
#include <functional>
#include <optional>
#include <string>
#include <thread>

#include "log.h"

namespace volseg::server {

inline void add_log_flags(CLI::App& app, std::string& level, bool& json) {
  app.add_option("--log-level", level, "debug, info, warn, error or off")
      ->check(CLI::IsMember({"debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  app.add_flag("--log-json", json, "Logs as one JSON object per line");
}

// Parses the flags: the exit code when the program must stop now (--help or
// --version: 0, bad flags: 2), otherwise nullopt with the logs set up.
inline std::optional<int> parse_flags(CLI::App& app, int argc, char** argv, const std::string& level, bool& json) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  log::init(level, json);
  return std::nullopt;
}

class ShutdownSignals {
 public:
  // Call before any thread starts. SIGPIPE is ignored too (a client that went away).
  ShutdownSignals() {
    sigemptyset(&set_);
    sigaddset(&set_, SIGTERM);
    sigaddset(&set_, SIGINT);
    pthread_sigmask(SIG_BLOCK, &set_, nullptr);
    std::signal(SIGPIPE, SIG_IGN);
  }
  // Blocks until the first signal and logs it as `<program>.signal`.
  void wait(const std::string& program) {
    int sig = 0;
    sigwait(&set_, &sig);
    log::info(program + ".signal", {{"signal", std::string(sig == SIGTERM ? "SIGTERM" : "SIGINT")}});
  }
  // A second signal runs `escalate` on a thread of its own (detached: it blocks
  // in sigwait until then; exiting the process ends it).
  void on_second(std::function<void()> escalate) {
    std::thread([this, escalate = std::move(escalate)] {
      int again = 0;
      sigwait(&set_, &again);
      escalate();
    }).detach();
  }

 private:
  sigset_t set_;
};

}  // namespace volseg::server
