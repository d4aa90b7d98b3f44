"""Checks a demo screenshot: a real PNG, not blank or one colour, with the orange arm in it (or,
with `character`, the humanoid's blue shirt).

Standard library only (CI installs nothing for Python). Usage: check_screenshot.py FILE.PNG
[arm|character]
"""
import struct
import sys
import zlib


def read_png(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        chunk = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", chunk)
        elif kind == b"IDAT":
            idat += chunk
        pos += 12 + length
    width, height, depth, color, _, _, interlace = header
    assert depth == 8 and color in (2, 6) and interlace == 0, f"unsupported PNG {header}"
    channels = 3 if color == 2 else 4
    raw = zlib.decompress(idat)
    stride = width * channels
    rows, previous = [], bytearray(stride)
    for y in range(height):
        kind = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b = previous[i]
            c = previous[i - channels] if i >= channels else 0
            if kind == 1:
                line[i] = (line[i] + a) & 255
            elif kind == 2:
                line[i] = (line[i] + b) & 255
            elif kind == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif kind == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(line)
        previous = line
    pixels = [tuple(row[x * channels:x * channels + 3]) for row in rows for x in range(width)]
    return width, height, pixels


def main():
    width, height, pixels = read_png(sys.argv[1])
    subject = sys.argv[2] if len(sys.argv) > 2 else "arm"
    distinct = len(set(pixels))
    if subject == "character":
        # The humanoid's shirt is blue: clearly more blue than red.
        name, seen = "blue", sum(1 for r, g, b in pixels if b > 150 and b > r + 40)
    else:
        # The arm's links are orange: clearly more red than green, more green than blue.
        name, seen = "orange", sum(1 for r, g, b in pixels if r > 150 and r > g + 30 and g > b + 30)
    print(f"{sys.argv[1]}: {width}x{height}, {distinct} distinct colours, {seen} {name} pixels")
    assert width >= 640 and height >= 360, "too small"
    assert distinct > 500, "a blank or nearly single-colour image"
    assert seen > 1000, f"the {subject} is not visible"


if __name__ == "__main__":
    main()
