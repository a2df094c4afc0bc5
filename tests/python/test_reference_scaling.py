"""Issue 19, item 1, must show: the reference's DOP853 scheme on a cloth against an
integration written here from the documented geometry (docs/reference.md), not calling
core: scipy's DOP853 at rtol 1e-12, atol 1e-14.

The cloth (springbench_core::builders::Cloth): nx x ny nodes, node (i, j) at
(i/(nx-1), 0, j/(ny-1)) m, index j*nx + i, total mass 1 kg shared equally, structural
springs between grid neighbours and shear springs on both diagonals of every cell, all
of stiffness k and rest length their initial length, the four corners pinned, gravity
9.81 m/s^2 along -y, starting at rest. CI runs an 8 x 8 cloth over 1 s. The 30 x 30 cloth
at k = 1e4 over the first second (issue 19, item 1) is opt-in, as it takes minutes of CPU:

    SPRINGBENCH_REFERENCE_30=1 python -m pytest -s tests/python/test_reference_scaling.py -k thirty

(SPRINGBENCH_REFERENCE_SECONDS=2 extends it past the first second, to see where the chaotic
growth of differences takes over; its numbers are in docs/reference.md).
"""

import os
import time

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import springbench as sb

G = 9.81


def cloth(nx, ny, k):
    """Initial positions (N, 3), masses, spring index pairs, rest lengths, free mask."""
    n = nx * ny
    idx = lambda i, j: j * nx + i  # noqa: E731
    x0 = np.array([[i / (nx - 1), 0.0, j / (ny - 1)] for j in range(ny) for i in range(nx)])
    pairs = []
    for j in range(ny):
        for i in range(nx):
            if i + 1 < nx:
                pairs.append((idx(i, j), idx(i + 1, j)))
            if j + 1 < ny:
                pairs.append((idx(i, j), idx(i, j + 1)))
            if i + 1 < nx and j + 1 < ny:
                pairs.append((idx(i, j), idx(i + 1, j + 1)))
                pairs.append((idx(i + 1, j), idx(i, j + 1)))
    pairs = np.array(pairs)
    rest = np.linalg.norm(x0[pairs[:, 0]] - x0[pairs[:, 1]], axis=1)
    free = np.ones(n, bool)
    free[[idx(0, 0), idx(nx - 1, 0), idx(0, ny - 1), idx(nx - 1, ny - 1)]] = False
    return x0, 1.0 / n, pairs, rest, free


def solve(nx, ny, k, times, rtol=1e-12, atol=1e-14):
    """Positions (len(times), N, 3) of the cloth by scipy's DOP853 (dense output at `times`)."""
    x0, m, pairs, rest, free = cloth(nx, ny, k)
    n = len(x0)
    i, j = pairs[:, 0], pairs[:, 1]

    def rhs(_t, y):
        x, v = y[: 3 * n].reshape(n, 3), y[3 * n :].reshape(n, 3)
        d = x[i] - x[j]
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        grad = d * (k * (length - rest) / length)[:, None]  # dE/dx_i of each spring
        # Each spring pushes its ends apart by -grad on i and +grad on j (bincount sums the
        # contributions per node, as np.add.at would, in one pass per axis).
        f = np.stack([np.bincount(j, grad[:, c], n) - np.bincount(i, grad[:, c], n) for c in range(3)], axis=1)
        a = f / m
        a[:, 1] -= G
        a[~free] = 0.0
        v = v.copy()
        v[~free] = 0.0
        return np.concatenate([v.ravel(), a.ravel()])

    y0 = np.concatenate([x0.ravel(), np.zeros(3 * n)])
    sol = solve_ivp(rhs, (0.0, times[-1]), y0, method="DOP853", rtol=rtol, atol=atol, t_eval=times)
    assert sol.success, sol.message
    return sol.y[: 3 * n].T.reshape(len(times), n, 3)


def springbench_positions(nx, ny, k, dt, steps, **options):
    """Positions after each of `steps` steps of springbench's reference (with `options`)."""
    sim = sb.Simulation(sb.Scene.cloth(nx=nx, ny=ny, stiffness=k), "reference", dt=dt, **options)
    out = []
    for _ in range(steps):
        sim.step(1)
        out.append(np.array(sim.positions))
    return np.array(out)


