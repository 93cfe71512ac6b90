// The REST face's plain helpers, without httplib: what a request's headers
// and parameters mean (Content-Type, option paths, Range), and the socket of
// a connection (found by its addresses, the peer's close, a lingering close).
#pragma once

#include <google/protobuf/message.h>

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "volseg/io.h"

namespace volseg::server {

// A number written in at most max_digits decimal digits and nothing else
// (no sign, no space); nullopt otherwise. Every number in a path, a parameter
// or a header of the REST face is read by this.
std::optional<uint64_t> parse_decimal(std::string_view s, size_t max_digits = 19);

// Content-Type (parameters dropped) -> the format it names; kUnknown: sniff the
// bytes; nullopt: a type the server does not read.
std::optional<MeshFormat> format_of_content_type(std::string type);
// The Content-Type of a part in format f.
const char* content_type_of(MeshFormat f);

// Sets "a.b.c" = text on the options message via reflection, so that every
// field of SegmentOptions (those added later too) is a query parameter.
// nullopt, or what is wrong.
std::optional<std::string> set_option(google::protobuf::Message& root, const std::string& path,
                                      const std::string& text);

// "bytes=a-b", "bytes=a-", "bytes=-n" against size; nullopt: serve it all (no
// Range, several ranges or a malformed one, which RFC 9110 lets a server ignore).
struct ByteRange {
  uint64_t first = 0, last = 0;
  bool satisfiable = true;
};
std::optional<ByteRange> parse_range(const std::string& header, uint64_t size);

// The socket of the connection between local_port and remote_addr:remote_port
// (httplib does not expose it), found among this process's descriptors; -1 if
// none. Valid while that request's handler runs.
int connection_fd(int local_port, int remote_port, const std::string& remote_addr);
// The peer closed its side (or the connection broke). Bytes waiting to be
// read (a pipelined request) do not count.
bool peer_closed(int fd);
// Lingering close (as nginx's): after an answer sent before the request's body
// was read, stop writing and read and drop what the client still sends (up to
// 2 s, 64 MiB), so that the close does not reset the connection under the
// answer (a client still writing would then lose it: EPIPE or ECONNRESET).
void linger(int fd);

}  // namespace volseg::server
