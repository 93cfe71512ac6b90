// Structured logs on stderr: one line per event, either `key=value` text or
// one JSON object per line (--log-json). Job events carry "job_id".
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

namespace volseg::server::log {

enum class Level { kDebug, kInfo, kWarn, kError, kOff };

using Value = std::variant<std::string, int64_t, uint64_t, double, bool>;
using Fields = std::vector<std::pair<std::string, Value>>;

// level: debug, info, warn, error or off. False for an unknown level name.
bool init(std::string_view level, bool json);

void write(Level level, std::string_view event, const Fields& fields = {});
inline void debug(std::string_view e, const Fields& f = {}) { write(Level::kDebug, e, f); }
inline void info(std::string_view e, const Fields& f = {}) { write(Level::kInfo, e, f); }
inline void warn(std::string_view e, const Fields& f = {}) { write(Level::kWarn, e, f); }
inline void error(std::string_view e, const Fields& f = {}) { write(Level::kError, e, f); }

}  // namespace volseg::server::log
