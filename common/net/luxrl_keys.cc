// luxrl_keys DIR: makes a run's ZeroMQ CURVE keys in DIR (server.key and
// client.key, owner-only; see common/net/curve.h). deploy/keys.sh RUN_DIR
// calls it with RUN_DIR/keys. Exit 0 on success, 1 on failure, 2 on usage.
#include <cstdio>
#include <string>

#include "common/net/curve.h"

int main(int argc, char** argv) {
  if (argc != 2 || std::string(argv[1]).empty() || argv[1][0] == '-') {
    std::fprintf(stderr, "usage: luxrl_keys DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  if (absl::Status s = luxrl::net::WriteCurveKeys(dir); !s.ok()) {
    std::fprintf(stderr, "luxrl_keys: %s\n", std::string(s.message()).c_str());
    return 1;
  }
  // Read back: what the processes of the run will load.
  absl::StatusOr<std::shared_ptr<const luxrl::net::CurveKeys>> keys =
      luxrl::net::LoadCurveKeys(dir);
  if (!keys.ok()) {
    std::fprintf(stderr, "luxrl_keys: %s\n",
                 std::string(keys.status().message()).c_str());
    return 1;
  }
  std::printf("keys: %s (server %s, client %s)\n", dir.c_str(),
              (*keys)->server.public_z85.c_str(),
              (*keys)->client.public_z85.c_str());
  return 0;
}
