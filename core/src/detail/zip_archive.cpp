// Zip archives in memory through libzip (see zip_archive.h).
#include "detail/zip_archive.h"

#include <zip.h>

#include <algorithm>
#include <cctype>

namespace volseg::detail {
namespace {

bool same_name(std::string_view a, std::string_view b) {
  if (!a.empty() && a.front() == '/') a.remove_prefix(1);
  if (!b.empty() && b.front() == '/') b.remove_prefix(1);
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i])))
      return false;
  return true;
}

std::string zip_message(zip_error_t* e) {
  const char* s = zip_error_strerror(e);
  return s ? s : "libzip error";
}

}  // namespace

struct ZipReader::Impl {
  zip_t* archive = nullptr;
  std::string source;
  ~Impl() {
    if (archive) zip_discard(archive);
  }
};

ZipReader::ZipReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ZipReader::ZipReader(ZipReader&&) noexcept = default;
ZipReader& ZipReader::operator=(ZipReader&&) noexcept = default;
ZipReader::~ZipReader() = default;

Result<ZipReader> ZipReader::open(std::string_view bytes, const std::string& source,
                                  uint64_t max_unpacked) {
  zip_error_t err;
  zip_error_init(&err);
  zip_source_t* src = zip_source_buffer_create(bytes.data(), bytes.size(), 0, &err);
  if (!src) {
    std::string m = zip_message(&err);
    zip_error_fini(&err);
    return make_error(ErrorCode::kInternal, source + ": libzip: " + m);
  }
  zip_t* za = zip_open_from_source(src, ZIP_RDONLY, &err);
  if (!za) {
    std::string m = zip_message(&err);
    zip_source_free(src);
    zip_error_fini(&err);
    return make_error(ErrorCode::kParseError, source + ": not a readable zip archive (" + m + ")");
  }
  zip_error_fini(&err);
  auto impl = std::make_unique<Impl>();
  impl->archive = za;
  impl->source = source;
  ZipReader reader(std::move(impl));
  const zip_int64_t n = zip_get_num_entries(za, 0);
  uint64_t total = 0;
  for (zip_int64_t i = 0; i < n; ++i) {
    zip_stat_t st;
    zip_stat_init(&st);
    if (zip_stat_index(za, static_cast<zip_uint64_t>(i), 0, &st) != 0 || !(st.valid & ZIP_STAT_NAME))
      return make_error(ErrorCode::kParseError, source + ": zip entry " + std::to_string(i) + " is unreadable");
    ZipEntry e{st.name, (st.valid & ZIP_STAT_SIZE) ? st.size : 0, static_cast<uint64_t>(i)};
    total += e.size;
    if (total > max_unpacked || e.size > max_unpacked)
      return make_error(ErrorCode::kTooLarge,
                        source + ": the zip unpacks to more than " + std::to_string(max_unpacked) +
                            " bytes (entry '" + e.name + "' declares " + std::to_string(e.size) + ")");
    reader.entries_.push_back(std::move(e));
  }
  return reader;
}

const ZipEntry* ZipReader::find(std::string_view name) const {
  for (const auto& e : entries_)
    if (same_name(e.name, name)) return &e;
  return nullptr;
}

Status ZipReader::stream(const ZipEntry& entry, const std::function<Status(std::string_view)>& sink) const {
  const std::string where = impl_->source + ": zip entry '" + entry.name + "'";
  zip_file_t* f = zip_fopen_index(impl_->archive, entry.index, 0);
  if (!f)
    return make_error(ErrorCode::kParseError,
                      where + ": cannot be opened (" + std::string(zip_strerror(impl_->archive)) + ")");
  std::string buf(64 * 1024, '\0');
  uint64_t got = 0;
  Status status;
  while (status) {
    const zip_int64_t r = zip_fread(f, buf.data(), buf.size());
    if (r < 0) {
      status = make_error(ErrorCode::kParseError, where + ": corrupt (" + std::string(zip_file_strerror(f)) + ")");
      break;
    }
    if (r == 0) break;
    got += static_cast<uint64_t>(r);
    if (got > entry.size) {
      status = make_error(ErrorCode::kTooLarge, where + ": inflates to more than the " +
                                                    std::to_string(entry.size) + " bytes it declares");
      break;
    }
    status = sink(std::string_view(buf.data(), static_cast<size_t>(r)));
  }
  zip_fclose(f);
  return status;
}

Result<std::string> ZipReader::read(const ZipEntry& entry) const {
  std::string out;
  out.reserve(static_cast<size_t>(entry.size));
  if (Status s = stream(entry, [&](std::string_view chunk) {
        out.append(chunk);
        return Status::Ok();
      });
      !s)
    return s.error();
  return out;
}

Result<std::string> write_zip(const std::vector<std::pair<std::string, std::string>>& files) {
  zip_error_t err;
  zip_error_init(&err);
  zip_source_t* src = zip_source_buffer_create(nullptr, 0, 0, &err);
  if (!src) {
    zip_error_fini(&err);
    return make_error(ErrorCode::kInternal, "libzip: cannot create a buffer");
  }
  zip_source_keep(src);
  zip_t* za = zip_open_from_source(src, ZIP_TRUNCATE, &err);
  zip_error_fini(&err);
  auto fail = [&](const std::string& what) {
    if (za) zip_discard(za);
    zip_source_free(src);
    return make_error(ErrorCode::kInternal, "libzip: " + what);
  };
  if (!za) return fail("cannot open a zip in memory");
  for (const auto& [name, data] : files) {
    zip_source_t* s = zip_source_buffer(za, data.data(), data.size(), 0);
    if (!s) return fail("cannot add '" + name + "'");
    const zip_int64_t idx = zip_file_add(za, name.c_str(), s, ZIP_FL_OVERWRITE | ZIP_FL_ENC_UTF_8);
    if (idx < 0) {
      zip_source_free(s);
      return fail("cannot add '" + name + "'");
    }
    zip_set_file_compression(za, static_cast<zip_uint64_t>(idx), ZIP_CM_DEFLATE, 6);
  }
  if (zip_close(za) != 0) return fail(std::string("cannot write the zip: ") + zip_strerror(za));
  za = nullptr;
  std::string out;
  if (zip_source_open(src) != 0) return fail("cannot read the zip back");
  zip_source_seek(src, 0, SEEK_END);
  const zip_int64_t size = zip_source_tell(src);
  zip_source_seek(src, 0, SEEK_SET);
  if (size > 0) {
    out.resize(static_cast<size_t>(size));
    if (zip_source_read(src, out.data(), static_cast<zip_uint64_t>(size)) != size) {
      zip_source_close(src);
      return fail("short read of the zip");
    }
  }
  zip_source_close(src);
  zip_source_free(src);
  return out;
}

}  // namespace volseg::detail
