#!/usr/bin/env python3
"""Sorts the ThreadSanitizer reports of one log (scripts/sanitize.sh tsan).

Debian's gRPC is not built with TSan, so TSan cannot see the synchronisation
inside it (slice and arena reuse, completion queues, status hand-offs between
its threads) and reports the accesses on either side of it. A report counts as
gRPC-internal when every access stack in it runs through gRPC's own code
(libgrpc, libgpr, libupb, grpcpp); any other report - a race between our own threads,
or between our code and a gRPC callback - is ours, and fails the run.

  tsan_triage.py LOG   prints tsan_reports=, tsan_grpc_internal=, tsan_ours=
                       and each report of ours; exits 1 if there is one.
"""
import re
import sys

ACCESS = re.compile(r"^  (?:Previous )?(?:[Ww]rite|[Rr]ead|[Aa]tomic [a-z]+)\b.*:$")
GRPC_FRAME = re.compile(r"libgrpc[^ ]*\.so|libgpr\.so|libupb\.so|/grpcpp/|grpc_core::|grpc::")


def access_stacks(report):
    """The stacks of the accesses (not of the allocation or the threads)."""
    stacks, current = [], None
    for line in report.splitlines():
        if ACCESS.match(line):
            current = []
            stacks.append(current)
        elif current is not None and line.startswith("    #"):
            current.append(line)
        else:
            current = None
    return stacks


def main(path):
    text = open(path, errors="replace").read()
    reports = [r for r in text.split("==================") if "WARNING: ThreadSanitizer" in r]
    ours = []
    for report in reports:
        stacks = access_stacks(report)
        # An empty stack is an access TSan no longer remembers: it neither
        # clears nor blames the report.
        known = [s for s in stacks if s]
        internal = known and all(any(GRPC_FRAME.search(f) for f in s) for s in known)
        if not internal:
            ours.append(report)
    print(f"tsan_reports={len(reports)} tsan_grpc_internal={len(reports) - len(ours)} "
          f"tsan_ours={len(ours)}")
    for report in ours:
        print(report)
    return 1 if ours else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
