"""Pure trajectory maths: quintic segments, junction derivatives, time allocation,
exact limit checks, per-segment local frames and the closed-form optimal law.

numpy and scipy only; no files, sockets or MAVLink; vectorised over segments.
"""
