#include "common/util/file_system.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "common/util/status_macros.h"
#include "common/util/strings.h"

namespace luxrl::util {
namespace {

using ::luxrl::util::Sv;

constexpr char kTempSuffix[] = ".tmp";

const char* FileKind(mode_t mode) {
  if (S_ISDIR(mode)) return "a folder";
  if (S_ISLNK(mode)) return "a symbolic link";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

absl::Status PosixError(std::string_view op, const std::string& path,
                        int error_number) {
  return absl::ErrnoToStatus(error_number, absl::StrCat(Sv(op), " ", path));
}

std::string Dirname(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

absl::Status SyncDir(const std::string& dir) {
  const int fd = open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return PosixError("open folder", dir, errno);
  absl::Status status;
  if (fsync(fd) != 0) status = PosixError("fsync folder", dir, errno);
  close(fd);
  return status;
}

absl::Status WriteAll(int fd, std::string_view data, const std::string& path) {
  while (!data.empty()) {
    const ssize_t n = write(fd, data.data(), data.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      return PosixError("write", path, errno);
    }
    data.remove_prefix(static_cast<size_t>(n));
  }
  return absl::OkStatus();
}

class PosixFileLock : public FileLock {
 public:
  explicit PosixFileLock(int fd) : fd_(fd) {}
  ~PosixFileLock() override { close(fd_); }  // releases the flock

 private:
  int fd_;
};

class PosixAppendFile : public AppendFile {
 public:
  PosixAppendFile(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}
  ~PosixAppendFile() override { close(fd_); }

  absl::Status Append(std::string_view data) override {
    return WriteAll(fd_, data, path_);
  }
  absl::Status Sync() override {
    if (fdatasync(fd_) != 0) return PosixError("fdatasync", path_, errno);
    return absl::OkStatus();
  }

 private:
  int fd_;
  std::string path_;
};

class PosixFs : public FileSystem {
 public:
  absl::Status CreateDir(const std::string& path) override {
    if (path.empty()) return absl::InvalidArgumentError("empty folder path");
    // Every prefix that ends before a '/', then the path itself.
    for (size_t end = path.find('/', 1);; end = path.find('/', end + 1)) {
      const std::string prefix =
          end == std::string::npos ? path : path.substr(0, end);
      if (!prefix.empty() && prefix.back() != '/') {
        if (mkdir(prefix.c_str(), 0755) == 0) {
          RETURN_IF_ERROR(SyncDir(Dirname(prefix)));
        } else if (errno == EEXIST) {
          struct stat st;
          if (stat(prefix.c_str(), &st) != 0) {
            return PosixError("stat", prefix, errno);
          }
          if (!S_ISDIR(st.st_mode)) {
            return absl::FailedPreconditionError(
                absl::StrCat(prefix, " exists and is not a folder"));
          }
        } else {
          return PosixError("mkdir", prefix, errno);
        }
      }
      if (end == std::string::npos) break;
    }
    return absl::OkStatus();
  }

  absl::Status WriteFileAtomic(const std::string& path,
                               std::string_view data) override {
    // rename(2) would replace a device node, a FIFO or a link with a
    // regular file: only regular files (or nothing) are replaced.
    struct stat st;
    if (lstat(path.c_str(), &st) == 0) {
      if (!S_ISREG(st.st_mode)) {
        return absl::FailedPreconditionError(
            absl::StrCat("refusing to replace ", path, ": it is ",
                         FileKind(st.st_mode), ", not a regular file"));
      }
    } else if (errno != ENOENT) {
      return PosixError("lstat", path, errno);
    }
    const std::string temp = path + kTempSuffix;
    // A temp file left by a crash, or planted, is removed (a link itself,
    // not what it points to); the new one is created exclusively and not
    // through a link, so the data cannot land anywhere but in `temp`.
    if (unlink(temp.c_str()) != 0 && errno != ENOENT) {
      return PosixError("unlink", temp, errno);
    }
    const int fd = open(temp.c_str(),
                        O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC,
                        0644);
    if (fd < 0) return PosixError("create", temp, errno);
    absl::Status status = WriteAll(fd, data, temp);
    if (status.ok() && fsync(fd) != 0)
      status = PosixError("fsync", temp, errno);
    if (close(fd) != 0 && status.ok())
      status = PosixError("close", temp, errno);
    if (status.ok() && rename(temp.c_str(), path.c_str()) != 0) {
      status = PosixError(absl::StrCat("rename to ", path), temp, errno);
    }
    if (!status.ok()) {
      unlink(temp.c_str());
      return status;
    }
    return SyncDir(Dirname(path));
  }

  absl::StatusOr<std::string> ReadFile(const std::string& path) override {
    const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return PosixError("open", path, errno);
    std::string data;
    absl::Status status;
    struct stat st;
    if (fstat(fd, &st) == 0 && S_ISREG(st.st_mode)) {
      data.reserve(static_cast<size_t>(st.st_size));
    }
    char buffer[1 << 16];
    while (true) {
      const ssize_t n = read(fd, buffer, sizeof(buffer));
      if (n < 0) {
        if (errno == EINTR) continue;
        status = PosixError("read", path, errno);
        break;
      }
      if (n == 0) break;
      data.append(buffer, static_cast<size_t>(n));
    }
    close(fd);
    if (!status.ok()) return status;
    return data;
  }

  absl::StatusOr<int64_t> FileSize(const std::string& path) override {
    struct stat st;
    if (stat(path.c_str(), &st) != 0) return PosixError("stat", path, errno);
    if (!S_ISREG(st.st_mode)) {
      return absl::FailedPreconditionError(
          absl::StrCat(path, " is not a regular file"));
    }
    return static_cast<int64_t>(st.st_size);
  }

  absl::Status Delete(const std::string& path) override {
    if (unlink(path.c_str()) != 0) return PosixError("unlink", path, errno);
    return absl::OkStatus();
  }

  absl::Status DeleteRecursively(const std::string& path) override {
    struct stat st;
    if (lstat(path.c_str(), &st) != 0) {
      if (errno == ENOENT) return absl::OkStatus();
      return PosixError("lstat", path, errno);
    }
    if (S_ISDIR(st.st_mode)) {
      ASSIGN_OR_RETURN(std::vector<std::string> names, List(path));
      for (const std::string& name : names) {
        RETURN_IF_ERROR(DeleteRecursively(absl::StrCat(path, "/", name)));
      }
      if (rmdir(path.c_str()) != 0 && errno != ENOENT) {
        return PosixError("rmdir", path, errno);
      }
      return absl::OkStatus();
    }
    if (unlink(path.c_str()) != 0 && errno != ENOENT) {
      return PosixError("unlink", path, errno);
    }
    return absl::OkStatus();
  }

  absl::Status Rename(const std::string& from, const std::string& to) override {
    if (rename(from.c_str(), to.c_str()) != 0) {
      return PosixError(absl::StrCat("rename to ", to), from, errno);
    }
    return absl::OkStatus();
  }

  absl::StatusOr<std::vector<std::string>> List(
      const std::string& dir) override {
    DIR* d = opendir(dir.c_str());
    if (d == nullptr) return PosixError("opendir", dir, errno);
    std::vector<std::string> names;
    errno = 0;
    while (const dirent* e = readdir(d)) {
      const std::string_view name = e->d_name;
      if (name != "." && name != "..") names.emplace_back(name);
    }
    const int error_number = errno;
    closedir(d);
    if (error_number != 0) return PosixError("readdir", dir, error_number);
    std::sort(names.begin(), names.end());
    return names;
  }

  absl::StatusOr<std::unique_ptr<FileLock>> Lock(
      const std::string& path) override {
    const int fd = open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) return PosixError("open", path, errno);
    if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int error_number = errno;
      close(fd);
      if (error_number == EWOULDBLOCK) {
        return absl::FailedPreconditionError(
            absl::StrCat(path, " is locked (in this or another process)"));
      }
      return PosixError("flock", path, error_number);
    }
    return std::make_unique<PosixFileLock>(fd);
  }

  absl::StatusOr<std::unique_ptr<AppendFile>> NewAppendFile(
      const std::string& path) override {
    const int fd =
        open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_APPEND | O_CLOEXEC,
             0644);
    if (fd < 0) return PosixError("open", path, errno);
    auto file = std::make_unique<PosixAppendFile>(fd, path);
    RETURN_IF_ERROR(SyncDir(Dirname(path)));
    return file;
  }

  absl::StatusOr<std::unique_ptr<AppendFile>> OpenAppendFile(
      const std::string& path) override {
    const int fd = open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
    if (fd < 0) return PosixError("open", path, errno);
    return std::make_unique<PosixAppendFile>(fd, path);
  }

  absl::Status Truncate(const std::string& path, int64_t size) override {
    const int fd = open(path.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0) return PosixError("open", path, errno);
    absl::Status status;
    if (ftruncate(fd, static_cast<off_t>(size)) != 0) {
      status = PosixError("ftruncate", path, errno);
    } else if (fsync(fd) != 0) {
      status = PosixError("fsync", path, errno);
    }
    close(fd);
    return status;
  }
};

}  // namespace

FileSystem* PosixFileSystem() {
  static FileSystem* const fs = new PosixFs();
  return fs;
}

}  // namespace luxrl::util