@pytest.mark.parametrize("scheme", ["dop853", "auto"])
def test_reference_matches_an_independent_dop853_cloth_over_the_first_second(scheme):
    nx = ny = 8
    k, dt, steps = 1e4, 1.0 / 60.0, 60
    times = dt * np.arange(1, steps + 1)
    expected = solve(nx, ny, k, times)
    ours = springbench_positions(nx, ny, k, dt, steps, scheme=scheme)
    gap = np.abs(ours - expected).max(axis=(1, 2))
    motion = np.abs(expected - expected[0]).max()
    print(f"{scheme}: 8x8 cloth, k 1e4: max |reference - scipy DOP853| over 1 s = {gap.max():.3e} m "
          f"(at 0.25/0.5/1 s: {gap[14]:.1e}, {gap[29]:.1e}, {gap[59]:.1e} m; the cloth moves {motion:.3f} m)")
    assert gap.max() <= 1e-6
    assert motion > 1e-2, "the cloth must move for the comparison to mean anything"


def test_the_reference_error_falls_with_its_tolerance():
    # rtol 1e-6 vs 1e-10 against the tight independent solution: the error is the
    # tolerance's, not a floor of the method.
    nx = ny = 6
    k, dt, steps = 1e4, 0.02, 25
    times = dt * np.arange(1, steps + 1)
    expected = solve(nx, ny, k, times)
    loose = np.abs(springbench_positions(nx, ny, k, dt, steps, scheme="dop853", rtol=1e-6, atol=1e-8)
                   - expected).max()
    tight = np.abs(springbench_positions(nx, ny, k, dt, steps, scheme="dop853", rtol=1e-10, atol=1e-12)
                   - expected).max()
    print(f"6x6 cloth over 0.5 s: error {loose:.2e} m at rtol 1e-6, {tight:.2e} m at rtol 1e-10")
    assert tight < loose / 100


@pytest.mark.skipif(not os.environ.get("SPRINGBENCH_REFERENCE_30"), reason="opt-in (minutes of CPU): SPRINGBENCH_REFERENCE_30=1")
def test_thirty_by_thirty_cloth_reference_matches_an_independent_dop853_over_the_first_second():
    # Issue 19, item 1: the 30 x 30 cloth at k = 1e4, dt 1/60, the default reference
    # (scheme=auto, which picks DOP853 here) against scipy at rtol = atol = 1e-12 — and
    # scipy against itself at rtol = atol = 1e-11, which bounds the independent solution's
    # own error (by the looser one's) within the 1e-6 m asked for. (atol 1e-14, as on the 8 x 8, makes scipy
    # take ~4000 steps per 1/60 s from rest, where the velocities are ~0: hours here.)
    nx = ny = 30
    k, dt = 1e4, 1.0 / 60.0
    seconds = float(os.environ.get("SPRINGBENCH_REFERENCE_SECONDS", "1"))
    steps = int(round(seconds / dt))
    times = dt * np.arange(1, steps + 1)
    t0 = time.process_time()
    expected = solve(nx, ny, k, times, rtol=1e-12, atol=1e-12)
    scipy_cpu = time.process_time() - t0
    looser = solve(nx, ny, k, times, rtol=1e-11, atol=1e-11)
    t0 = time.process_time()
    ours = springbench_positions(nx, ny, k, dt, steps)
    ours_cpu = time.process_time() - t0
    gap = np.abs(ours - expected).max(axis=(1, 2))
    own = np.abs(looser - expected).max(axis=(1, 2))
    motion = np.abs(expected - expected[0]).max()
    first = min(steps, 60)
    marks = [s for s in (15, 30, 45, 60, 90, 120, 150, 180) if s <= steps]
    print(f"30x30 cloth, k 1e4, dt 1/60: max |reference - scipy DOP853 (tol 1e-12)| over [0, {min(seconds, 1.0):g}] s "
          f"= {gap[:first].max():.3e} m; scipy tol 1e-11 vs 1e-12 {own[:first].max():.1e} m; the cloth moves "
          f"{motion:.3f} m; CPU: scipy (tol 1e-12) {scipy_cpu:.1f} s, springbench reference {ours_cpu:.1f} s")
    print("  t (s) / gap (m) / scipy self-gap (m): "
          + ", ".join(f"{times[s - 1]:.2f}: {gap[s - 1]:.1e} / {own[s - 1]:.1e}" for s in marks))
    # Both independent solutions agree within the bound (measured: 1.6e-7 m at 1 s, grown from
    # 1e-13 m at 0.5 s by the cloth's chaos): the tighter one is at least that good.
    assert own[:first].max() <= 1e-6, "the independent solution must itself be within the bound"
    assert gap[:first].max() <= 1e-6
    assert motion > 1e-2
