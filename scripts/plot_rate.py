#!/usr/bin/env python3
"""Plots success against replan rate at a fixed N from bench JSON lines: one point per
file (its episodes' mean replan rate and S, with the 95 % Wilson interval of S).

Usage: python3 scripts/plot_rate.py OUT.svg LABEL=FILE.jsonl...   (no third-party packages)
"""
import json
import math
import sys


def wilson(k, n, z=1.96):
    if n == 0:
        return 0.0, 0.0
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def main():
    out, args = sys.argv[1], sys.argv[2:]
    pts = []
    for a in args:
        label, path = a.split("=", 1)
        eps = [json.loads(l) for l in open(path)]
        eps = [e for e in eps if not e.get("summary")]
        k, n = sum(e["success"] for e in eps), len(eps)
        hz = sum(e["replan_hz"] for e in eps) / n
        lo, hi = wilson(k, n)
        pts.append((hz, k / n, lo, hi, f"{label} ({k}/{n})"))
    W, H, L, R, T, B = 560, 360, 60, 30, 30, 50
    hzmax = max(p[0] for p in pts) * 1.2
    x = lambda v: L + (W - L - R) * v / hzmax
    y = lambda v: H - B - (H - T - B) * v
    svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
           f'<rect width="{W}" height="{H}" fill="white"/>',
           f'<line x1="{L}" y1="{H-B}" x2="{W-R}" y2="{H-B}" stroke="black"/>',
           f'<line x1="{L}" y1="{T}" x2="{L}" y2="{H-B}" stroke="black"/>',
           f'<text x="{(W+L)/2}" y="{H-12}" text-anchor="middle">replan rate (Hz), MPPI N = 39, η ∈ [5, 10], modeled timing</text>',
           f'<text x="16" y="{(H-B+T)/2}" transform="rotate(-90 16 {(H-B+T)/2})" text-anchor="middle">S (%), 95 % Wilson interval</text>']
    for v in range(0, 101, 20):
        svg.append(f'<text x="{L-6}" y="{y(v/100)+4}" text-anchor="end">{v}</text>')
        svg.append(f'<line x1="{L}" y1="{y(v/100)}" x2="{W-R}" y2="{y(v/100)}" stroke="#eee"/>')
    for t in range(0, int(hzmax) + 1, 2):
        svg.append(f'<text x="{x(t)}" y="{H-B+16}" text-anchor="middle">{t}</text>')
    for hz, s, lo, hi, label in pts:
        svg.append(f'<line x1="{x(hz)}" y1="{y(lo)}" x2="{x(hz)}" y2="{y(hi)}" stroke="#1f77b4" stroke-width="2"/>')
        svg.append(f'<circle cx="{x(hz)}" cy="{y(s)}" r="4" fill="#1f77b4"/>')
        svg.append(f'<text x="{x(hz)+8}" y="{y(s)+4}">{label}</text>')
    svg.append("</svg>")
    open(out, "w").write("\n".join(svg) + "\n")


if __name__ == "__main__":
    main()
