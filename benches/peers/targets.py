"""The targets of docs/performance.md, met or missed, from benches/peers/results.csv and
the criterion estimates in target/criterion.

    python benches/peers/targets.py [results.csv]
"""

import csv
import json
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
src = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "results.csv"
rows = list(csv.DictReader(open(src)))


def val(r, k):
    try:
        return float(r[k])
    except (KeyError, ValueError, TypeError):
        return math.nan


def get(scene, impl, method):
    for r in rows:
        if r["scene"] == scene and r["impl"] == impl and r["method"] == method:
            return r
    return None


def verdict(ok):
    return "met" if ok else "**missed**"


print("| target | scene | method | measured | verdict |")
print("|---|---|---|---|---|")
for scene, need in (("rope-10", 100), ("rope-10000", 10)):
    for r in rows:
        if r["scene"] == scene and r["impl"] == "numpy":
            ratio = val(r, "ratio_to_springbench")
            print(f"| ≥ {need}× numpy per step | {scene} | {r['method']} | {ratio:.3g}× | {verdict(ratio >= need)} |")
for scene in dict.fromkeys(r["scene"] for r in rows):
    r = get(scene, "pypbd", "xpbd")
    if r:
        ratio = val(r, "ratio_to_springbench")  # same iteration count: per iteration = per step
        print(f"| XPBD ≥ 2× pyPBD per iteration | {scene} | xpbd | {ratio:.3g}× | {verdict(ratio >= 2)} |")
for scene in dict.fromkeys(r["scene"] for r in rows):
    for m in ("xpbd", "vbd"):
        r = get(scene, "newton-cpu", m)
        if r:
            ratio = val(r, "ratio_to_springbench")
            need = 1.5 if m == "xpbd" else 5  # issue 20 item 4: XPBD ≥ 1.5×, VBD ≥ 5× Newton's
            print(f"| ≥ {need}× Newton-CPU | {scene} | {m} | {ratio:.3g}× | {verdict(ratio >= need)} |")


def est(bench):
    p = ROOT / "target" / "criterion" / bench / "new" / "estimates.json"
    return json.loads(p.read_text())["mean"]["point_estimate"] * 1e-9 if p.exists() else math.nan


faer, thomas = est("large/global-solve_faer/1000000"), est("large/global-solve_thomas/1000000")
faer3, thomas3 = est("large/global-solve_faer/1000"), est("large/global-solve_thomas/1000")
print(f"| FMS global solve ≤ 2× Thomas | rope 1e6 | faer {faer * 1e3:.3g} ms, Thomas {thomas * 1e3:.3g} ms | "
      f"{faer / thomas:.3g}× | {verdict(faer / thomas <= 2)} |")
print(f"| (same at 1e3) | rope 1e3 | faer {faer3 * 1e6:.3g} µs, Thomas {thomas3 * 1e6:.3g} µs | {faer3 / thomas3:.3g}× | — |")
big, small = est("large/fast-mass-spring/1000000"), est("step/fast-mass-spring/1000")
pb, ps = big / (30 * 1e6), small / (30 * 1e3)
print(f"| FMS per node·iteration 1e6 ≤ 1.5× 1e3 | rope | {pb * 1e9:.3g} ns vs {ps * 1e9:.3g} ns | "
      f"{pb / ps:.3g}× | {verdict(pb / ps <= 1.5)} |")
for m in ("admm-pd",):
    big, small = est(f"large/{m}/1000000"), est(f"step/{m}/1000")
    pb, ps = big / (20 * 1e6), small / (20 * 1e3)
    print(f"| (ADMM, same) | rope | {pb * 1e9:.3g} ns vs {ps * 1e9:.3g} ns | {pb / ps:.3g}× | — |")
