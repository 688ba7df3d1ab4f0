#include "common/util/testing/file_systems.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "common/util/strings.h"

namespace luxrl::util::testing {

absl::Status ForwardingFileSystem::CreateDir(const std::string& path) {
  return real_->CreateDir(path);
}
absl::Status ForwardingFileSystem::WriteFileAtomic(const std::string& path,
                                                   std::string_view data) {
  return real_->WriteFileAtomic(path, data);
}
absl::StatusOr<std::string> ForwardingFileSystem::ReadFile(
    const std::string& path) {
  return real_->ReadFile(path);
}
absl::StatusOr<int64_t> ForwardingFileSystem::FileSize(
    const std::string& path) {
  return real_->FileSize(path);
}
absl::Status ForwardingFileSystem::Delete(const std::string& path) {
  return real_->Delete(path);
}
absl::Status ForwardingFileSystem::DeleteRecursively(const std::string& path) {
  return real_->DeleteRecursively(path);
}
absl::Status ForwardingFileSystem::Rename(const std::string& from,
                                          const std::string& to) {
  return real_->Rename(from, to);
}
absl::StatusOr<std::vector<std::string>> ForwardingFileSystem::List(
    const std::string& dir) {
  return real_->List(dir);
}
absl::StatusOr<std::unique_ptr<FileLock>> ForwardingFileSystem::Lock(
    const std::string& path) {
  return real_->Lock(path);
}
absl::StatusOr<std::unique_ptr<AppendFile>>
ForwardingFileSystem::NewAppendFile(const std::string& path) {
  return real_->NewAppendFile(path);
}
absl::StatusOr<std::unique_ptr<AppendFile>>
ForwardingFileSystem::OpenAppendFile(const std::string& path) {
  return real_->OpenAppendFile(path);
}
absl::Status ForwardingFileSystem::Truncate(const std::string& path,
                                            int64_t size) {
  return real_->Truncate(path, size);
}

namespace {

// An append file whose appends and syncs spend the crash budget.
class CrashingAppendFile : public AppendFile {
 public:
  CrashingAppendFile(std::unique_ptr<AppendFile> real, CrashingFileSystem* fs,
                     std::string path)
      : real_(std::move(real)), fs_(fs), path_(std::move(path)) {}
  absl::Status Append(std::string_view data) override {
    RETURN_IF_ERROR(fs_->Admit("append", path_));
    return real_->Append(data);
  }
  absl::Status Sync() override {
    RETURN_IF_ERROR(fs_->Admit("sync", path_));
    return real_->Sync();
  }

 private:
  std::unique_ptr<AppendFile> real_;
  CrashingFileSystem* fs_;
  std::string path_;
};

}  // namespace

absl::Status CrashingFileSystem::Admit(std::string_view what,
                                       const std::string& path) {
  if (crashed_.load() ||
      (budget_ >= 0 && operations_.load() >= budget_)) {
    crashed_.store(true);
    return absl::UnavailableError(
        absl::StrCat("simulated crash before ", Sv(what), " ", path));
  }
  ++operations_;
  return absl::OkStatus();
}

absl::Status CrashingFileSystem::CreateDir(const std::string& path) {
  RETURN_IF_ERROR(Admit("create_dir", path));
  return real_->CreateDir(path);
}
absl::Status CrashingFileSystem::WriteFileAtomic(const std::string& path,
                                                 std::string_view data) {
  RETURN_IF_ERROR(Admit("write", path));
  return real_->WriteFileAtomic(path, data);
}
absl::Status CrashingFileSystem::Delete(const std::string& path) {
  RETURN_IF_ERROR(Admit("delete", path));
  return real_->Delete(path);
}
absl::Status CrashingFileSystem::DeleteRecursively(const std::string& path) {
  RETURN_IF_ERROR(Admit("delete_recursively", path));
  return real_->DeleteRecursively(path);
}
absl::Status CrashingFileSystem::Rename(const std::string& from,
                                        const std::string& to) {
  RETURN_IF_ERROR(Admit("rename", from));
  return real_->Rename(from, to);
}
absl::StatusOr<std::unique_ptr<AppendFile>> CrashingFileSystem::NewAppendFile(
    const std::string& path) {
  RETURN_IF_ERROR(Admit("new_append_file", path));
  ASSIGN_OR_RETURN(std::unique_ptr<AppendFile> file,
                   real_->NewAppendFile(path));
  return std::make_unique<CrashingAppendFile>(std::move(file), this, path);
}
absl::StatusOr<std::unique_ptr<AppendFile>> CrashingFileSystem::OpenAppendFile(
    const std::string& path) {
  ASSIGN_OR_RETURN(std::unique_ptr<AppendFile> file,
                   real_->OpenAppendFile(path));
  return std::make_unique<CrashingAppendFile>(std::move(file), this, path);
}
absl::Status CrashingFileSystem::Truncate(const std::string& path,
                                          int64_t size) {
  RETURN_IF_ERROR(Admit("truncate", path));
  return real_->Truncate(path, size);
}

}  // namespace luxrl::util::testing
