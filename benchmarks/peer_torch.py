"""A peer for warpfly's flight kernel (issue 33, item 2): the same flight substep written as array code the way a
user would write it without warpfly, in PyTorch (eager and ``torch.compile``) on the same GPU, same swarm, same
substeps, checked against warpfly's float64 NumPy reference (warpfly/reference.py) so that the peer is the same
model.

    python benchmarks/peer_torch.py [--n 1000000] [--substeps 200] [--json peer.json]
    python benchmarks/peer_torch.py --check-numpy        (no GPU, no PyTorch: the port itself against the reference)

The peer itself (the model, written as array code; nothing of warpfly's kernels) is warpfly/peer.py.

Prints substeps/s of each peer and of warpfly's kernel (fast math and precise: warpfly's manual-control kernel,
one launch per 200 substeps) on the same swarm, the ratio, and each one's largest difference from the float64
reference after CHECK_SUBSTEPS substeps on the first CHECK_N butterflies.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from warpfly import reference as ref
from warpfly.peer import (CHECK_N, CHECK_SUBSTEPS, difference, random_manual_swarm, run_numpy, state_of, subset,
                          torch_peer)


def make_swarm(n: int, device: str, fast_math: bool, seed: int = 0):
    """n butterflies of the four shipped species (their defaults: the paper's body), random positions, headings,
    phases and manual inputs within each species' ranges (warpfly.peer.random_manual_swarm)."""
    return random_manual_swarm(n, device, fast_math=fast_math, seed=seed)[0]


def check_numpy(n: int = 256, steps: int = CHECK_SUBSTEPS) -> None:
    """The port against the reference in NumPy float64: equal to rounding."""
    sw = make_swarm(n, "cpu", False)
    P, st, ctl = ref.from_swarm(sw)
    print("numpy float64 port vs reference:", difference(run_numpy(P, st, ctl, steps), ref.run(P, st, ctl, n=steps), n))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--substeps", type=int, default=200, help="substeps timed per peer run (warpfly: one launch)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--check-numpy", action="store_true")
    ap.add_argument("--no-compile", action="store_true")
    a = ap.parse_args()
    if a.check_numpy:
        check_numpy()
        return
    import torch
    import warp as wp

    from warpfly.runtime import quiet_warp

    quiet_warp()
    dev = "cuda:0"
    n, S = a.n, a.substeps
    rows = []
    nc = min(CHECK_N, n)
    P, st, ctl = ref.from_swarm(make_swarm(n, "cpu", False))  # the starting state of every run below
    out = ref.run(subset(P, nc), subset(st, nc), {k: v[:nc].copy() for k, v in ctl.items()}, n=CHECK_SUBSTEPS)

    # warpfly's kernel on the same swarm: checked over CHECK_SUBSTEPS, then timed (one launch per S substeps)
    kernels = {}
    for fast in (True, False):
        k = make_swarm(n, dev, fast)
        k.advance(CHECK_SUBSTEPS, check=False)
        err = difference(state_of(k), out, nc)
        k.advance(S, check=False)
        wp.synchronize_device(dev)
        reps = 5
        t0 = time.perf_counter()
        for _ in range(reps):
            k.advance(S, check=False)
        wp.synchronize_device(dev)
        v = n * S * reps / (time.perf_counter() - t0)
        kernels[fast] = v
        rows.append({"name": f"warpfly kernel ({'fast math' if fast else 'precise'}, float32, manual control)",
                     "n": n, "substeps_per_s": v, "ratio": 1.0, "err": err})
        print(f"{rows[-1]['name']:52s} {v:10.3g} substeps/s  vs reference {err}", flush=True)
        del k

    def peer(dtype, substeps, reps, compile=False):
        row = torch_peer(make_swarm(n, dev, True), substeps, dtype=dtype, compile=compile, reps=reps)
        row["ratio"], row["ratio_precise"] = kernels[True] / row["substeps_per_s"], kernels[False] / row["substeps_per_s"]
        rows.append(row)
        print(f"{row['name']:52s} {row['substeps_per_s']:10.3g} substeps/s  warpfly fast/peer {row['ratio']:.1f}x, "
              f"precise/peer {row['ratio_precise']:.1f}x; vs reference {row['err']}; check run {row['check_run_s']:.1f} s",
              flush=True)

    peer("float32", 20, 3)
    peer("float64", 20, 1)
    if not a.no_compile:
        try:
            peer("float32", S, 5, compile=True)
        except Exception as err:  # noqa: BLE001 - report and go on: the eager rows stand
            print(f"torch.compile failed: {type(err).__name__}: {str(err)[:400]}")
    gpu = torch.cuda.get_device_name(0)
    print(f"N={n}, {S} substeps a timed run, {gpu}, torch {torch.__version__}, warp {wp.__version__}; check: first "
          f"{nc} butterflies after {CHECK_SUBSTEPS} substeps against warpfly/reference.py (float64)")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"gpu": gpu, "torch": torch.__version__, "n": n, "substeps": S, "check_n": nc,
                       "check_substeps": CHECK_SUBSTEPS, "rows": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
