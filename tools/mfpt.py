#!/usr/bin/env python3
"""Mean first-passage time (MFPT) from a sweep's `sweep.csv` (issue 13).

    python3 tools/mfpt.py OUT/sweep.csv [--key terrain.heights.features[0].std] [--svg FIG.svg]

Groups the episodes by the varied key and the controller. With d falls and
T steps walked in all (an episode that reaches the cap is censored: it adds
its steps, not a fall), the exponential model's maximum-likelihood MFPT is
T / d, and its 95 % interval for time-censored data is
[2T / chi2(0.975; 2d + 2), 2T / chi2(0.025; 2d)] (no upper bound when d = 0),
the chi-square quantiles exact (even degrees of freedom: the Poisson sum,
inverted by bisection; standard library only). Prints a Markdown table; --svg draws MFPT against the key on a
log axis, the intervals as bars.
"""
import csv
import math
import sys
from collections import defaultdict

def chi2_cdf_even(x, k):
    """CDF of the chi-square law with an even number k of degrees of freedom:
    1 − e^(−x/2) Σ_{j < k/2} (x/2)^j / j! (exact)."""
    half, term, total = x / 2.0, 1.0, 1.0
    for j in range(1, k // 2):
        term *= half / j
        total += term
    return 1.0 - math.exp(-half) * total


def chi2(p, k):
    """The p-quantile of chi-square with even k dof, by bisection on the exact CDF."""
    lo, hi = 0.0, 10.0 * k + 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if chi2_cdf_even(mid, k) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def estimate(steps, falls):
    lo = 2.0 * steps / chi2(0.975, 2 * falls + 2)
    if falls == 0:
        return None, lo, None
    hi = 2.0 * steps / chi2(0.025, 2 * falls)
    return steps / falls, lo, hi


def main(argv):
    path = argv[1]
    key = "terrain.heights.features[0].std"
    svg = None
    if "--key" in argv:
        key = argv[argv.index("--key") + 1]
    if "--svg" in argv:
        svg = argv[argv.index("--svg") + 1]
    groups = defaultdict(lambda: [0, 0, 0])  # episodes, steps, falls
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            g = groups[(float(row[key]), row["controller"])]
            g[0] += 1
            g[1] += int(row["steps_walked"])
            g[2] += row["status"] == "fell"
    xs = sorted({k[0] for k in groups})
    ctrls = sorted({k[1] for k in groups})
    print(f"| {key} | " + " | ".join(ctrls) + " |")
    print("|---|" + "---|" * len(ctrls))
    rows = {}
    for x in xs:
        cells = []
        for c in ctrls:
            n, t, d = groups[(x, c)]
            m, lo, hi = estimate(t, d)
            rows[(x, c)] = (m, lo, hi)
            if m is None:
                cells.append(f"> {lo:.0f} (0 of {n} fell, {t} steps)")
            else:
                cells.append(f"{m:.1f} [{lo:.1f}, {hi:.1f}] ({d} of {n} fell)")
        print(f"| {x:g} | " + " | ".join(cells) + " |")
    if svg:
        write_svg(svg, key, xs, ctrls, rows)


def write_svg(path, key, xs, ctrls, rows):
    w, h, ml, mr, mt, mb = 720, 440, 70, 170, 30, 55
    vals = [v for r in rows.values() for v in r if v]
    y0, y1 = math.log10(max(min(vals), 1.0)), math.log10(max(vals)) + 0.1
    x0, x1 = min(xs), max(xs)
    px = lambda x: ml + (x - x0) / ((x1 - x0) or 1.0) * (w - ml - mr)
    py = lambda v: h - mb - (math.log10(max(v, 1.0)) - y0) / ((y1 - y0) or 1.0) * (h - mt - mb)
    colours = ["#1f5ab4", "#cd2828", "#2a9d3a", "#7a4a1c", "#7f7f7f"]
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="13">',
           f'<rect width="{w}" height="{h}" fill="white"/>',
           f'<line x1="{ml}" y1="{h - mb}" x2="{w - mr}" y2="{h - mb}" stroke="black"/>',
           f'<line x1="{ml}" y1="{mt}" x2="{ml}" y2="{h - mb}" stroke="black"/>',
           f'<text x="{(ml + w - mr) / 2}" y="{h - 12}" text-anchor="middle">{key} [m]</text>',
           f'<text x="16" y="{(mt + h - mb) / 2}" transform="rotate(-90 16 {(mt + h - mb) / 2})" text-anchor="middle">MFPT [steps], log scale</text>']
    for e in range(int(math.floor(y0)), int(math.ceil(y1)) + 1):
        if y0 <= e <= y1:
            out.append(f'<text x="{ml - 6}" y="{py(10 ** e) + 4}" text-anchor="end">{10 ** e:g}</text>')
            out.append(f'<line x1="{ml}" y1="{py(10 ** e)}" x2="{w - mr}" y2="{py(10 ** e)}" stroke="#ddd"/>')
    for x in xs:
        out.append(f'<text x="{px(x)}" y="{h - mb + 18}" text-anchor="middle">{x:g}</text>')
    for i, c in enumerate(ctrls):
        col = colours[i % len(colours)]
        pts = []
        for x in xs:
            m, lo, hi = rows[(x, c)]
            top = hi if hi else 10 ** y1
            out.append(f'<line x1="{px(x) + 3 * i}" y1="{py(lo)}" x2="{px(x) + 3 * i}" y2="{py(top)}" stroke="{col}" stroke-opacity="0.5" stroke-width="2"/>')
            pts.append((px(x) + 3 * i, py(m if m else lo), m is None))
        out.append('<polyline fill="none" stroke="%s" stroke-width="2" points="%s"/>' % (col, " ".join(f"{a:.1f},{b:.1f}" for a, b, _ in pts)))
        for a, b, censored in pts:
            fill = "white" if censored else col
            out.append(f'<circle cx="{a:.1f}" cy="{b:.1f}" r="4" fill="{fill}" stroke="{col}"/>')
        out.append(f'<text x="{w - mr + 12}" y="{mt + 18 * i + 10}" fill="{col}">{c}</text>')
    out.append(f'<text x="{w - mr + 12}" y="{mt + 18 * len(ctrls) + 14}" font-size="11">open: no fall (lower bound)</text>')
    out.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main(sys.argv)
