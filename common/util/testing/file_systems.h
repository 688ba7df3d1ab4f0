// File systems for tests: ForwardingFileSystem (the real one; tests override
// the calls they intercept) and CrashingFileSystem, which stops the world
// after a number of mutating operations, as kill -9 would: every operation
// that completed before is on disk, nothing after it happens.
//
// Thread-safety: as the wrapped file system; the crash counter is atomic.
#ifndef LUXRL_COMMON_UTIL_TESTING_FILE_SYSTEMS_H_
#define LUXRL_COMMON_UTIL_TESTING_FILE_SYSTEMS_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/util/file_system.h"

namespace luxrl::util::testing {

class ForwardingFileSystem : public FileSystem {
 public:
  // `real` (not owned) does the work; nullptr: PosixFileSystem().
  explicit ForwardingFileSystem(FileSystem* real = nullptr)
      : real_(real != nullptr ? real : PosixFileSystem()) {}

  absl::Status CreateDir(const std::string& path) override;
  absl::Status WriteFileAtomic(const std::string& path,
                               std::string_view data) override;
  absl::StatusOr<std::string> ReadFile(const std::string& path) override;
  absl::StatusOr<int64_t> FileSize(const std::string& path) override;
  absl::Status Delete(const std::string& path) override;
  absl::Status DeleteRecursively(const std::string& path) override;
  absl::Status Rename(const std::string& from, const std::string& to) override;
  absl::StatusOr<std::vector<std::string>> List(
      const std::string& dir) override;
  absl::StatusOr<std::unique_ptr<FileLock>> Lock(
      const std::string& path) override;
  absl::StatusOr<std::unique_ptr<AppendFile>> NewAppendFile(
      const std::string& path) override;
  absl::StatusOr<std::unique_ptr<AppendFile>> OpenAppendFile(
      const std::string& path) override;
  absl::Status Truncate(const std::string& path, int64_t size) override;

 protected:
  FileSystem* real_;
};

// Lets the first `operations_before_crash` mutating operations (CreateDir,
// WriteFileAtomic, Delete, DeleteRecursively, Rename, NewAppendFile,
// Truncate, and Append/Sync on its append files) through and fails every
// later one with UNAVAILABLE "simulated crash" without touching the disk.
// Reads still work (a dead process reads nothing, but its callers only
// unwind). A negative count never crashes; `operations()` then counts the
// mutating operations a run makes.
class CrashingFileSystem : public ForwardingFileSystem {
 public:
  explicit CrashingFileSystem(int64_t operations_before_crash,
                              FileSystem* real = nullptr)
      : ForwardingFileSystem(real), budget_(operations_before_crash) {}

  int64_t operations() const { return operations_.load(); }
  bool crashed() const { return crashed_.load(); }

  absl::Status CreateDir(const std::string& path) override;
  absl::Status WriteFileAtomic(const std::string& path,
                               std::string_view data) override;
  absl::Status Delete(const std::string& path) override;
  absl::Status DeleteRecursively(const std::string& path) override;
  absl::Status Rename(const std::string& from, const std::string& to) override;
  absl::StatusOr<std::unique_ptr<AppendFile>> NewAppendFile(
      const std::string& path) override;
  absl::StatusOr<std::unique_ptr<AppendFile>> OpenAppendFile(
      const std::string& path) override;
  absl::Status Truncate(const std::string& path, int64_t size) override;

  // OK while the budget lasts (and counts the operation), else the crash.
  absl::Status Admit(std::string_view what, const std::string& path);

 private:
  const int64_t budget_;
  std::atomic<int64_t> operations_{0};
  std::atomic<bool> crashed_{false};
};

}  // namespace luxrl::util::testing

#endif  // LUXRL_COMMON_UTIL_TESTING_FILE_SYSTEMS_H_
