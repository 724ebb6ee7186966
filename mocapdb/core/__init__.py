"""The vocabulary and the maths every layer stands on: errors, atomic writes, Arrow
buffers, parameter tables, rotations, splines, filters, the canonical skeleton and the
body vocabulary. Imports nothing of the project above it."""
