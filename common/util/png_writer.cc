#include "common/util/png_writer.h"

#include <zlib.h>

#include <cstdio>

#include "absl/strings/str_cat.h"
#include "common/util/crc32.h"

namespace luxrl {
namespace {

void PutU32(std::string& out, uint32_t v) {
  out.push_back(static_cast<char>(v >> 24));
  out.push_back(static_cast<char>(v >> 16));
  out.push_back(static_cast<char>(v >> 8));
  out.push_back(static_cast<char>(v));
}

void PutChunk(std::string& out, const char type[4], const std::string& data) {
  PutU32(out, static_cast<uint32_t>(data.size()));
  std::string body(type, 4);
  body += data;
  out += body;
  PutU32(out, util::Crc32(body));
}

}  // namespace

std::string EncodePng(int width, int height, const std::vector<uint8_t>& rgb) {
  std::string raw;
  raw.reserve(static_cast<size_t>(height) * (1 + 3 * width));
  for (int y = 0; y < height; ++y) {
    raw.push_back(0);  // filter type: none
    raw.append(reinterpret_cast<const char*>(rgb.data()) +
                   static_cast<size_t>(y) * 3 * width,
               3 * width);
  }
  uLongf compressed_size = compressBound(raw.size());
  std::string compressed(compressed_size, '\0');
  compress2(reinterpret_cast<Bytef*>(compressed.data()), &compressed_size,
            reinterpret_cast<const Bytef*>(raw.data()), raw.size(),
            Z_BEST_COMPRESSION);
  compressed.resize(compressed_size);

  std::string out("\x89PNG\r\n\x1a\n", 8);
  std::string header;
  PutU32(header, width);
  PutU32(header, height);
  header += std::string("\x08\x02\x00\x00\x00",
                        5);  // 8-bit depth, RGB, deflate, no interlace
  PutChunk(out, "IHDR", header);
  PutChunk(out, "IDAT", compressed);
  PutChunk(out, "IEND", "");
  return out;
}

absl::Status WritePng(const std::string& path, int width, int height,
                      const std::vector<uint8_t>& rgb) {
  if (width <= 0 || height <= 0 ||
      rgb.size() != static_cast<size_t>(width) * height * 3) {
    return absl::InvalidArgumentError(
        "pixel buffer does not match the image size");
  }
  const std::string data = EncodePng(width, height, rgb);
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr)
    return absl::UnavailableError(absl::StrCat("cannot write ", path));
  const bool ok = std::fwrite(data.data(), 1, data.size(), f) == data.size();
  if (std::fclose(f) != 0 || !ok)
    return absl::DataLossError(absl::StrCat("short write: ", path));
  return absl::OkStatus();
}

}  // namespace luxrl
