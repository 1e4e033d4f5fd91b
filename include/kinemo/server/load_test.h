// A bounded load generator for the live API: N concurrent sessions, each streaming one
// frame per request at a fixed rate (30 frames/s by default) on loopback, for a fixed
// time, then stopping. Latency of a frame is measured from the moment it was due to be
// sent (its place in the 30 Hz schedule) to the server's reply, so a client that falls
// behind because the server is slow sees that delay in its latencies.
#pragma once

#include <string>
#include <vector>

#include "kinemo/core/motion.h"

namespace kinemo::server {

struct LoadTestOptions {
  // Target: a server on this machine. Only loopback addresses are accepted (127.0.0.0/8,
  // "localhost", "::1"): a load test must never leave the machine.
  std::string host = "127.0.0.1";
  int port = 8080;
  std::string action;             // action id the sessions are created for
  std::string layout;             // layout id of `motion`
  // Session counts to try, in order; the sweep stops at the first step that fails the
  // criteria below (larger ones would fail too and only load the machine).
  std::vector<int> session_counts = {1, 2, 4, 8, 16, 32, 64, 128};
  double frame_rate_hz = 30.0;    // per session (a camera's rate)
  double step_duration_s = 5.0;   // streaming time per step
  // Pass criteria of a step: p99 latency below one frame period at 30 Hz, and no frame
  // lost (failed request, error status or timeout).
  double max_p99_latency_ms = 33.0;
  // A request without a reply for this long counts as dropped.
  double request_timeout_s = 2.0;

  bool IsValid(std::string* error) const;
};

struct LoadTestStep {
  int sessions = 0;
  long frames_sent = 0;
  long frames_dropped = 0;  // failed, non-200 or timed out
  long frames_late = 0;     // sent after their due time because the previous reply was slow
  double p50_ms = 0, p90_ms = 0, p99_ms = 0, max_ms = 0;
  double achieved_rate_hz = 0;  // frames per second per session actually sent
  bool passed = false;
};

struct LoadTestSummary {
  std::vector<LoadTestStep> steps;
  int largest_passing_sessions = 0;  // 0 when even the first step failed
  std::string message;
};

// Runs the sweep against a running server, streaming `motion` (looped, times shifted)
// in every session. Throws InvalidArgument for invalid options or an empty motion, and
// IoError when the server cannot be reached or refuses to create a session.
LoadTestSummary RunLoadTest(const LoadTestOptions& options, const Motion& motion);

}  // namespace kinemo::server
