#include "common/metrics/testing/event_file_reader.h"

#include <dirent.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "gtest/gtest.h"

namespace luxrl::metrics::testing {
namespace {

uint64_t LittleEndian(std::string_view bytes) {
  uint64_t value = 0;
  for (size_t i = bytes.size(); i-- > 0;) {
    value = (value << 8) | static_cast<uint8_t>(bytes[i]);
  }
  return value;
}

}  // namespace

uint32_t BitwiseCrc32c(std::string_view data) {
  uint32_t crc = 0xffffffffu;
  for (const char ch : data) {
    crc ^= static_cast<uint8_t>(ch);
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 1u) != 0 ? (crc >> 1) ^ 0x82F63B78u : crc >> 1;
    }
  }
  return crc ^ 0xffffffffu;
}

uint32_t MaskedCrc(uint32_t crc) {
  const uint32_t rotated = (crc >> 15) | (crc << 17);
  return rotated + 0xa282ead8u;
}

Records ReadTfRecords(const std::string& bytes) {
  Records out;
  size_t at = 0;
  while (at < bytes.size()) {
    if (bytes.size() - at < 12) {
      out.torn_tail = true;
      break;
    }
    const std::string_view header(bytes.data() + at, 8);
    const uint64_t length = LittleEndian(header);
    EXPECT_EQ(LittleEndian(std::string_view(bytes.data() + at + 8, 4)),
              MaskedCrc(BitwiseCrc32c(header)))
        << "length CRC at byte " << at;
    if (bytes.size() - at - 12 < length + 4) {
      out.torn_tail = true;
      break;
    }
    const std::string data = bytes.substr(at + 12, length);
    EXPECT_EQ(
        LittleEndian(std::string_view(bytes.data() + at + 12 + length, 4)),
        MaskedCrc(BitwiseCrc32c(data)))
        << "data CRC at byte " << at;
    out.records.push_back(data);
    at += 12 + length + 4;
  }
  return out;
}

std::vector<WireField> ParseWire(std::string_view data) {
  std::vector<WireField> fields;
  size_t at = 0;
  auto varint = [&](uint64_t* value) {
    *value = 0;
    for (int shift = 0; shift < 64 && at < data.size(); shift += 7) {
      const uint8_t b = static_cast<uint8_t>(data[at++]);
      *value |= static_cast<uint64_t>(b & 0x7f) << shift;
      if ((b & 0x80) == 0) return true;
    }
    return false;
  };
  while (at < data.size()) {
    uint64_t key = 0;
    if (!varint(&key)) {
      ADD_FAILURE() << "bad key varint";
      break;
    }
    WireField f;
    f.number = static_cast<int>(key >> 3);
    f.wire_type = static_cast<int>(key & 7);
    if (f.wire_type == 0) {
      EXPECT_TRUE(varint(&f.varint));
    } else if (f.wire_type == 1 || f.wire_type == 5) {
      const size_t n = f.wire_type == 1 ? 8 : 4;
      if (data.size() - at < n) {
        ADD_FAILURE() << "truncated fixed field";
        break;
      }
      f.varint = LittleEndian(data.substr(at, n));
      at += n;
    } else if (f.wire_type == 2) {
      uint64_t n = 0;
      if (!varint(&n) || data.size() - at < n) {
        ADD_FAILURE() << "bad length-delimited field";
        break;
      }
      f.bytes = std::string(data.substr(at, n));
      at += n;
    } else {
      ADD_FAILURE() << "unexpected wire type " << f.wire_type;
      break;
    }
    fields.push_back(std::move(f));
  }
  return fields;
}

DecodedEvent DecodeEvent(std::string_view data) {
  DecodedEvent e;
  for (const WireField& f : ParseWire(data)) {
    if (f.number == 1 && f.wire_type == 1) {
      std::memcpy(&e.wall_time, &f.varint, sizeof(double));
    } else if (f.number == 2 && f.wire_type == 0) {
      e.step = static_cast<int64_t>(f.varint);
    } else if (f.number == 3 && f.wire_type == 2) {
      e.file_version = f.bytes;
    } else if (f.number == 5 && f.wire_type == 2) {
      for (const WireField& v : ParseWire(f.bytes)) {
        EXPECT_EQ(v.number, 1);  // Summary.value
        std::string tag;
        std::optional<float> simple;
        for (const WireField& g : ParseWire(v.bytes)) {
          if (g.number == 1 && g.wire_type == 2) tag = g.bytes;
          if (g.number == 2 && g.wire_type == 5) {
            const uint32_t bits = static_cast<uint32_t>(g.varint);
            float value = 0;
            std::memcpy(&value, &bits, sizeof(value));
            simple = value;
          }
        }
        EXPECT_TRUE(simple.has_value()) << tag;
        e.scalars.emplace_back(tag, simple.value_or(0));
      }
    } else {
      ADD_FAILURE() << "unexpected Event field " << f.number;
    }
  }
  return e;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<DecodedEvent> ReadEvents(const std::string& path) {
  const Records records = ReadTfRecords(ReadAll(path));
  EXPECT_FALSE(records.torn_tail);
  std::vector<DecodedEvent> events;
  for (const std::string& r : records.records) events.push_back(DecodeEvent(r));
  return events;
}

std::vector<std::string> EventFiles(const std::string& dir) {
  std::vector<std::string> files;
  if (DIR* d = opendir(dir.c_str()); d != nullptr) {
    while (const dirent* entry = readdir(d)) {
      const std::string name = entry->d_name;
      if (name.rfind("events.out.tfevents.", 0) == 0) {
        files.push_back(dir + "/" + name);
      }
    }
    closedir(d);
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::map<std::string, std::vector<std::pair<int64_t, float>>> ScalarsInFolder(
    const std::string& dir) {
  std::map<std::string, std::vector<std::pair<int64_t, float>>> scalars;
  for (const std::string& file : EventFiles(dir)) {
    for (const DecodedEvent& e : ReadEvents(file)) {
      for (const auto& [tag, value] : e.scalars) {
        scalars[tag].emplace_back(e.step, value);
      }
    }
  }
  return scalars;
}

}  // namespace luxrl::metrics::testing
