"""Bounds that the scene, the command-line options and checkpoints check their numbers against (one place, so that
the scene schema needs neither the CLI's modules nor the checkpoint's)."""

SEED_MAX = 2**31 - 1  # seeds (the scene's and --seed) reach the kernels as 32-bit ints
NUMBER_MAX = 1.0e12  # no number in a scene means more (float32, what the kernels compute in, overflows at 3.4e38)
