// SHA-256 (FIPS 180-4), used by the league to name checkpoint blobs by their
// content and to verify them. Own implementation, no dependency (portable C++,
// about 275 MB/s on one core).
//
// Thread-safety: a Sha256 object is not thread-safe (one writer at a time);
// the free functions keep no state and are thread-safe.
#ifndef LUXRL_LEAGUE_SHA256_H_
#define LUXRL_LEAGUE_SHA256_H_

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace luxrl::league {

// Streaming hasher: Update() any number of times, then Finish().
class Sha256 {
 public:
  static constexpr size_t kDigestSize = 32;
  using Digest = std::array<uint8_t, kDigestSize>;

  Sha256() { Reset(); }

  // Back to the state of a new object.
  void Reset();
  void Update(const void* data, size_t size);
  void Update(std::string_view data) { Update(data.data(), data.size()); }
  // The digest of everything passed to Update() since the last Reset();
  // the object is Reset() afterwards.
  Digest Finish();

 private:
  void Compress(const uint8_t* block);

  std::array<uint32_t, 8> state_;
  std::array<uint8_t, 64> buffer_;
  size_t buffered_ = 0;       // bytes in buffer_
  uint64_t total_bytes_ = 0;  // bytes passed to Update() so far
};

// One-shot digest of `data`.
Sha256::Digest Sha256Digest(std::string_view data);
// 64 lower-case hex digits.
std::string DigestToHex(const Sha256::Digest& digest);
// DigestToHex(Sha256Digest(data)).
std::string Sha256Hex(std::string_view data);
// True iff `text` is 64 lower-case hex digits (the form Sha256Hex returns).
bool IsSha256Hex(std::string_view text);

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_SHA256_H_
