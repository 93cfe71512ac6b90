// Error printing, exit codes and the run of a local command, shared by the
// command line's commands. Exit codes:
// 0 success, 2 bad input or options, 1 any other failure.
#pragma once

#include <cstdio>
#include <functional>
#include <optional>
#include <string>

#include "volseg/result.h"

namespace volseg::cli {

inline int fail_msg(const std::string& message, int code = 1) {
  std::fprintf(stderr, "volseg: error: %s\n", message.c_str());
  return code;
}

inline int exit_code(const Error& e) { return is_input_error(e.code) ? 2 : 1; }

inline int fail_error(const Error& e) { return fail_msg(e.to_string(), exit_code(e)); }

// A local command after parsing: its exit code when it was chosen, else nullopt.
using CommandRun = std::function<std::optional<int>()>;

}  // namespace volseg::cli
