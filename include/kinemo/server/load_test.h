// A bounded load generator for the live API: N concurrent sessions, each streaming one
// frame per request at a fixed rate (30 frames/s by default) on loopback, for a fixed
// time, then stopping. Latency of a frame is measured from the moment it was due to be
// sent (its place in the 30 Hz schedule) to the server's reply, so a client that falls
// behind because the server is slow sees that delay in its latencies.
#pragma once

#include <functional>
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
  // Which session counts are run. Empty (default): a search - the count doubles from 1
  // until a step fails or `max_sessions` is reached, then the gap between the largest
  // passing and the smallest failing count is bisected until it is at most
  // `resolution_fraction` of the passing count (or 1). Non-empty: exactly these counts, in
  // order, stopping at the first failing one.
  std::vector<int> session_counts;
  int max_sessions = 256;
  // 0.125: the answer is known to within an eighth (e.g. between 64 and 72), which takes
  // three bisection steps after the doubling; finer steps would cost minutes each on a
  // shared machine for a difference smaller than run-to-run variation.
  double resolution_fraction = 0.125;
  // Every step is run this many times (each a fresh set of sessions). On a machine shared
  // with other work a single run is hit by other processes' stalls at any N (docs/results/
  // live.md measured 100+ ms stalls turning a passing N into a failing one); the median of
  // three runs ignores one such run without hiding a load the server itself cannot carry.
  int trials = 3;
  double frame_rate_hz = 30.0;    // per session (a camera's rate)
  double step_duration_s = 5.0;   // streaming time per trial
  // Pass criteria of a step: the median over its trials of the p99 latency below one frame
  // period at 30 Hz, and no frame lost (failed request, error status or timeout) in any
  // trial.
  double max_p99_latency_ms = 33.0;
  // A request without a reply for this long counts as dropped.
  double request_timeout_s = 2.0;

  bool IsValid(std::string* error) const;
};

// One run of N sessions.
struct LoadTestTrial {
  long frames_sent = 0;
  long frames_dropped = 0;  // failed, non-200 or timed out
  long frames_late = 0;     // sent over a frame period after their due time (slow replies)
  double p50_ms = 0, p90_ms = 0, p99_ms = 0, max_ms = 0;
  double achieved_rate_hz = 0;  // frames per second per session actually sent
  double load_average = 0;      // the machine's 1-minute load average at the trial's start
};

struct LoadTestStep {
  int sessions = 0;
  std::vector<LoadTestTrial> trials;
  double median_p99_ms = 0;  // median over the trials of their p99
  double worst_p99_ms = 0;
  long frames_dropped = 0;   // over all trials
  bool passed = false;
};

struct LoadTestSummary {
  std::vector<LoadTestStep> steps;   // in the order they were run
  int largest_passing_sessions = 0;  // 0 when every step failed
  int smallest_failing_sessions = 0; // 0 when no step failed
  double load_average_start = 0, load_average_end = 0;  // 1-minute, of the machine
  std::string message;
};

// Runs the sweep against a running server, streaming `motion` (looped, times shifted)
// in every session. `progress` (optional) is called after every step. Throws InvalidArgument for invalid options or an empty motion, and
// IoError when the server cannot be reached or refuses to create a session.
LoadTestSummary RunLoadTest(const LoadTestOptions& options, const Motion& motion,
                            const std::function<void(const LoadTestStep&)>& progress = {});

}  // namespace kinemo::server
