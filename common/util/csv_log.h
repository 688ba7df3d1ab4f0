// An append-only CSV metrics log: a header of column names, then one row of
// numbers per call, flushed at once (a crash loses at most the row being
// written). Integral values are written as integers (exact up to 2^53),
// others with 6 significant digits; NaN as "nan".
//
// Thread-safety: none (one writer).
#ifndef LUXRL_COMMON_UTIL_CSV_LOG_H_
#define LUXRL_COMMON_UTIL_CSV_LOG_H_

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace luxrl::util {

class CsvLog {
 public:
  // Opens `path`. With `append` and an existing file whose first line is the
  // same header, rows are appended; otherwise the file is (re)written with
  // the header. FailedPrecondition when appending to a file with another
  // header (naming both), errno-based errors naming the path.
  static absl::StatusOr<std::unique_ptr<CsvLog>> Open(
      const std::string& path, std::vector<std::string> columns, bool append);
  ~CsvLog();

  // One row; InvalidArgument unless values.size() == columns().size().
  absl::Status Append(const std::vector<double>& values);

  const std::vector<std::string>& columns() const { return columns_; }
  const std::string& path() const { return path_; }

 private:
  CsvLog(std::string path, std::vector<std::string> columns, std::FILE* file)
      : path_(std::move(path)), columns_(std::move(columns)), file_(file) {}
  std::string path_;
  std::vector<std::string> columns_;
  std::FILE* file_;
};

// The number as CsvLog writes it.
std::string FormatCsvNumber(double value);

}  // namespace luxrl::util

#endif  // LUXRL_COMMON_UTIL_CSV_LOG_H_
