#!/usr/bin/env python3
"""Plots replan rate and success against the number of rollouts N from bench JSON lines.

Usage: python3 scripts/plot_replan.py OUT.svg FILE.jsonl...   (no third-party packages)
"""
import json, sys
from collections import defaultdict

out, files = sys.argv[1], sys.argv[2:]
eps = defaultdict(list)
for f in files:
    for line in open(f):
        d = json.loads(line)
        if d.get("summary"):
            continue
        eps[(d["planner"], d["rollouts"])].append(d)
rows = sorted((n, len(v), sum(e["success"] for e in v) / len(v) * 100, sum(e["replan_hz"] for e in v) / len(v))
              for (p, n), v in eps.items() if p == "mppi")
W, H, L, R, T, B = 640, 400, 60, 60, 30, 50
nmax = max(r[0] for r in rows) * 1.1
hzmax = max(r[3] for r in rows) * 1.15
x = lambda n: L + (W - L - R) * n / nmax
yhz = lambda v: H - B - (H - T - B) * v / hzmax
ys = lambda v: H - B - (H - T - B) * v / 100
svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
       f'<rect width="{W}" height="{H}" fill="white"/>',
       f'<line x1="{L}" y1="{H-B}" x2="{W-R}" y2="{H-B}" stroke="black"/>',
       f'<line x1="{L}" y1="{T}" x2="{L}" y2="{H-B}" stroke="#1f77b4"/>',
       f'<line x1="{W-R}" y1="{T}" x2="{W-R}" y2="{H-B}" stroke="#d62728"/>',
       f'<text x="{W/2}" y="{H-12}" text-anchor="middle">rollouts N (MPPI, η ∈ [5, 10], modeled timing)</text>',
       f'<text x="15" y="{H/2}" transform="rotate(-90 15 {H/2})" text-anchor="middle" fill="#1f77b4">replan rate (Hz)</text>',
       f'<text x="{W-15}" y="{H/2}" transform="rotate(90 {W-15} {H/2})" text-anchor="middle" fill="#d62728">success S (%)</text>']
for n, k, s, hz in rows:
    svg.append(f'<text x="{x(n)}" y="{H-B+16}" text-anchor="middle">{n}</text>')
for i in range(0, 101, 25):
    svg.append(f'<text x="{W-R+5}" y="{ys(i)+4}" fill="#d62728">{i}</text>')
step = max(1, round(hzmax / 5))
for v in range(0, int(hzmax) + 1, step):
    svg.append(f'<text x="{L-8}" y="{yhz(v)+4}" text-anchor="end" fill="#1f77b4">{v}</text>')
pts = " ".join(f"{x(n)},{yhz(hz)}" for n, _, _, hz in rows)
svg.append(f'<polyline points="{pts}" fill="none" stroke="#1f77b4" stroke-width="2"/>')
pts = " ".join(f"{x(n)},{ys(s)}" for n, _, s, _ in rows)
svg.append(f'<polyline points="{pts}" fill="none" stroke="#d62728" stroke-width="2" stroke-dasharray="6 4"/>')
for n, k, s, hz in rows:
    svg.append(f'<circle cx="{x(n)}" cy="{yhz(hz)}" r="4" fill="#1f77b4"/>')
    svg.append(f'<circle cx="{x(n)}" cy="{ys(s)}" r="4" fill="#d62728"/>')
    svg.append(f'<text x="{x(n)+6}" y="{ys(s)-6}" fill="#d62728">{s:.0f}% (n={k})</text>')
svg.append("</svg>")
open(out, "w").write("\n".join(svg))
for r in rows:
    print("N=%d episodes=%d S=%.0f%% replan=%.1f Hz" % r)
