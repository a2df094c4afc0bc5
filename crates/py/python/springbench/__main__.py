"""``python -m springbench sweep …``: a sweep from the command line, peers included.

    python -m springbench sweep --methods xpbd,newton-xpbd,pypbd-xpbd \\
        --iterations xpbd=1,20,50 --iterations newton-xpbd=1,20,50 \\
        --dt 0.1,0.01,0.001 --stiffness 1e3,1e6 --out out --option newton-xpbd.substeps=2

The flags are the CLI's (``springbench sweep``) common ones: --methods, --iterations
METHOD=N,N (repeatable), --dt, --stiffness, --scene (one builder spec, e.g. cloth, or
several comma separated), --horizon, --out; plus --option METHOD.NAME=VALUE (repeatable)
for a peer's own options (springbench.peers.info). Writes OUT/sweep.csv with the CLI's
columns and number format (peer rows add custom, peer, precision) and prints its path.
Errors exit with status 2 and the message.
"""

from __future__ import annotations

import argparse
import csv
import math
import pathlib
import sys
from typing import Any, Dict, List, Optional

from . import SpringbenchError, sweep


def _floats(text: str) -> List[float]:
    return [float(t) for t in text.split(",") if t.strip()]


def _value(text: str) -> Any:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def ryu(x: float) -> str:
    """A float as Rust's csv writer (ryu) prints it: shortest round-trip digits, decimal
    notation for 1e-5 <= |x| < 1e16, else d.ddde±X (no '+', no leading zeros)."""
    if x == 0.0:
        return "-0.0" if math.copysign(1.0, x) < 0 else "0.0"
    sign = "-" if x < 0 else ""
    digits_text = repr(abs(x))  # shortest round-trip digits, as ryu's
    if "e" in digits_text:
        m, e = digits_text.split("e")
        digits = m.replace(".", "").rstrip("0") or "0"
        point = int(e) + 1
    else:
        whole, _, frac = digits_text.partition(".")
        if whole != "0":
            digits = (whole + frac).rstrip("0")
            point = len(whole)
        else:
            stripped = frac.lstrip("0")
            digits = stripped.rstrip("0")
            point = -(len(frac) - len(stripped))
    digits = digits.lstrip("0") or "0"
    n = len(digits)
    if 0 <= point <= 16 and n <= point:
        return f"{sign}{digits}{'0' * (point - n)}.0"
    if 0 < point <= 16:
        return f"{sign}{digits[:point]}.{digits[point:]}"
    if -5 < point <= 0:
        return f"{sign}0.{'0' * -point}{digits}"
    e = point - 1
    body = digits[0] + ("." + digits[1:] if n > 1 else "")
    return f"{sign}{body}e{e}"


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "" if math.isnan(v) else ryu(v)
    return str(v)


def write_csv(rows: List[Dict[str, Any]], path: pathlib.Path) -> None:
    """Rows as the CLI's sweep.csv (header from the first row's keys)."""
    keys = list(rows[0]) if rows else []
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(keys)
        for r in rows:
            w.writerow([_cell(r.get(k)) for k in keys])


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m springbench", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("sweep", help="run a grid of methods (ours and the peers) and write sweep.csv")
    s.add_argument("--methods", help="methods, comma separated (registry names and peer names)")
    s.add_argument("--iterations", action="append", default=[], metavar="METHOD=N,N", help="iteration counts of one method (repeatable)")
    s.add_argument("--dt", help="time steps (s), comma separated [default: 0.1,0.01,0.001]")
    s.add_argument("--stiffness", help="stiffnesses (N/m), comma separated [default: 1e3,1e6]")
    s.add_argument("--scene", help="scene builder spec(s), comma separated (e.g. cloth) [default: the study's rope]")
    s.add_argument("--horizon", type=float, help="simulated time limit per run (s) [default: 60]")
    s.add_argument("--out", default="out", help="output folder for sweep.csv [default: out]")
    s.add_argument("--option", action="append", default=[], metavar="METHOD.NAME=VALUE", help="a peer's option (repeatable)")
    a = p.parse_args(argv)
    try:
        iterations: Dict[str, List[int]] = {}
        for item in a.iterations:
            name, sep, counts = item.partition("=")
            if not sep:
                raise SpringbenchError(f"--iterations {item!r}: expected METHOD=N,N")
            iterations[name] = [int(c) for c in counts.split(",")]
        peer_options: Dict[str, Dict[str, Any]] = {}
        for item in a.option:
            key, sep, value = item.partition("=")
            method, dot, name = key.rpartition(".")
            if not sep or not dot:
                raise SpringbenchError(f"--option {item!r}: expected METHOD.NAME=VALUE")
            peer_options.setdefault(method, {})[name] = _value(value)
        rows = sweep(
            methods=a.methods.split(",") if a.methods else None,
            iterations=iterations or None,
            time_steps=_floats(a.dt) if a.dt else None,
            stiffnesses=_floats(a.stiffness) if a.stiffness else None,
            scenes=a.scene.split(",") if a.scene else None,
            horizon=a.horizon,
            peer_options=peer_options or None,
        )
    except (SpringbenchError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "sweep.csv")
    print(out / "sweep.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
