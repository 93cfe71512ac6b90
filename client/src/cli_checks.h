// Validators shared by the local and the remote commands.
#pragma once

#include <CLI/CLI.hpp>

#include <cmath>
#include <string>

namespace volseg::cli {

// A finite number. CLI11's Range lets NaN through (every comparison with
// it is false), and "inf" would pass a one-sided bound: numeric options
// take this check before their range.
inline CLI::Validator finite_number() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        double v = 0;
        try {
          size_t used = 0;
          v = std::stod(s, &used);
          if (used != s.size()) return "not a number: " + s;
        } catch (const std::exception&) {
          return "not a number: " + s;
        }
        return std::isfinite(v) ? std::string() : "must be a finite number, got " + s;
      },
      "FINITE");
}

}  // namespace volseg::cli
