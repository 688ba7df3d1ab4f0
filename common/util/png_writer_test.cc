#include "common/util/png_writer.h"

#include <zlib.h>

#include <cstdio>
#include <string>
#include <vector>

#include "common/util/status_matchers.h"
#include "gtest/gtest.h"

namespace luxrl {
namespace {

uint32_t ReadU32(const std::string& s, size_t at) {
  return (static_cast<uint8_t>(s[at]) << 24) |
         (static_cast<uint8_t>(s[at + 1]) << 16) |
         (static_cast<uint8_t>(s[at + 2]) << 8) |
         static_cast<uint8_t>(s[at + 3]);
}

TEST(PngWriterTest, EncodesChunksThatDecodeToThePixels) {
  const int w = 3, h = 2;
  std::vector<uint8_t> rgb;
  for (int i = 0; i < w * h * 3; ++i)
    rgb.push_back(static_cast<uint8_t>(i * 13));
  const std::string png = EncodePng(w, h, rgb);
  ASSERT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  size_t at = 8;
  std::string idat;
  std::vector<std::string> types;
  while (at < png.size()) {
    const uint32_t len = ReadU32(png, at);
    const std::string type = png.substr(at + 4, 4);
    const std::string data = png.substr(at + 8, len);
    const uint32_t crc = ReadU32(png, at + 8 + len);
    const std::string body = png.substr(at + 4, 4 + len);
    EXPECT_EQ(
        crc, crc32(0, reinterpret_cast<const Bytef*>(body.data()), body.size()))
        << type;
    if (type == "IHDR") {
      EXPECT_EQ(ReadU32(data, 0), 3u);
      EXPECT_EQ(ReadU32(data, 4), 2u);
    }
    if (type == "IDAT") idat += data;
    types.push_back(type);
    at += 12 + len;
  }
  EXPECT_EQ(types, (std::vector<std::string>{"IHDR", "IDAT", "IEND"}));
  std::vector<uint8_t> raw(h * (1 + 3 * w));
  uLongf raw_size = raw.size();
  ASSERT_EQ(
      uncompress(raw.data(), &raw_size,
                 reinterpret_cast<const Bytef*>(idat.data()), idat.size()),
      Z_OK);
  ASSERT_EQ(raw_size, raw.size());
  for (int y = 0; y < h; ++y) {
    EXPECT_EQ(raw[y * (1 + 3 * w)], 0);  // filter byte
    for (int i = 0; i < 3 * w; ++i)
      EXPECT_EQ(raw[y * (1 + 3 * w) + 1 + i], rgb[y * 3 * w + i]);
  }
}

TEST(PngWriterTest, RejectsBadSizesAndUnwritablePaths) {
  EXPECT_THAT(WritePng("/tmp/x.png", 2, 2, std::vector<uint8_t>(5)),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_FALSE(
      WritePng("/nonexistent-dir/x.png", 1, 1, std::vector<uint8_t>(3)).ok());
  const std::string path = ::testing::TempDir() + "/one.png";
  EXPECT_OK(WritePng(path, 1, 1, std::vector<uint8_t>{1, 2, 3}));
}

}  // namespace
}  // namespace luxrl
