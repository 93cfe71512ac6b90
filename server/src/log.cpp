#include "log.h"

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <nlohmann/json.hpp>

namespace volseg::server::log {
namespace {

std::atomic<bool> g_json{false};
std::atomic<int> g_level{static_cast<int>(Level::kInfo)};

spdlog::level::level_enum to_spdlog(Level l) {
  switch (l) {
    case Level::kDebug: return spdlog::level::debug;
    case Level::kInfo: return spdlog::level::info;
    case Level::kWarn: return spdlog::level::warn;
    case Level::kError: return spdlog::level::err;
    case Level::kOff: return spdlog::level::off;
  }
  return spdlog::level::info;
}

const char* level_name(Level l) {
  switch (l) {
    case Level::kDebug: return "debug";
    case Level::kInfo: return "info";
    case Level::kWarn: return "warn";
    case Level::kError: return "error";
    case Level::kOff: return "off";
  }
  return "info";
}

std::shared_ptr<spdlog::logger> logger() {
  static std::shared_ptr<spdlog::logger> l = [] {
    auto lg = spdlog::stderr_logger_mt("volseg-server");
    lg->flush_on(spdlog::level::debug);  // one line per event, visible at once
    return lg;
  }();
  return l;
}

}  // namespace

bool init(std::string_view level, bool json) {
  Level l;
  if (level == "debug") l = Level::kDebug;
  else if (level == "info") l = Level::kInfo;
  else if (level == "warn" || level == "warning") l = Level::kWarn;
  else if (level == "error") l = Level::kError;
  else if (level == "off") l = Level::kOff;
  else return false;
  g_level = static_cast<int>(l);
  g_json = json;
  auto lg = logger();
  lg->set_level(to_spdlog(l));
  // JSON lines carry their own timestamp and level; text lines get spdlog's.
  lg->set_pattern(json ? "%v" : "%Y-%m-%dT%H:%M:%S.%e %l %v");
  return true;
}

void write(Level level, std::string_view event, const Fields& fields) {
  if (static_cast<int>(level) < g_level.load()) return;
  std::string line;
  if (g_json) {
    nlohmann::json j;
    j["ts"] = [] {
      auto now = std::chrono::system_clock::now();
      auto t = std::chrono::system_clock::to_time_t(now);
      auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
      char buf[40];
      std::tm tm{};
      gmtime_r(&t, &tm);
      std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
      char out[48];
      std::snprintf(out, sizeof out, "%s.%03lldZ", buf, static_cast<long long>(ms));
      return std::string(out);
    }();
    j["level"] = level_name(level);
    j["event"] = std::string(event);
    for (const auto& [k, v] : fields) std::visit([&, key = k](const auto& x) { j[key] = x; }, v);
    line = j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  } else {
    line = std::string(event);
    for (const auto& [k, v] : fields) {
      line += ' ';
      line += k;
      line += '=';
      std::visit(
          [&](const auto& x) {
            using T = std::decay_t<decltype(x)>;
            if constexpr (std::is_same_v<T, std::string>) {
              const bool quote = x.empty() || x.find_first_of(" \"=") != std::string::npos;
              line += quote ? nlohmann::json(x).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) : x;
            } else if constexpr (std::is_same_v<T, bool>) {
              line += x ? "true" : "false";
            } else {
              line += std::to_string(x);
            }
          },
          v);
    }
  }
  logger()->log(to_spdlog(level), "{}", line);
}

}  // namespace volseg::server::log
