# reacher_hard: DeepMind Control's reacher-hard, a variant of reacher_easy: the target's radius is DMC's
# _SMALL_TARGET, 0.015 m (reward and success: the fingertip within 0.015 + 0.01 m of its centre).
base: reacher_easy
name: reacher_hard
description: Put the fingertip of a two-link planar arm on a small random target (DMC's reacher-hard).
objects:
  - name: target
    radius_m: 0.015
