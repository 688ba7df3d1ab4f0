// The file system operations durable storage needs (the league's pool, the
// learner's checkpoints), behind an interface so tests can inject faults;
// modelled on leveldb's Env. PosixFileSystem() is the real one.
//
// Paths are plain strings ('/' separated). Error codes: NotFound for a
// missing file or folder, FailedPrecondition for a lock held elsewhere or a
// path of the wrong kind, otherwise what errno maps to
// (absl::ErrnoToStatus), with the operation and path in the message.
//
// Thread-safety: PosixFileSystem() is stateless and thread-safe; an
// AppendFile is used by one thread at a time.
#ifndef LUXRL_COMMON_UTIL_FILE_SYSTEM_H_
#define LUXRL_COMMON_UTIL_FILE_SYSTEM_H_

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace luxrl::util {

// Held lock; releases it when destroyed.
class FileLock {
 public:
  virtual ~FileLock() = default;
};

// A file open for appending (e.g. a journal); closed when destroyed.
class AppendFile {
 public:
  virtual ~AppendFile() = default;
  // Writes all of `data` at the end of the file. On an error a prefix of
  // `data` may have been written.
  virtual absl::Status Append(std::string_view data) = 0;
  // fdatasync(): the data appended so far (and the file size) are durable.
  // After a failure the file's state is unknown; callers do not retry on
  // the same file.
  virtual absl::Status Sync() = 0;
};

class FileSystem {
 public:
  virtual ~FileSystem() = default;

  // Creates the folder and missing parents; OK if it already exists.
  virtual absl::Status CreateDir(const std::string& path) = 0;
  // Replaces `path` by `data` atomically: writes `path + ".tmp"`, fsyncs it,
  // renames it over `path`, fsyncs the containing folder. On an error before
  // the rename, `path` is untouched (the temp file is removed if possible).
  virtual absl::Status WriteFileAtomic(const std::string& path,
                                       std::string_view data) = 0;
  virtual absl::StatusOr<std::string> ReadFile(const std::string& path) = 0;
  // Size in bytes of a regular file.
  virtual absl::StatusOr<int64_t> FileSize(const std::string& path) = 0;
  // Deletes one file (not a folder).
  virtual absl::Status Delete(const std::string& path) = 0;
  // Deletes a file, or a folder with everything in it (symbolic links are
  // deleted, not followed); OK if `path` does not exist.
  virtual absl::Status DeleteRecursively(const std::string& path) = 0;
  // rename(2): moves a file or folder to `to`, replacing a file or an empty
  // folder there. Durable once the folder of `to` is fsynced (e.g. by a
  // later WriteFileAtomic in it).
  virtual absl::Status Rename(const std::string& from,
                              const std::string& to) = 0;
  // Names (not paths) of the folder's entries, without "." and "..",
  // sorted.
  virtual absl::StatusOr<std::vector<std::string>> List(
      const std::string& dir) = 0;
  // Exclusive advisory lock on `path` (created if missing), not waiting:
  // FailedPrecondition if it is held by another FileLock.
  virtual absl::StatusOr<std::unique_ptr<FileLock>> Lock(
      const std::string& path) = 0;
  // Creates `path` empty (truncating an existing file) for appending and
  // makes its folder entry durable (fsync of the containing folder).
  virtual absl::StatusOr<std::unique_ptr<AppendFile>> NewAppendFile(
      const std::string& path) = 0;
  // Opens the existing file `path` for appending at its end; NotFound if it
  // does not exist.
  virtual absl::StatusOr<std::unique_ptr<AppendFile>> OpenAppendFile(
      const std::string& path) = 0;
  // Cuts the regular file `path` to its first `size` bytes and fsyncs it.
  virtual absl::Status Truncate(const std::string& path, int64_t size) = 0;
};

// The real one (open/write/fsync/rename/flock). A process-wide object that
// lives forever; thread-safe.
FileSystem* PosixFileSystem();

}  // namespace luxrl::util

#endif  // LUXRL_COMMON_UTIL_FILE_SYSTEM_H_
