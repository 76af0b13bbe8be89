#!/usr/bin/env python3
"""Where the server's CPU goes per update of a single-update action stream.

Runs the running example of bench/service_bench (OPPORTUNE_BENCH_ONLY=example),
records the server process with `perf record --call-graph dwarf` during its first
stream phase (1 stream x 64 robots, one update per message), and splits the samples:

  by part: the innermost frame of the service's own code (the store, the decision,
      the fingerprint, ...) or of gRPC's read and write paths; what has none of them
      is gRPC's core (polling, the completion queue, the transport);
  by kind: the leafmost frame that is a system call, the allocator, protobuf or a
      mutex.

Each share is also given in microseconds of server CPU per update, from the bench's
own count (server CPU time from /proc over the updates answered). Needs perf and a
build with bench/service_bench (`make build`); run from the repository's root:

  python3 scripts/stream_profile.py [build]
  python3 scripts/stream_profile.py /tmp/stream-profile-XXXX   # an earlier run's data

Nothing is asserted: the figures vary with the machine's load (docs/benchmarks.md).
"""

import collections
import os
import re
import subprocess
import sys
import tempfile
import time

PARTS = [
    ("SQLite store", r"sqlite3|SqliteSessionStore"),
    ("update fingerprint", r"UpdateFingerprint|Sha256|EVP_|sha256"),
    ("stored answer", r"EncodeStoredAnswer|DecodeStoredAnswer|LastAnswer"),
    ("decision (RobotUpdates::Decide)", r"RobotUpdates::Decide"),
    ("updates (Act, ActBatch: checks, locks)",
     r"RobotUpdates::ActBatch|RobotUpdates::Act\b|SessionManager::Act"),
    ("counts and logs", r"(ActionStreams|PlannerService)::Report|Metrics::|spdlog"),
    ("answers (AnswerUpdates)", r"(ActionStreams|PlannerService)::AnswerUpdates"),
    # The reactor's own code (Pump, Work), before its callbacks' names match below;
    # StreamReactor and PlannerService::Stream* are its names before action_streams.
    ("stream reactor", r"ActionStreams::Reactor<[^>]*>::(Pump|Work|Then)|"
                       r"StreamReactor<[^>]*>::(Pump|Work|Then)|ActionStreams::(Run|Work)\b|"
                       r"PlannerService::Streams::(Run|Work)\b"),
    ("gRPC write path", r"StartWrite|CallOpSendMessage|OnWriteDone"),
    ("gRPC read path", r"CallOpRecvMessage|OnReadDone|StartRead"),
]
KINDS = [
    ("sendmsg", r"sendmsg"), ("recvmsg", r"recvmsg"), ("pwrite", r"pwrite"),
    ("stat", r"fstatat|newfstatat"), ("epoll", r"epoll_wait|do_epoll"),
    ("futex, scheduling", r"futex|__schedule|\bschedule\b"),
    ("malloc, free", r"malloc|free|_int_|operator new|operator delete|cfree"),
    ("protobuf", r"google::protobuf|_InternalSerialize|_InternalParse|ByteSizeLong"),
    ("mutex", r"Mutex::|pthread_mutex"),
]


def first_match(frames, table, default):
    for frame in frames:  # leaf first
        for name, rx in table:
            if re.search(rx, frame):
                return name
    return default


def main():
    build = sys.argv[1] if len(sys.argv) > 1 else "build"
    if os.path.exists(os.path.join(build, "perf.data")):  # an earlier run's, again
        return report(build)
    out = tempfile.mkdtemp(prefix="stream-profile-")
    log = open(os.path.join(out, "bench.txt"), "w+")
    env = dict(os.environ, OPPORTUNE_BENCH_ONLY="example")
    bench = subprocess.Popen(["stdbuf", "-oL", f"{build}/bench/service_bench"],
                             stdout=log, stderr=subprocess.STDOUT, env=env)
    text = ""
    for _ in range(1200):  # the stream phase follows the on-demand calls
        log.seek(0)
        text = log.read()
        if "on-demand action" in text or bench.poll() is not None:
            break
        time.sleep(0.05)
    server = subprocess.run(["pgrep", "-P", str(bench.pid)], capture_output=True,
                            text=True).stdout.split()
    if not server:
        sys.exit("no server process found:\n" + text)
    data = os.path.join(out, "perf.data")
    time.sleep(0.3)
    subprocess.run(["perf", "record", "-q", "-F", "1500", "--call-graph", "dwarf,16384",
                    "-p", server[0], "-o", data, "--", "sleep", "2.5"],
                   stderr=subprocess.DEVNULL)
    bench.wait()
    log.close()
    report(out)


def report(out):
    """Splits the samples of `out`/perf.data (`out`/bench.txt has the update count)."""
    data = os.path.join(out, "perf.data")
    with open(os.path.join(out, "bench.txt")) as log:
        text = log.read()
    line = next((l for l in text.splitlines() if "1 stream(s)" in l), "")
    print(line.strip())
    m = re.search(r"server CPU ([0-9.]+) s for ([0-9]+) updates", line)
    us = float(m.group(1)) * 1e6 / float(m.group(2)) if m else 0.0
    script = subprocess.run(["perf", "script", "-i", data, "-F", "ip,sym"],
                            capture_output=True, text=True).stdout
    samples, frames = [], []
    for row in script.splitlines():
        if not row.strip():
            if frames:
                samples.append(frames)
            frames = []
            continue
        parts = row.strip().split(None, 1)
        frames.append(parts[1] if len(parts) > 1 else "")
    if frames:
        samples.append(frames)
    n = len(samples) or 1
    for title, table, default in (("by part", PARTS, "gRPC core (polling, queue, transport)"),
                                  ("by kind", KINDS, "other")):
        counts = collections.Counter(first_match(s, table, default) for s in samples)
        print(f"{title} ({len(samples)} samples, {us:.1f} us of server CPU per update):")
        for name, count in counts.most_common():
            print(f"  {100 * count / n:5.1f}%  {us * count / n:5.2f} us  {name}")
    print(f"(perf data and the bench's output: {out})")


if __name__ == "__main__":
    main()
