#include "common/util/file_system.h"

#include <sys/stat.h>
#include <unistd.h>

#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::util {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

// A fresh folder path for this test (not created).
std::string TestDir() {
  const ::testing::TestInfo* info =
      ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string dir =
      absl::StrCat(::testing::TempDir(), "/fs_", info->name(), "_", getpid());
  EXPECT_OK(PosixFileSystem()->DeleteRecursively(dir));
  return dir;
}

TEST(PosixFileSystemTest, WriteReadListDelete) {
  FileSystem* fs = PosixFileSystem();
  const std::string dir = TestDir();
  ASSERT_OK(fs->CreateDir(dir + "/a/b"));
  ASSERT_OK(fs->CreateDir(dir + "/a/b"));  // exists: OK
  ASSERT_OK(fs->WriteFileAtomic(dir + "/a/y", "hello"));
  ASSERT_OK(fs->WriteFileAtomic(dir + "/a/x", ""));
  ASSERT_OK(fs->WriteFileAtomic(dir + "/a/y", "hello!"));
  EXPECT_THAT(fs->ReadFile(dir + "/a/y"), IsOkAndHolds(std::string("hello!")));
  EXPECT_THAT(fs->FileSize(dir + "/a/y"), IsOkAndHolds(6));
  EXPECT_THAT(fs->List(dir + "/a"), IsOkAndHolds(ElementsAre("b", "x", "y")));
  EXPECT_THAT(fs->ReadFile(dir + "/missing"),
              StatusIs(absl::StatusCode::kNotFound));
  EXPECT_THAT(fs->FileSize(dir + "/a/b"),
              StatusIs(absl::StatusCode::kFailedPrecondition));
  ASSERT_OK(fs->Delete(dir + "/a/x"));
  EXPECT_THAT(fs->Delete(dir + "/a/x"), StatusIs(absl::StatusCode::kNotFound));
  ASSERT_OK(fs->DeleteRecursively(dir));
  EXPECT_THAT(fs->List(dir), StatusIs(absl::StatusCode::kNotFound));
  ASSERT_OK(fs->DeleteRecursively(dir));  // missing: OK
}

TEST(PosixFileSystemTest, RenameFolder) {
  FileSystem* fs = PosixFileSystem();
  const std::string dir = TestDir();
  ASSERT_OK(fs->CreateDir(dir + "/from"));
  ASSERT_OK(fs->WriteFileAtomic(dir + "/from/f", "1"));
  ASSERT_OK(fs->CreateDir(dir + "/to"));  // empty: replaced
  ASSERT_OK(fs->Rename(dir + "/from", dir + "/to"));
  EXPECT_THAT(fs->ReadFile(dir + "/to/f"), IsOkAndHolds(std::string("1")));
  EXPECT_THAT(fs->Rename(dir + "/from", dir + "/to"),
              StatusIs(absl::StatusCode::kNotFound));
  ASSERT_OK(fs->DeleteRecursively(dir));
}

// Hardening item 4: a planted FILE.tmp symlink made the atomic write
// overwrite the link's target, and the final rename replaced special files.
TEST(PosixFileSystemTest, AtomicWriteDoesNotFollowAPlantedTempLink) {
  FileSystem* fs = PosixFileSystem();
  const std::string dir = TestDir();
  ASSERT_OK(fs->CreateDir(dir));
  ASSERT_OK(fs->WriteFileAtomic(dir + "/victim", "precious"));
  ASSERT_EQ(symlink((dir + "/victim").c_str(), (dir + "/out.tmp").c_str()), 0);
  ASSERT_OK(fs->WriteFileAtomic(dir + "/out", "new data"));
  EXPECT_THAT(fs->ReadFile(dir + "/victim"),
              IsOkAndHolds(std::string("precious")));
  EXPECT_THAT(fs->ReadFile(dir + "/out"), IsOkAndHolds(std::string("new data")));
  struct stat st;
  ASSERT_EQ(lstat((dir + "/out").c_str(), &st), 0);
  EXPECT_TRUE(S_ISREG(st.st_mode));
  EXPECT_THAT(fs->List(dir), IsOkAndHolds(ElementsAre("out", "victim")));
  ASSERT_OK(fs->DeleteRecursively(dir));
}

TEST(PosixFileSystemTest, AtomicWriteRefusesToReplaceWhatIsNotARegularFile) {
  FileSystem* fs = PosixFileSystem();
  const std::string dir = TestDir();
  ASSERT_OK(fs->CreateDir(dir + "/folder"));
  ASSERT_OK(fs->WriteFileAtomic(dir + "/target", "kept"));
  ASSERT_EQ(symlink((dir + "/target").c_str(), (dir + "/link").c_str()), 0);
  ASSERT_EQ(mkfifo((dir + "/fifo").c_str(), 0600), 0);
  for (const char* name : {"folder", "link", "fifo"}) {
    EXPECT_THAT(fs->WriteFileAtomic(dir + "/" + name, "x"),
                StatusIs(absl::StatusCode::kFailedPrecondition,
                         HasSubstr("not a regular file")))
        << name;
  }
  EXPECT_THAT(fs->ReadFile(dir + "/target"), IsOkAndHolds(std::string("kept")));
  ASSERT_OK(fs->DeleteRecursively(dir));
}

TEST(PosixFileSystemTest, LockIsExclusive) {
  FileSystem* fs = PosixFileSystem();
  const std::string dir = TestDir();
  ASSERT_OK(fs->CreateDir(dir));
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<FileLock> lock, fs->Lock(dir + "/LOCK"));
  EXPECT_THAT(fs->Lock(dir + "/LOCK"),
              StatusIs(absl::StatusCode::kFailedPrecondition));
  lock.reset();
  EXPECT_OK(fs->Lock(dir + "/LOCK").status());
  ASSERT_OK(fs->DeleteRecursively(dir));
}

TEST(PosixFileSystemTest, AppendAndTruncate) {
  FileSystem* fs = PosixFileSystem();
  const std::string dir = TestDir();
  ASSERT_OK(fs->CreateDir(dir));
  const std::string path = dir + "/journal";
  EXPECT_THAT(fs->OpenAppendFile(path), StatusIs(absl::StatusCode::kNotFound));
  {
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<AppendFile> file,
                         fs->NewAppendFile(path));
    ASSERT_OK(file->Append("abc"));
    ASSERT_OK(file->Sync());
  }
  {
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<AppendFile> file,
                         fs->OpenAppendFile(path));
    ASSERT_OK(file->Append("def"));
    ASSERT_OK(file->Sync());
  }
  EXPECT_THAT(fs->ReadFile(path), IsOkAndHolds(std::string("abcdef")));
  ASSERT_OK(fs->Truncate(path, 2));
  EXPECT_THAT(fs->ReadFile(path), IsOkAndHolds(std::string("ab")));
  {
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<AppendFile> file,
                         fs->NewAppendFile(path));  // truncates
  }
  EXPECT_THAT(fs->FileSize(path), IsOkAndHolds(0));
  ASSERT_OK(fs->DeleteRecursively(dir));
}

}  // namespace
}  // namespace luxrl::util
