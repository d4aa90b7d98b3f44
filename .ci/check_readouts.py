"""Checks the arm demo's readouts printed at exit (`main ...` and `twin ...` lines).

Standard library only. Usage: check_readouts.py hidden|compare < demo-stdout
  hidden:  the twin is hidden and was never solved (its status is "disabled"), the main arm
           converged.
  compare: both arms are shown, both converged, and their errors differ (the twin is the other
           method solving from the same start, not a copy of the main arm).
"""
import re
import sys

mode = sys.argv[1]
text = sys.stdin.read()
print(text, end="")
line = re.compile(r"^(main|twin)( \(hidden\))? (.+): error ([0-9.e+-]+) m, (\d+) iterations?, (.+)$")
arms = {}
for row in text.splitlines():
    m = line.match(row)
    if m:
        arms[m.group(1)] = {
            "hidden": bool(m.group(2)),
            "method": m.group(3),
            "error": float(m.group(4)),
            "status": m.group(6),
        }
assert set(arms) == {"main", "twin"}, f"both readouts printed: {arms}"
main, twin = arms["main"], arms["twin"]
assert main["status"] == "converged" and not main["hidden"], main
assert main["method"] != twin["method"], (main, twin)
if mode == "hidden":
    assert twin["hidden"] and twin["status"] == "disabled", twin
    # Never solved: still at the start pose, far from the target.
    assert twin["error"] > 0.1, twin
elif mode == "compare":
    assert not twin["hidden"] and twin["status"] == "converged", twin
    assert twin["error"] != main["error"], (main, twin)
else:
    sys.exit(f"unknown mode {mode}")
print(f"readouts ({mode}): ok")
