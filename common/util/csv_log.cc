#include "common/util/csv_log.h"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"

namespace luxrl::util {

std::string FormatCsvNumber(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  if (value == std::trunc(value) && std::fabs(value) <= 9007199254740992.0) {
    return absl::StrCat(static_cast<long long>(value));
  }
  return absl::StrFormat("%.6g", value);
}

absl::StatusOr<std::unique_ptr<CsvLog>> CsvLog::Open(
    const std::string& path, std::vector<std::string> columns, bool append) {
  const std::string header = absl::StrJoin(columns, ",");
  bool write_header = true;
  if (append) {
    std::ifstream in(path);
    std::string first;
    if (in && std::getline(in, first)) {
      if (first != header) {
        return absl::FailedPreconditionError(
            absl::StrCat(path, " has the columns \"", first,
                         "\", this run writes \"", header, "\""));
      }
      write_header = false;
    }
  }
  std::FILE* file = std::fopen(path.c_str(), write_header ? "w" : "a");
  if (file == nullptr) {
    const int err = errno;
    return absl::ErrnoToStatus(err, absl::StrCat("cannot write ", path));
  }
  if (write_header &&
      (std::fprintf(file, "%s\n", header.c_str()) < 0 || std::fflush(file))) {
    std::fclose(file);
    return absl::DataLossError(absl::StrCat("cannot write ", path));
  }
  return std::unique_ptr<CsvLog>(new CsvLog(path, std::move(columns), file));
}

CsvLog::~CsvLog() { std::fclose(file_); }

absl::Status CsvLog::Append(const std::vector<double>& values) {
  if (values.size() != columns_.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path_, ": row of ", values.size(), " values for ",
                     columns_.size(), " columns"));
  }
  std::string line;
  for (size_t i = 0; i < values.size(); ++i) {
    if (i > 0) line += ',';
    line += FormatCsvNumber(values[i]);
  }
  line += '\n';
  if (std::fputs(line.c_str(), file_) < 0 || std::fflush(file_) != 0) {
    return absl::DataLossError(absl::StrCat("cannot append to ", path_));
  }
  return absl::OkStatus();
}

}  // namespace luxrl::util
