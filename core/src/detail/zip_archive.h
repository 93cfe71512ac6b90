// Internal: zip archives in memory through libzip (3MF is a zip). Reading
// checks the unpacked sizes the central directory declares before anything is
// inflated, and never inflates an entry past its declared size, so a zip bomb
// costs neither time nor memory.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "volseg/result.h"

namespace volseg::detail {

struct ZipEntry {
  std::string name;   // as stored ("3D/3dmodel.model")
  uint64_t size = 0;  // declared unpacked size
  uint64_t index = 0;
};

class ZipReader {
 public:
  // `bytes` must outlive the reader. kParseError when it is not a zip;
  // kTooLarge when the declared unpacked sizes add up to more than max_unpacked.
  static Result<ZipReader> open(std::string_view bytes, const std::string& source,
                                uint64_t max_unpacked);
  ZipReader(ZipReader&&) noexcept;
  ZipReader& operator=(ZipReader&&) noexcept;
  ~ZipReader();

  const std::vector<ZipEntry>& entries() const { return entries_; }
  // Case-insensitive; a leading '/' (3MF part names) is ignored. nullptr if absent.
  const ZipEntry* find(std::string_view name) const;
  // Inflates the entry in chunks of at most 64 KiB into `sink`. kTooLarge if it
  // inflates to more than its declared size, kParseError if it is corrupt.
  Status stream(const ZipEntry& entry, const std::function<Status(std::string_view)>& sink) const;
  Result<std::string> read(const ZipEntry& entry) const;

 private:
  struct Impl;
  explicit ZipReader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  std::vector<ZipEntry> entries_;
};

// A zip (deflated entries) of the given (name, contents) pairs.
Result<std::string> write_zip(const std::vector<std::pair<std::string, std::string>>& files);

}  // namespace volseg::detail
