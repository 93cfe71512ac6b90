// The REST face's request parsing (server/src/http_request.h): the
// Content-Type -> format table, the options set from query parameters
// (set_option, then to_core), the Range header, and the body sniffing.
// Bytes: lines (split at '\n'):
//   line 1    the Content-Type
//   line 2    the Range header; its first byte (mod 7) also picks the part size
//   line 3..  query parameters "name=value" for the options; a line "--" ends
//             them, the rest is the body to sniff
#include "convert.h"
#include "harness.h"
#include "http_request.h"
#include "support.h"

namespace {

using namespace volseg;
using namespace volseg::server;

std::string_view next_line(std::string_view& rest) {
  const size_t end = rest.find('\n');
  std::string_view line = rest.substr(0, end);
  rest = end == std::string_view::npos ? std::string_view() : rest.substr(end + 1);
  return line;
}

void check_range(const std::string& header, uint64_t size) {
  const auto r = parse_range(header, size);
  if (!r || !r->satisfiable) return;
  if (r->first > r->last || r->last >= size)
    fuzz::fuzz_fail("Range '" + header + "' on " + std::to_string(size) + " bytes gave " +
                    std::to_string(r->first) + "-" + std::to_string(r->last));
}

}  // namespace

VOLSEG_FUZZ_TARGET(rest_request) {
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  (void)format_of_content_type(std::string(next_line(rest)));
  const std::string range(next_line(rest));
  const uint64_t sizes[] = {0, 1, 2, 100, 4096, uint64_t{1} << 40, UINT64_MAX};
  check_range(range, sizes[(range.empty() ? 0 : static_cast<uint8_t>(range[0])) % 7]);
  v1::SegmentOptions options;
  while (!rest.empty()) {
    const std::string_view line = next_line(rest);
    if (line == "--") break;
    const size_t eq = line.find('=');
    if (eq == std::string_view::npos) continue;
    const auto err = set_option(options, std::string(line.substr(0, eq)), std::string(line.substr(eq + 1)));
    if (err && err->empty()) fuzz::fuzz_fail("set_option refused without a message");
  }
  auto core = to_core(options);
  if (!core && core.error().message.empty()) fuzz::fuzz_fail("to_core refused without a message");
  (void)sniff_format(rest.substr(0, 4096), rest.size());
  return 0;
}
