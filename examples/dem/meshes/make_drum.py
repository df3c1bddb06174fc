#!/usr/bin/env python3
"""Writes drum.obj: a closed drum (cylinder with both end caps) of radius R and length L along the
y axis, centred at the origin, with N segments round. Usage: make_drum.py [R L N] > drum.obj"""
import math
import sys

R, L, N = (float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])) if len(sys.argv) > 3 else (0.25, 0.15, 64)
print(f"# drum: radius {R} m, length {L} m along y, {N} segments")
for y in (-L / 2, L / 2):
    for k in range(N):
        a = 2 * math.pi * k / N
        print(f"v {R * math.cos(a):.9f} {y:.9f} {R * math.sin(a):.9f}")
print(f"v 0 {-L / 2:.9f} 0")
print(f"v 0 {L / 2:.9f} 0")
c0, c1 = 2 * N + 1, 2 * N + 2  # cap centres (OBJ counts from 1)
for k in range(N):
    a, b = k + 1, (k + 1) % N + 1
    print(f"f {a} {b} {b + N} {a + N}")  # the mantle, as quads
    print(f"f {c0} {b} {a}")              # the cap at y = -L/2
    print(f"f {c1} {a + N} {b + N}")      # the cap at y = +L/2
