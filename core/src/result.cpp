#include "volseg/result.h"

namespace volseg {

const char* error_code_name(ErrorCode code) {
  switch (code) {
    case ErrorCode::kOk: return "OK";
    case ErrorCode::kIoError: return "IO_ERROR";
    case ErrorCode::kUnknownFormat: return "UNKNOWN_FORMAT";
    case ErrorCode::kParseError: return "PARSE_ERROR";
    case ErrorCode::kNoFaces: return "NO_FACES";
    case ErrorCode::kIndexOutOfRange: return "INDEX_OUT_OF_RANGE";
    case ErrorCode::kNonFiniteVertex: return "NON_FINITE_VERTEX";
    case ErrorCode::kDegenerateFace: return "DEGENERATE_FACE";
    case ErrorCode::kOpenBoundary: return "OPEN_BOUNDARY";
    case ErrorCode::kNonManifoldEdge: return "NON_MANIFOLD_EDGE";
    case ErrorCode::kNonManifoldVertex: return "NON_MANIFOLD_VERTEX";
    case ErrorCode::kInconsistentOrientation: return "INCONSISTENT_ORIENTATION";
    case ErrorCode::kSelfIntersection: return "SELF_INTERSECTION";
    case ErrorCode::kNestedComponents: return "NESTED_COMPONENTS";
    case ErrorCode::kTooManyLabels: return "TOO_MANY_LABELS";
    case ErrorCode::kSingleLabel: return "SINGLE_LABEL";
    case ErrorCode::kTooLarge: return "TOO_LARGE";
    case ErrorCode::kInvalidOption: return "INVALID_OPTION";
    case ErrorCode::kTetrahedralizationFailed: return "TETRAHEDRALIZATION_FAILED";
    case ErrorCode::kPartitionFailed: return "PARTITION_FAILED";
    case ErrorCode::kCancelled: return "CANCELLED";
    case ErrorCode::kDeadlineExceeded: return "DEADLINE_EXCEEDED";
    case ErrorCode::kInternal: return "INTERNAL";
  }
  return "INTERNAL";
}

bool is_input_error(ErrorCode code) {
  switch (code) {
    case ErrorCode::kIoError:
    case ErrorCode::kUnknownFormat:
    case ErrorCode::kParseError:
    case ErrorCode::kNoFaces:
    case ErrorCode::kIndexOutOfRange:
    case ErrorCode::kNonFiniteVertex:
    case ErrorCode::kDegenerateFace:
    case ErrorCode::kOpenBoundary:
    case ErrorCode::kNonManifoldEdge:
    case ErrorCode::kNonManifoldVertex:
    case ErrorCode::kInconsistentOrientation:
    case ErrorCode::kSelfIntersection:
    case ErrorCode::kNestedComponents:
    case ErrorCode::kTooManyLabels:
    case ErrorCode::kSingleLabel:
    case ErrorCode::kTooLarge:
    case ErrorCode::kInvalidOption:
      return true;
    default:
      return false;
  }
}

std::string Error::to_string() const {
  return std::string(error_code_name(code)) + ": " + message;
}

}  // namespace volseg
