// The protocol's checksum of a streamed part (PartInfo.sha256, PartChunk.sha256):
// SHA-256 over the part's whole Draco encoding. Shared by server and client.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace volseg::proto {

using Sha256 = std::array<uint8_t, 32>;

Sha256 sha256(std::string_view bytes);

// Incremental, for a client that receives a part chunk by chunk.
class Sha256Stream {
 public:
  Sha256Stream();
  ~Sha256Stream();
  Sha256Stream(const Sha256Stream&) = delete;
  Sha256Stream& operator=(const Sha256Stream&) = delete;
  void update(std::string_view bytes);
  Sha256 finish();  // then the stream restarts empty

 private:
  void* ctx_;  // EVP_MD_CTX (OpenSSL stays in the .cpp)
};

std::string to_hex(const Sha256& digest);
inline std::string_view as_bytes(const Sha256& d) {
  return {reinterpret_cast<const char*>(d.data()), d.size()};
}

}  // namespace volseg::proto
