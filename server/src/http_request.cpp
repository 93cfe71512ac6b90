#include "http_request.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>

#include <cctype>
#include <charconv>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <utility>
#include <vector>

namespace volseg::server {

std::optional<MeshFormat> format_of_content_type(std::string type) {
  if (auto semi = type.find(';'); semi != std::string::npos) type.resize(semi);
  while (!type.empty() && type.back() == ' ') type.pop_back();
  for (auto& c : type) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (type.empty() || type == "application/octet-stream") return MeshFormat::kUnknown;
  static const std::vector<std::pair<std::string_view, MeshFormat>> kTypes = {
      {"application/x-draco", MeshFormat::kDraco}, {"model/x-draco", MeshFormat::kDraco},
      {"model/stl", MeshFormat::kStl}, {"model/x.stl-binary", MeshFormat::kStl},
      {"model/x.stl-ascii", MeshFormat::kStl}, {"application/sla", MeshFormat::kStl},
      {"model/3mf", MeshFormat::k3mf},
      {"application/vnd.ms-package.3dmanufacturing-3dmodel+xml", MeshFormat::k3mf},
      {"model/obj", MeshFormat::kObj},
      {"application/x-ply", MeshFormat::kPly}, {"model/x-ply", MeshFormat::kPly},
      {"model/x-off", MeshFormat::kOff}, {"application/x-off", MeshFormat::kOff},
  };
  for (const auto& [t, f] : kTypes)
    if (type == t) return f;
  return std::nullopt;
}

const char* content_type_of(MeshFormat f) {
  switch (f) {
    case MeshFormat::kStl: return "model/stl";
    case MeshFormat::k3mf: return "model/3mf";
    case MeshFormat::kDraco: return "application/x-draco";
    default: return "application/octet-stream";
  }
}

std::optional<std::string> set_option(google::protobuf::Message& root, const std::string& path,
                                      const std::string& text) {
  using google::protobuf::FieldDescriptor;
  google::protobuf::Message* msg = &root;
  size_t start = 0;
  for (;;) {
    const size_t dot = path.find('.', start);
    const std::string name = path.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    const FieldDescriptor* f = msg->GetDescriptor()->FindFieldByName(name);
    if (!f || f->is_repeated()) return "unknown query parameter '" + path + "'";
    const auto* r = msg->GetReflection();
    if (dot != std::string::npos) {
      if (f->cpp_type() != FieldDescriptor::CPPTYPE_MESSAGE) return "'" + path + "': " + name + " is not a group of options";
      msg = r->MutableMessage(msg, f);
      start = dot + 1;
      continue;
    }
    if (f->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) return "'" + path + "' names a group of options, not one";
    const std::string bad = "'" + path + "': '" + text + "' is not a valid " + f->cpp_type_name();
    char* end = nullptr;
    errno = 0;
    switch (f->cpp_type()) {
      case FieldDescriptor::CPPTYPE_BOOL:
        if (text == "true" || text == "1") r->SetBool(msg, f, true);
        else if (text == "false" || text == "0") r->SetBool(msg, f, false);
        else return bad;
        return std::nullopt;
      case FieldDescriptor::CPPTYPE_UINT32:
      case FieldDescriptor::CPPTYPE_UINT64: {
        if (text.empty() || text[0] == '-') return bad;
        const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
        if (*end || errno) return bad;
        if (f->cpp_type() == FieldDescriptor::CPPTYPE_UINT32) {
          if (v > UINT32_MAX) return bad;
          r->SetUInt32(msg, f, static_cast<uint32_t>(v));
        } else {
          r->SetUInt64(msg, f, v);
        }
        return std::nullopt;
      }
      case FieldDescriptor::CPPTYPE_INT32:
      case FieldDescriptor::CPPTYPE_INT64: {
        const long long v = std::strtoll(text.c_str(), &end, 10);
        if (text.empty() || *end || errno) return bad;
        if (f->cpp_type() == FieldDescriptor::CPPTYPE_INT32) {
          if (v < INT32_MIN || v > INT32_MAX) return bad;
          r->SetInt32(msg, f, static_cast<int32_t>(v));
        } else {
          r->SetInt64(msg, f, v);
        }
        return std::nullopt;
      }
      case FieldDescriptor::CPPTYPE_DOUBLE:
      case FieldDescriptor::CPPTYPE_FLOAT: {
        const double v = std::strtod(text.c_str(), &end);
        if (text.empty() || *end) return bad;
        if (f->cpp_type() == FieldDescriptor::CPPTYPE_DOUBLE) r->SetDouble(msg, f, v);
        else r->SetFloat(msg, f, static_cast<float>(v));
        return std::nullopt;
      }
      case FieldDescriptor::CPPTYPE_ENUM: {
        // By name, with or without the enum's prefix, any case: PROPOSAL_RBF, rbf.
        std::string upper = text;
        for (auto& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
        const auto* e = f->enum_type();
        const auto* v = e->FindValueByName(upper);
        for (int i = 0; !v && i < e->value_count(); ++i) {
          const std::string& n = e->value(i)->name();
          if (n.size() > upper.size() && n.compare(n.size() - upper.size(), upper.size(), upper) == 0 &&
              n[n.size() - upper.size() - 1] == '_')
            v = e->value(i);
        }
        if (!v) return "'" + path + "': '" + text + "' is not one of the values of " + e->name();
        r->SetEnum(msg, f, v);
        return std::nullopt;
      }
      case FieldDescriptor::CPPTYPE_STRING: r->SetString(msg, f, text); return std::nullopt;
      default: return "'" + path + "' cannot be set from a query parameter";
    }
  }
}

std::optional<uint64_t> parse_decimal(std::string_view s, size_t max_digits) {
  if (s.empty() || s.size() > max_digits || s.find_first_not_of("0123456789") != std::string_view::npos)
    return std::nullopt;
  uint64_t v = 0;
  std::from_chars(s.data(), s.data() + s.size(), v);  // ≤ 19 digits: below 2^64
  return v;
}

std::optional<ByteRange> parse_range(const std::string& header, uint64_t size) {
  constexpr std::string_view kUnit = "bytes=";
  if (header.rfind(kUnit, 0) != 0) return std::nullopt;
  const std::string spec = header.substr(kUnit.size());
  if (spec.find(',') != std::string::npos) return std::nullopt;
  const auto dash = spec.find('-');
  if (dash == std::string::npos) return std::nullopt;
  auto number = [](const std::string& s, uint64_t& out) {
    const auto v = parse_decimal(s);
    if (v) out = *v;
    return v.has_value();
  };
  const std::string a = spec.substr(0, dash), b = spec.substr(dash + 1);
  ByteRange r;
  uint64_t x = 0, y = 0;
  if (a.empty()) {  // the last y bytes
    if (!number(b, y)) return std::nullopt;
    if (y == 0 || size == 0) return ByteRange{0, 0, false};
    r.first = size - std::min(y, size);
    r.last = size - 1;
    return r;
  }
  if (!number(a, x)) return std::nullopt;
  if (b.empty()) y = UINT64_MAX;
  else if (!number(b, y)) return std::nullopt;
  if (y < x) return std::nullopt;
  if (x >= size) return ByteRange{0, 0, false};
  r.first = x;
  r.last = std::min(y, size - 1);
  return r;
}

int connection_fd(int local_port, int remote_port, const std::string& remote_addr) {
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator("/proc/self/fd", ec)) {
    const std::string name = entry.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    const int fd = std::stoi(name);
    sockaddr_storage local{}, peer{};
    socklen_t ll = sizeof local, pl = sizeof peer;
    if (getsockname(fd, reinterpret_cast<sockaddr*>(&local), &ll) != 0 ||
        getpeername(fd, reinterpret_cast<sockaddr*>(&peer), &pl) != 0)
      continue;
    auto port_and_host = [](const sockaddr_storage& a) -> std::pair<int, std::string> {
      char host[INET6_ADDRSTRLEN] = {};
      if (a.ss_family == AF_INET) {
        const auto& v4 = reinterpret_cast<const sockaddr_in&>(a);
        inet_ntop(AF_INET, &v4.sin_addr, host, sizeof host);
        return {ntohs(v4.sin_port), host};
      }
      if (a.ss_family == AF_INET6) {
        const auto& v6 = reinterpret_cast<const sockaddr_in6&>(a);
        inet_ntop(AF_INET6, &v6.sin6_addr, host, sizeof host);
        return {ntohs(v6.sin6_port), host};
      }
      return {-1, ""};
    };
    const auto [lport, lhost] = port_and_host(local);
    const auto [pport, phost] = port_and_host(peer);
    if (lport == local_port && pport == remote_port && phost == remote_addr) return fd;
  }
  return -1;
}

bool peer_closed(int fd) {
  pollfd p{fd, POLLRDHUP, 0};
  return poll(&p, 1, 0) > 0 && (p.revents & (POLLRDHUP | POLLHUP | POLLERR));
}

void linger(int fd) {
  constexpr auto kLinger = std::chrono::seconds(2);
  constexpr uint64_t kMaxBytes = uint64_t{64} << 20;
  shutdown(fd, SHUT_WR);
  const auto end = std::chrono::steady_clock::now() + kLinger;
  char scratch[65536];
  for (uint64_t dropped = 0; dropped < kMaxBytes;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now());
    pollfd p{fd, POLLIN, 0};
    if (left.count() <= 0 || poll(&p, 1, static_cast<int>(left.count())) <= 0) return;
    const ssize_t n = recv(fd, scratch, sizeof scratch, MSG_DONTWAIT);
    if (n <= 0) return;  // the client closed (or the connection broke)
    dropped += static_cast<uint64_t>(n);
  }
}

}  // namespace volseg::server
