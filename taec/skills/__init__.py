"""The skill library, the paper's Sec. III-A: task-agnostic, ego-centric motion skills.

In pipeline order: :mod:`~taec.skills.lattice` (cubic curvature spirals to end nodes in
the ego frame, by Newton's method), :mod:`~taec.skills.speed_profile` (cubic v(t) from
v0, a0, horizon, v_end), :mod:`~taec.skills.compose` (raw trajectories of x, y, heading,
v), :mod:`~taec.skills.library` (windows of T steps, stride T/2, in each window's ego
frame, then the 5-D lookup-table filter; its compiled passes over the windows in
:mod:`~taec.skills.library_kernels`), :mod:`~taec.skills.diversity` (which share of
the smooth feasible 1-s manoeuvres the library, or a decoder, reaches) and
:mod:`~taec.skills.figures` (Fig. 3 and the diversity panels). Nothing here imports torch
at import time: the library stage runs without it.
"""
