#!/usr/bin/env python3
"""Runs the bad-input corpus of make_corpus.py against a keysmith binary.

    python3 tests/corpus/run_corpus.py --keysmith build/tools/keysmith CORPUS_DIR [--only PREFIX]

Each case runs in a fresh, empty output folder ({OUT} in its arguments), and
must:
  - exit with its code, within its time limit (a hang is a failure);
  - on failure, print exactly one `error:` line on stderr, holding every one
    of its words (case-insensitive);
  - leave in its output folder exactly the files it lists (none for a
    refusal), and leave the corpus folder as it was;
  - stay under its memory limit (the process's own peak resident size, from
    wait4), 300 MiB unless it says otherwise: the inputs are tiny, so a
    memory bomb shows up as gigabytes.
Exits 1 when a case fails, naming it and why. KEYSMITH_CORPUS_JOBS sets the
cases run at once (default: the number of cores); KEYSMITH_CORPUS_MEMORY_SCALE
multiplies the memory limits and KEYSMITH_CORPUS_AS_MIB=0 lifts the address
space cap, both for sanitizer builds (scripts/sanitize.sh).
"""
import argparse
import concurrent.futures
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time

DEFAULT_MAX_MIB = 300
SHAPE_FAILED = re.compile(r"^error: .*: shape '.*' failed: ")


def listing(folder):
    out = {}
    for base, dirs, files in os.walk(folder):
        for name in dirs + files:
            path = os.path.join(base, name)
            st = os.lstat(path)
            out[os.path.relpath(path, folder)] = (st.st_mode, st.st_size, st.st_mtime_ns)
    return out


def run_case(binary, c, work_root):
    out_dir = tempfile.mkdtemp(prefix="case-", dir=work_root)
    argv = [binary] + [a.replace("{OUT}", out_dir) for a in c["args"]]
    env = dict(os.environ, KEYSMITH_PROGRESS_SECONDS="1000")
    env.update(c.get("env", {}))  # a case about the environment's settings
    start = time.monotonic()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                            cwd=out_dir, env=env, start_new_session=True)
    timeout = c.get("timeout", 60)
    problems = []
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        problems.append("hung: no exit within %d s" % timeout)
    elapsed = time.monotonic() - start
    err = stderr.decode("utf-8", "replace")
    code = proc.returncode
    if not problems and code != c["exit"]:
        problems.append("exit %s, expected %d" % (code, c["exit"]))
    # A failed shape of a job has its own error line ("<source>: shape 'x'
    # failed: ..."); beyond those, a refusal says why in exactly one line.
    error_lines = [line for line in err.splitlines() if line.startswith("error:")]
    summary = [line for line in error_lines if not SHAPE_FAILED.search(line)]
    if c["exit"] in (1, 2, 3) and not problems:
        if len(summary) != 1:
            problems.append("%d error: lines besides failed shapes', expected one" % len(summary))
        else:
            line = " ".join(error_lines).lower()
            missing = [w for w in c["words"] if w.lower() not in line]
            if missing:
                problems.append("the error does not say %s" % ", ".join(repr(w) for w in missing))
    elif c["exit"] == 0 and error_lines:
        problems.append("an error: line on success")
    if c["exit"] == 4 and not problems:
        # A partial result names the failed shape and why, on one line.
        text = err.lower()
        missing = [w for w in c["words"] if w.lower() not in text]
        if missing:
            problems.append("stderr does not say %s" % ", ".join(repr(w) for w in missing))
    left = sorted(listing(out_dir))
    if left != sorted(c["leaves"]):
        problems.append("left %s in its output folder, expected %s" % (left or "nothing", c["leaves"] or "nothing"))
    shutil.rmtree(out_dir, ignore_errors=True)
    return problems, elapsed, err


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keysmith", required=True)
    ap.add_argument("--only", default="", help="run only the cases whose id starts with this")
    ap.add_argument("corpus")
    args = ap.parse_args()
    binary = os.path.abspath(args.keysmith)
    corpus = os.path.abspath(args.corpus)
    cases = [c for c in json.load(open(os.path.join(corpus, "cases.json")))["cases"] if c["id"].startswith(args.only)]
    before = listing(corpus)
    work_root = tempfile.mkdtemp(prefix="keysmith-corpus-")
    # Peak memory per case: each keysmith runs under this script's --measure
    # mode, which writes wait4's ru_maxrss of its one child to a file.
    wrapper = [sys.executable, os.path.abspath(__file__), "--measure"]
    failures = []
    jobs = int(os.environ.get("KEYSMITH_CORPUS_JOBS", os.cpu_count() or 1))

    def one(c):
        mem_file = tempfile.mktemp(prefix="rss-", dir=work_root)
        problems, elapsed, err = run_case_measured(wrapper, binary, c, work_root, mem_file)
        return c, problems, elapsed, err

    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        for c, problems, elapsed, err in pool.map(one, cases):
            status = "ok" if not problems else "FAIL"
            print("%-4s %-48s %5.2f s" % (status, c["id"], elapsed), flush=True)
            if problems:
                failures.append(c["id"])
                for p in problems:
                    print("       %s" % p)
                for line in err.splitlines()[-3:]:
                    print("       | %s" % line)
    after = listing(corpus)
    if after != before:
        changed = sorted(set(after.items()) ^ set(before.items()))
        print("FAIL the corpus folder changed: %s" % sorted({k for k, _ in changed}))
        failures.append("corpus folder")
    shutil.rmtree(work_root, ignore_errors=True)
    print("%d of %d cases passed" % (len(cases) - len([f for f in failures if f != "corpus folder"]), len(cases)))
    return 1 if failures else 0


def run_case_measured(wrapper, binary, c, work_root, mem_file):
    """run_case through the --measure wrapper, then the memory check."""
    problems, elapsed, err = run_case(wrapper[0], dict(c, args=wrapper[1:] + [mem_file, binary] + c["args"]),
                                      work_root)
    try:
        peak_mib = int(open(mem_file).read()) / 1024.0
        os.remove(mem_file)
    except (OSError, ValueError):
        peak_mib = None
    limit = c.get("max_mib", DEFAULT_MAX_MIB) * float(os.environ.get("KEYSMITH_CORPUS_MEMORY_SCALE", "1"))
    if peak_mib is not None and peak_mib > limit:
        problems.append("peak memory %.0f MiB, the limit is %.0f MiB" % (peak_mib, limit))
    return problems, elapsed, err


def measure(argv):
    """--measure MEM_FILE BINARY ARGS...: runs BINARY, writes its peak RSS (KiB), exits with its status.

    The child's address space is capped (KEYSMITH_CORPUS_AS_MIB, default
    4096; 0: none, for sanitizer builds, which reserve terabytes of it), so
    that a memory bomb fails fast instead of taking the machine."""
    mem_file, command = argv[0], argv[1:]
    cap_mib = int(os.environ.get("KEYSMITH_CORPUS_AS_MIB", "4096"))
    pid = os.fork()
    if pid == 0:
        try:
            if cap_mib > 0:
                resource.setrlimit(resource.RLIMIT_AS, (cap_mib << 20, cap_mib << 20))
            os.execv(command[0], command)
        finally:
            os._exit(127)
    signal.signal(signal.SIGTERM, lambda *_: os.kill(pid, signal.SIGKILL))
    _, status, usage = os.wait4(pid, 0)
    with open(mem_file, "w") as f:
        f.write(str(usage.ru_maxrss))
    if os.WIFSIGNALED(status):
        return 128 + os.WTERMSIG(status)
    return os.WEXITSTATUS(status)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--measure":
        sys.exit(measure(sys.argv[2:]))
    sys.exit(main())
