#!/usr/bin/env python3
"""tools/sharpness_bound.py — what calibrated mode probabilities can reach when the future is
uncertain: K mode endpoints on a one-dimensional Gaussian future (the along-track spread that
dominates a 6 s forecast), exact formulas, no sampling (docs/MODEL.md section 8).

  python3 tools/sharpness_bound.py [--modes 6] [--threshold 0.4] [--spacings 0.8,1.0,1.3,1.6]

Units are the future's standard deviation sigma: --threshold is the miss-rate distance over
sigma (AV2's 2 m at sigma 5 m is 0.4). For a set of mode positions every future point belongs
to its nearest mode (the minFDE mode). Calibrated probabilities are then the cells' masses,
so mean p(best) = sum of the squared masses and brier - minFDE = sum of P (1 - P)^2.
Printed per mode layout: minFDE, MR, mean p(best), brier - minFDE:
  - "k-medians": the layout that minimises the expected distance (what winner-takes-all
    training converges to; Lloyd's iteration with each mode at its cell's median);
  - "grid c": modes c sigma apart, centred (sharper probabilities, worse minFDE and MR).
"""
import argparse
import math
from statistics import NormalDist

N = NormalDist()


def phi(x):
    return 0.0 if math.isinf(x) else math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)


def cdf(x):
    return 0.0 if x == -math.inf else 1.0 if x == math.inf else N.cdf(x)


def cells(modes):
    """Cell bounds of sorted mode positions: midpoints between neighbours."""
    mids = [0.5 * (a + b) for a, b in zip(modes, modes[1:])]
    return list(zip([-math.inf] + mids, mids + [math.inf]))


def layout_stats(modes, threshold):
    """(minFDE, MR, mean p(best), brier - minFDE) of sorted mode positions, in sigma units."""
    fde = mr = sharp = gap = 0.0
    for m, (a, b) in zip(modes, cells(modes)):
        p = cdf(b) - cdf(a)
        lo, hi = max(a, min(m, b)), min(b, max(m, a))  # m clamped into the cell
        # E[|x - m|; x in [a, b]] with m inside the cell: both sides in closed form.
        left = m * (cdf(lo) - cdf(a)) + (phi(lo) - phi(a))
        right = (phi(hi) - phi(b)) - m * (cdf(b) - cdf(hi))
        fde += left + right
        near = max(0.0, cdf(min(b, m + threshold)) - cdf(max(a, m - threshold)))
        mr += p - near
        sharp += p * p
        gap += p * (1.0 - p) ** 2
    return fde, mr, sharp, gap


def k_medians(k, iterations=500):
    """Lloyd's iteration for the expected absolute distance: each mode at its cell's median."""
    modes = [N.inv_cdf((i + 0.5) / k) for i in range(k)]
    for _ in range(iterations):
        modes = [N.inv_cdf(0.5 * (cdf(a) + cdf(b))) for a, b in cells(modes)]
    return modes


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--modes", type=int, default=6)
    ap.add_argument("--threshold", type=float, default=0.4)
    ap.add_argument("--spacings", default="0.8,1.0,1.3,1.6")
    args = ap.parse_args()
    if args.modes < 1 or not args.threshold > 0:
        ap.error("--modes must be >= 1 and --threshold > 0")
    rows = [("k-medians", k_medians(args.modes))]
    for c in (float(x) for x in args.spacings.split(",")):
        rows.append((f"grid {c:g}", [c * (i - 0.5 * (args.modes - 1)) for i in range(args.modes)]))
    print(f"| layout ({args.modes} modes, threshold {args.threshold:g} sigma) | minFDE (sigma) | MR | mean p(best) | brier - minFDE |")
    print("|---|---|---|---|---|")
    for name, modes in rows:
        fde, mr, sharp, gap = layout_stats(modes, args.threshold)
        print(f"| {name} | {fde:.3f} | {mr:.3f} | {sharp:.3f} | {gap:.3f} |")


if __name__ == "__main__":
    main()
