#include "common/util/crc32.h"

#include <cstdint>
#include <string>

#include "gtest/gtest.h"

namespace luxrl::util {
namespace {

TEST(Crc32Test, KnownValues) {
  EXPECT_EQ(Crc32(""), 0u);
  // The standard check value of CRC-32 (IEEE).
  EXPECT_EQ(Crc32("123456789"), 0xcbf43926u);
  EXPECT_EQ(Crc32("The quick brown fox jumps over the lazy dog"), 0x414fa339u);
}

TEST(Crc32Test, ExtendEqualsWhole) {
  std::string data;
  for (int i = 0; i < 1000; ++i) data.push_back(static_cast<char>(i * 7));
  for (size_t split : {size_t{0}, size_t{1}, size_t{499}, data.size()}) {
    const std::string a = data.substr(0, split);
    const std::string b = data.substr(split);
    EXPECT_EQ(Crc32Extend(Crc32(a), b), Crc32(data)) << split;
    EXPECT_EQ(Crc32Extend(Crc32(a), b.data(), b.size()), Crc32(data)) << split;
  }
}

}  // namespace
}  // namespace luxrl::util
