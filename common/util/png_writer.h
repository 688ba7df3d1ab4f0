// Writes 8-bit RGB images as PNG files (zlib-compressed IDAT, no filtering).
// Enough for pictures of maps; not a general image library.
#ifndef LUXRL_COMMON_UTIL_PNG_WRITER_H_
#define LUXRL_COMMON_UTIL_PNG_WRITER_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace luxrl {

// `rgb` holds width * height pixels, row-major from the top-left, 3 bytes each.
absl::Status WritePng(const std::string& path, int width, int height,
                      const std::vector<uint8_t>& rgb);

// The PNG file contents (for tests and in-memory use).
std::string EncodePng(int width, int height, const std::vector<uint8_t>& rgb);

}  // namespace luxrl

#endif  // LUXRL_COMMON_UTIL_PNG_WRITER_H_
