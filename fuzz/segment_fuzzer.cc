// Fuzz target: a trajectory segment as the learner receives it: protobuf
// parse, validation and lockstep replay (trajectory::ReplaySegment) with the
// default run's spec. The run id and model fingerprint are taken from the
// segment itself (those checks are plain comparisons), so that mutations
// reach the replay; at most 32 steps, as an actor's segments.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "common/trajectory/segment.h"
#include "fuzz/run_setup.h"
#include "proto/trajectory.pb.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  luxrl::proto::Segment segment;
  if (!segment.ParseFromArray(data, static_cast<int>(size))) return 0;
  const luxrl::fuzz::RunSetup& run = luxrl::fuzz::DefaultRun();
  luxrl::trajectory::ReplayExpectations expect;
  expect.run_id = segment.run_id();
  expect.model_fingerprint = segment.model_fingerprint();
  expect.max_steps = 32;
  luxrl::trajectory::RejectReason reason;
  const absl::Status replayed =
      luxrl::trajectory::ReplaySegment(segment, run.spec, run.step_options,
                                       run.env, expect, &reason)
          .status();
  // For checking what seeds reach: LUXRL_FUZZ_VERBOSE=1 prints each outcome.
  static const bool verbose = std::getenv("LUXRL_FUZZ_VERBOSE") != nullptr;
  if (verbose) std::fprintf(stderr, "segment: %s\n", replayed.ToString().c_str());
  return 0;
}
