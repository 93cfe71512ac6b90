// Errors as values at the core's boundary.
//
// Every public core function that can fail returns Result<T> (or Status for
// no value). An Error carries a typed code, which the CLI maps to an exit code
// and the server maps to a gRPC status in exactly one place each, and a message
// that says what is wrong and where (counts and the first offending indices).
#pragma once

#include <optional>
#include <string>
#include <utility>

namespace volseg {

enum class ErrorCode {
  kOk = 0,
  // Input errors (exit code 2, gRPC INVALID_ARGUMENT).
  kIoError,                  // file missing, unreadable, unwritable
  kUnknownFormat,            // extension/magic not recognised
  kParseError,               // malformed or truncated file, absurd counts
  kNoFaces,                  // no triangles
  kIndexOutOfRange,          // a face refers to a vertex that does not exist
  kNonFiniteVertex,          // NaN or inf coordinate
  kDegenerateFace,           // zero-area triangle or repeated vertex index
  kOpenBoundary,             // edge used by one face only
  kNonManifoldEdge,          // edge used by more than two faces
  kNonManifoldVertex,        // faces around a vertex form several fans
  kInconsistentOrientation,  // neighbouring faces disagree on winding
  kSelfIntersection,         // faces intersect
  kNestedComponents,         // a closed component lies inside another
  kTooManyLabels,            // more labels than the configured limit
  kSingleLabel,              // one label only: nothing to segment
  kTooLarge,                 // over a configured size limit
  kInvalidOption,            // an option value is out of range
  // Processing errors (exit code 1, gRPC INTERNAL / FAILED_PRECONDITION).
  kTetrahedralizationFailed,  // TetGen rejected the input or crashed
  kPartitionFailed,           // a stage could not produce valid parts
  kCancelled,                 // the context was cancelled
  kDeadlineExceeded,          // the context's deadline passed
  kInternal,                  // a bug: an invariant did not hold
};

// Stable machine-readable name, e.g. "OPEN_BOUNDARY".
const char* error_code_name(ErrorCode code);

// True for errors caused by the input or the options (the caller's fault).
bool is_input_error(ErrorCode code);

struct Error {
  ErrorCode code = ErrorCode::kInternal;
  std::string message;

  // "OPEN_BOUNDARY: 12 boundary edges, first: (3,7) (7,9)".
  std::string to_string() const;
};

// A value or an error. E is Error at the core's boundary; the server uses the
// same template with its own error type (server/src/errors.h, Expected<T>).
template <class T, class E = Error>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design
  Result(E error) : error_(std::move(error)) {}  // NOLINT

  bool ok() const { return value_.has_value(); }
  explicit operator bool() const { return ok(); }

  T& value() & { return *value_; }
  const T& value() const& { return *value_; }
  T&& value() && { return std::move(*value_); }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }
  T& operator*() & { return *value_; }
  const T& operator*() const& { return *value_; }

  const E& error() const { return error_; }  // meaningful only when !ok()

 private:
  std::optional<T> value_;
  E error_{};
};

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error)) {}  // NOLINT
  static Status Ok() { return {}; }

  bool ok() const { return error_.code == ErrorCode::kOk; }
  explicit operator bool() const { return ok(); }
  const Error& error() const { return error_; }

 private:
  Error error_{ErrorCode::kOk, {}};
};

inline Error make_error(ErrorCode code, std::string message) {
  return Error{code, std::move(message)};
}

}  // namespace volseg
