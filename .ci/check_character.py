"""Checks the character example's readout printed at exit (the `hand: ...` line): the drawn hand
(after propagation) is within the 1 mm tolerance of the orb, and the report says converged with
the error that is drawn.

Standard library only. Usage: check_character.py < example-stdout
"""
import re
import sys

text = sys.stdin.read()
print(text, end="")
line = re.compile(r"^hand: drawn ([0-9.e+-]+) m from the orb, report (.+) \(([0-9.e+-]+) m\), weight (.+)$")
rows = [m for m in map(line.match, text.splitlines()) if m]
assert len(rows) == 1, f"one readout printed: {text!r}"
drawn, status, reported = float(rows[0].group(1)), rows[0].group(2), float(rows[0].group(3))
assert status == "converged", status
assert drawn <= 1e-3 + 1e-5, f"the drawn hand is {drawn} m from the orb"
assert abs(drawn - reported) <= 1e-5 + 1e-3 * drawn, (drawn, reported)
print("character readout: ok")
