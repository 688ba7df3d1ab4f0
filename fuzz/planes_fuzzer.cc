// Fuzz target: rl::DecodePlanes on transported planes. The input is the
// encoding's fields as they would arrive: num_planes and num_cells (int32,
// little-endian), then the int16 values. Decoding into a buffer of the
// spec's size must either succeed or refuse, never write past it.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "common/rl/features.h"
#include "fuzz/run_setup.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 8) return 0;
  luxrl::rl::EncodedPlanes encoded;
  std::memcpy(&encoded.num_planes, data, 4);
  std::memcpy(&encoded.num_cells, data + 4, 4);
  encoded.values.resize((size - 8) / 2);
  if (!encoded.values.empty()) {
    std::memcpy(encoded.values.data(), data + 8, encoded.values.size() * 2);
  }
  const luxrl::fuzz::RunSetup& run = luxrl::fuzz::DefaultRun();
  std::vector<float> out(static_cast<size_t>(run.spec.obs_floats()));
  luxrl::rl::DecodePlanes(run.spec, encoded, out.data()).IgnoreError();
  return 0;
}
