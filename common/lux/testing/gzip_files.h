// Files for tests of the readers of gzip JSON lines (traces, map corpora)
// and of the tools: gzip bytes that can be cut exactly at a line boundary,
// and a folder of their own per test.
#ifndef LUXRL_COMMON_LUX_TESTING_GZIP_FILES_H_
#define LUXRL_COMMON_LUX_TESTING_GZIP_FILES_H_

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace luxrl::lux::testing {

// The gzip (RFC 1952) file of `pieces` concatenated. Each piece is followed
// by a Z_SYNC_FLUSH, so the first k pieces decompress completely from the
// first (*piece_ends)[k - 1] bytes: a file cut there is a stream truncated
// exactly at a piece (e.g. line) boundary. The last piece ends the stream.
std::string GzipBytes(const std::vector<std::string>& pieces,
                      std::vector<size_t>* piece_ends = nullptr);

// The pieces as lines: each followed by '\n'.
std::string GzipLines(const std::vector<std::string>& lines,
                      std::vector<size_t>* line_ends = nullptr);

// A fresh, empty folder under ::testing::TempDir() named after the running
// test; removed with everything in it when this goes away.
class ScopedTestFolder {
 public:
  ScopedTestFolder();
  ~ScopedTestFolder();
  ScopedTestFolder(const ScopedTestFolder&) = delete;
  ScopedTestFolder& operator=(const ScopedTestFolder&) = delete;

  const std::string& path() const { return path_; }

  // Writes `bytes` to path()/name and returns that file's path.
  std::string Write(const std::string& name, std::string_view bytes) const;

 private:
  std::string path_;
};

}  // namespace luxrl::lux::testing

#endif  // LUXRL_COMMON_LUX_TESTING_GZIP_FILES_H_
