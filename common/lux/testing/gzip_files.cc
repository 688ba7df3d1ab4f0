#include "common/lux/testing/gzip_files.h"

#include <unistd.h>
#include <zlib.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "common/util/check.h"
#include "gtest/gtest.h"

namespace luxrl::lux::testing {

std::string GzipBytes(const std::vector<std::string>& pieces,
                      std::vector<size_t>* piece_ends) {
  z_stream z;
  std::memset(&z, 0, sizeof(z));
  // 15 + 16: a gzip header and trailer around the deflate stream.
  LUXRL_CHECK(deflateInit2(&z, Z_BEST_COMPRESSION, Z_DEFLATED, 15 + 16, 8,
                           Z_DEFAULT_STRATEGY) == Z_OK);
  // No pieces: one empty piece, so the stream still has its header and end.
  const std::vector<std::string> all =
      pieces.empty() ? std::vector<std::string>{""} : pieces;
  std::string out;
  if (piece_ends != nullptr) piece_ends->clear();
  for (size_t i = 0; i < all.size(); ++i) {
    const int flush = i + 1 == all.size() ? Z_FINISH : Z_SYNC_FLUSH;
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(all[i].data()));
    z.avail_in = static_cast<uInt>(all[i].size());
    do {
      char buffer[1 << 14];
      z.next_out = reinterpret_cast<Bytef*>(buffer);
      z.avail_out = sizeof(buffer);
      const int ret = deflate(&z, flush);
      // Z_BUF_ERROR: nothing left to do after a full buffer; not an error.
      LUXRL_CHECK(ret == Z_OK || ret == Z_STREAM_END || ret == Z_BUF_ERROR);
      out.append(buffer, sizeof(buffer) - z.avail_out);
    } while (z.avail_out == 0);
    if (piece_ends != nullptr && !pieces.empty()) {
      piece_ends->push_back(out.size());
    }
  }
  deflateEnd(&z);
  return out;
}

std::string GzipLines(const std::vector<std::string>& lines,
                      std::vector<size_t>* line_ends) {
  std::vector<std::string> pieces;
  for (const std::string& line : lines) pieces.push_back(line + "\n");
  return GzipBytes(pieces, line_ends);
}

ScopedTestFolder::ScopedTestFolder() {
  const ::testing::TestInfo* info =
      ::testing::UnitTest::GetInstance()->current_test_info();
  LUXRL_CHECK(info != nullptr);
  std::string name = absl::StrCat(info->test_suite_name(), "_", info->name());
  for (char& c : name) {
    if (c == '/') c = '_';  // parameterized names
  }
  std::string temp = ::testing::TempDir();
  while (temp.size() > 1 && temp.back() == '/') temp.pop_back();
  static int folders = 0;  // several in one test get their own
  path_ = absl::StrCat(temp, "/luxrl_", name, "_", static_cast<int>(getpid()),
                       "_", folders++);
  std::filesystem::remove_all(path_);
  LUXRL_CHECK(std::filesystem::create_directories(path_));
}

ScopedTestFolder::~ScopedTestFolder() {
  std::error_code ignored;
  std::filesystem::remove_all(path_, ignored);
}

std::string ScopedTestFolder::Write(const std::string& name,
                                    std::string_view bytes) const {
  const std::string path = absl::StrCat(path_, "/", name);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  LUXRL_CHECK(out.good());
  return path;
}

}  // namespace luxrl::lux::testing
