"""The numbers of docs/peers.md: the peers against ours, measured by springbench.

    OMP_NUM_THREADS=1 python crates/py/examples/peers_study.py OUT_DIR [WHAT...] [--no-newton]
    OMP_NUM_THREADS=1 python crates/py/examples/peers_study.py OUT_DIR newton-sweep [--dask N]

Writes to OUT_DIR: rest-sag.md (each method's sag and max distance to the exact
equilibrium after 30 s from rest at dt = 0.01 s, 20 iterations, on the default rope at
k = 1e3 and 1e6 and the default cloth at k = 1e3 and 1e6), sweep.csv (ours
and the peers on the study's grid: dt 0.1, 0.01, 0.001, k 1e3, 1e6, the study's counts),
convergence.csv and convergence.png/.svg (one step from rest, rope k = 1e6, dt = 0.01:
max distance to the converged backward-Euler step against iterations, for xpbd,
newton-xpbd, pypbd-xpbd, vbd, newton-vbd). Needs the [peers] extra and matplotlib.
WHAT is any of rest, sweep, convergence (default: all three) or newton-sweep:
newton-sweep.csv, ours and Newton's three solvers on the study's grid, one time step at a
time (dt 0.1, then 0.01, then 0.001; the table rewritten after each, in grid order, so a
run stopped early keeps what finished), on a Dask LocalCluster of N worker processes with
--dask N (springbench.sweep(client=...)), else locally; prints each part's wall time and
the CPU time of this process, its children and the Dask workers.
"""

import csv
import pathlib
import sys
import time

import numpy as np

import springbench as sb

OURS = ["xpbd", "pbd", "vbd", "symplectic-euler"]
STUDY = ["backward-euler", "pbd", "xpbd", "fast-mass-spring", "admm-pd", "symplectic-euler", "reference"]
PEERS = ["pypbd-xpbd", "pypbd-pbd", "newton-xpbd", "newton-vbd", "newton-semi-implicit"]


def sag(x):
    return -float(np.min(np.asarray(x)[:, 1]))


def rest_table(out, methods):
    """Sag after 30 s at dt = 0.01 s, 20 iterations (the study's middle count), from rest;
    the static bias (the fixed point's distance to exact) is in the sweep's rows."""
    lines = [
        "| scene | k (N/m) | exact sag (mm) | method | precision | sag after 30 s (mm) | outcome | shape error max (mm) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for spec in ("rope", "cloth"):
        for k in (1e3, 1e6):
            scene = sb.Scene.from_spec(spec, k)
            eq = np.asarray(sb.equilibrium(scene))
            exact = sag(eq)
            for m in methods:
                opts = {} if m in ("symplectic-euler", "newton-semi-implicit") else {"iterations": 20}
                r = sb.run(scene, m, dt=0.01, horizon=30, stop_at_rest=False, **opts)
                x = np.asarray(r.positions[-1])
                s = sag(x) if r.outcome != "diverged" else float("nan")
                err = float(np.max(np.linalg.norm(x - eq, axis=1))) if r.outcome != "diverged" else float("nan")
                prec = sb.peers.info(m)["precision"] if sb.peers.is_peer(m) else "float64"
                line = f"| {spec} | {k:g} | {exact * 1e3:.4f} | {m} | {prec} | {s * 1e3:.4f} | {r.outcome} | {err * 1e3:.4g} |"
                print(line, flush=True)
                lines.append(line)
    (out / "rest-sag.md").write_text("\n".join(lines) + "\n")


def study_sweep(out, methods):
    t0 = time.perf_counter()
    counts = {m: [1, 20, 50] for m in methods if sb.peers.is_peer(m) and m != "newton-semi-implicit"}
    rows = sb.sweep(methods=methods, iterations=counts)  # ours: the study's counts
    keys = list(rows[0].keys())
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    with open(out / "sweep.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow(r)
    print(f"sweep: {len(rows)} rows in {time.perf_counter() - t0:.1f} s", flush=True)


NEWTON = ["newton-xpbd", "newton-vbd", "newton-semi-implicit"]


def cpu_seconds():
    import resource

    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def worker_cpu_seconds():
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    k = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime + k.ru_utime + k.ru_stime


def newton_sweep(out, workers):
    methods = STUDY + NEWTON
    counts = {m: [1, 20, 50] for m in NEWTON if m != "newton-semi-implicit"}
    client = cluster = None
    if workers:
        import dask.distributed as distributed

        cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address=None)
        client = distributed.Client(cluster)
    ks = [1e3, 1e6]
    rows = []
    t_all = time.perf_counter()
    for dt in (0.1, 0.01, 0.001):
        t0, c0 = time.perf_counter(), cpu_seconds()
        rows += sb.sweep(methods=methods, iterations=counts, time_steps=[dt], stiffnesses=ks, client=client)
        # Grid order: stiffness, method (as listed), iterations, time step.
        dts = [0.1, 0.01, 0.001]
        rows.sort(key=lambda r: (ks.index(r["stiffness_n_per_m"]), methods.index(r["method"]),
                                 -1 if r["iterations"] is None or r["iterations"] != r["iterations"] else r["iterations"],
                                 dts.index(r["time_step_s"])))
        from springbench.__main__ import write_csv

        write_csv(rows, out / "newton-sweep.csv")
        extra = ""
        if client is not None:
            extra = f", workers' CPU so far {sum(client.run(worker_cpu_seconds).values()):.0f} s"
        print(f"newton-sweep dt {dt}: {len(rows)} rows so far, this part {time.perf_counter() - t0:.0f} s wall, "
              f"{cpu_seconds() - c0:.0f} s CPU here{extra}", flush=True)
    print(f"newton-sweep: {len(rows)} rows in {time.perf_counter() - t_all:.0f} s", flush=True)
    if client is not None:
        client.close()
        cluster.close()


def convergence_chart(out, methods):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rope = sb.Scene.rope(stiffness=1e6)
    rows = sb.convergence(rope, methods, dt=0.01, max_iterations=100)
    with open(out / "convergence.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for m in methods:
        pts = [(r["iterations"], r["error_m"]) for r in rows if r["method"] == m]
        style = "--" if sb.peers.is_peer(m) else "-"
        ax.loglog(*zip(*pts), style, marker="o", ms=3, label=m)
    ax.set_xlabel("iterations in the step")
    ax.set_ylabel("max distance to the converged backward-Euler step (m)")
    ax.set_title("One step from rest, rope of 10 nodes, k = 1e6 N/m, dt = 0.01 s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "convergence.png", dpi=110)
    fig.savefig(out / "convergence.svg", metadata={"Date": None})
    print("convergence done", flush=True)


def main():
    out = pathlib.Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    peers = [p for p in PEERS if "--no-newton" not in sys.argv or not p.startswith("newton")]
    what = [a for a in sys.argv[2:] if not a.startswith("--") and not a.isdigit()] or ["rest", "sweep", "convergence"]
    if "rest" in what:
        rest_table(out, OURS + peers)
    if "convergence" in what:
        conv = [m for m in ["xpbd", "newton-xpbd", "pypbd-xpbd", "vbd", "newton-vbd"] if m in OURS + peers]
        convergence_chart(out, conv)
    if "sweep" in what:
        study_sweep(out, STUDY + peers)
    if "newton-sweep" in what:
        n = sys.argv.index("--dask") if "--dask" in sys.argv else None
        newton_sweep(out, int(sys.argv[n + 1]) if n is not None else 0)


if __name__ == "__main__":
    main()
