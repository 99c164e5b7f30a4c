"""The per-physics-step work of the world, compiled with Numba.

Each function is the compiled twin of a pure-Python reference that stays the test oracle:

* :func:`locate_point`: :meth:`edgecut.sim.fruit.Fruit.locate` for one point;
* :func:`tissue_step`: :meth:`edgecut.sim.tissue.TissueModel.step`, every term and the
  lateral element's state, on the packed arrays of :mod:`edgecut.sim.compiled`;
* :func:`control_period`: one control period of :meth:`edgecut.sim.env.CuttingEnv.step`:
  for each physics step ``mj_step1``, the PR2 joint PID with its anti-windup clamp, the
  tissue force and its moment about the knife's centre of mass into ``xfrc_applied``,
  ``mj_step2``, then the ground-truth extrema and the outcome checks.

:func:`control_period` calls MuJoCo's C functions itself (:mod:`edgecut.sim.mjlib`) on the
world's own ``mjModel*`` / ``mjData*``, so a control period is one call from Python and
the GIL is released for its duration (``nogil``): threaded workers step their worlds in
parallel. The C functions' addresses are arguments, not globals, so that Numba caches
the machine code on disk (``cache=True``) and a new worker process loads it instead of
compiling.

The arithmetic follows the references operation for operation; the wave sums of the
boundary run in a plain loop where the reference calls BLAS, so the two agree to rounding
(``tests/test_kernels.py`` checks 1e-9 N), not to the bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from edgecut.robot.compiled import forward
from edgecut.robot.mjlib import ccall

__all__ = [
    "AIR",
    "PEEL",
    "PULP",
    "FRUIT_FIELDS",
    "TISSUE_FIELDS",
    "SAMPLE_FIELDS",
    "PERIOD_FIELDS",
    "locate_point",
    "tissue_step",
    "control_period",
    "pid_step",
]

AIR, PULP, PEEL = 0, 1, 2

FRUIT_FIELDS = (
    "center_x",
    "center_y",
    "center_z",
    "radius",
    "inner_radius",
    "rb_lo",
    "rb_hi",
    "half_angle",
    "irregular",
    "min_edge_length",
    "clamp_width",
)
"""The packed fruit geometry, in order (:func:`edgecut.sim.compiled.pack_fruit`)."""

TISSUE_FIELDS = (
    "reference_speed",
    "blade_length",
    "side_probe",
    "gradient",
    "gradient_length",
    "deflection",
    "pulp_toughness",
    "peel_yield_per_depth",
    "peel_friction_clamping_per_depth",
)
"""The packed tissue-law constants, in order."""

SAMPLE_FIELDS = (
    "force_x",
    "force_y",
    "force_z",
    "medium",
    "peel_depth",
    "pulp_margin",
    "peel_fraction",
    "lateral_offset",
)
"""What :func:`tissue_step` writes into its ``sample`` array, in order."""

PERIOD_FIELDS = (
    "max_depth",
    "max_force",
    "margin_sum",
    "margin_n",
    "outcome",
    "outcome_time",
    "outcome_value",
    "finite",
    "clipped",
    "edge_depth",
)
"""What :func:`control_period` keeps in its ``period`` array: the extrema of the period,
the pulp-margin sums of the trial, the first failure (0 none, 1 stuck, 2 torn), whether
the joint state is finite after the period (1) or diverged (0), whether the target was
clipped to the joint limits (1), and the signed depth of the edge sample nearest the peel."""


@njit(cache=True, nogil=True)
def _logaddexp0(x: float) -> float:
    """``np.logaddexp(0.0, x)``, as numpy computes it.

    Beyond ``x = 40`` the correction ``log1p(exp(-x)) < 5e-18`` is under half an ulp of
    ``x``, so numpy's sum rounds to ``x`` itself: returned without computing it.
    """
    if x > 40.0:
        return x
    if x == 0.0:
        return x + math.log(2.0)
    if x < 0.0:
        return math.log1p(math.exp(x))
    return x + math.log1p(math.exp(-x))


@njit(cache=True, nogil=True)
def locate_point(
    px: float,
    py: float,
    pz: float,
    fruit: np.ndarray,
    waves: np.ndarray,
    phases: np.ndarray,
    amps: np.ndarray,
) -> tuple[int, float]:
    """Medium code and signed depth (m, + into the peel) of one root-frame point."""
    rx, ry, rz = px - fruit[0], py - fruit[1], pz - fruit[2]
    r = math.sqrt(rx * rx + ry * ry + rz * rz)
    if fruit[8] != 0.0:
        rs = max(r, 1e-9)
        wave = 0.0
        for k in range(phases.shape[0]):
            phase = (rx * waves[0, k] + ry * waves[1, k] + rz * waves[2, k]) / rs + phases[k]
            wave += math.cos(phase) * amps[k]
        rb = fruit[4] + wave
        s, hi, lo = fruit[10], fruit[6], fruit[5]
        rb = hi - s * _logaddexp0((hi - rb) / s)
        rb = lo + s * _logaddexp0((rb - lo) / s)
    else:
        rb = fruit[4]
    depth = r - rb
    medium = PEEL if depth >= 0.0 else PULP
    if rz > 0.0 or r >= fruit[3]:
        medium = AIR
    return medium, depth


@njit(cache=True, nogil=True)
def tissue_step(
    point: np.ndarray,
    velocity: np.ndarray,
    e: np.ndarray,
    n: np.ndarray,
    c: np.ndarray,
    dt: float,
    fruit: np.ndarray,
    waves: np.ndarray,
    phases: np.ndarray,
    amps: np.ndarray,
    params: np.ndarray,
    table: np.ndarray,
    spread: np.ndarray,
    state: np.ndarray,
    sample: np.ndarray,
    depth: np.ndarray,
    media: np.ndarray,
    depths: np.ndarray,
) -> None:
    """One step of the tissue law (:class:`~edgecut.sim.tissue.TissueModel`), in place.

    ``state`` holds the lateral element's force and offset and is advanced; ``sample``
    receives :data:`SAMPLE_FIELDS`; ``depth`` the ``K`` edge samples' signed depths;
    ``media`` and ``depths`` (``2 K``: the edge, then the probes beside the flat on the
    side the blade is displaced toward) are scratch.
    """
    K = spread.shape[0]
    px, py, pz = point[0], point[1], point[2]
    relx, rely = px - fruit[0], py - fruit[1]
    length = min(max(2.0 * math.hypot(relx, rely) * math.sin(fruit[7]), fruit[9]), params[1])
    for j in range(K):
        s = spread[j] * length
        m, d = locate_point(px + s * e[0], py + s * e[1], pz + s * e[2], fruit, waves, phases, amps)
        media[j], depths[j] = m, d
    w = length / K
    mid = K // 2
    mid_medium = media[mid]
    n_peel = 0
    peel_depth = 0.0
    embedded = 0.0
    g_sum = 0.0
    muq_sum = 0.0
    b_sum = 0.0
    any_pulp = False
    for j in range(K):
        m = media[j]
        dj = depths[j]
        depth[j] = dj
        g_sum += table[m, 0]
        muq_sum += table[m, 1]
        b_sum += table[m, 2]
        if m == PEEL:
            peel_depth = dj if n_peel == 0 else max(peel_depth, dj)
            n_peel += 1
            embedded += dj
        elif m == PULP:
            any_pulp = True
    pulp_margin = -depths[mid] if mid_medium == PULP else 0.0
    if n_peel == 0 and not any_pulp:
        state[0] = 0.0
        state[1] = 0.0
        sample[0] = sample[1] = sample[2] = 0.0
        sample[3] = mid_medium
        sample[4] = sample[5] = sample[6] = sample[7] = 0.0
        return
    G, muq, b = w * g_sum, w * muq_sum, w * b_sum
    v0 = params[0]
    if params[3] > 0.0 and any_pulp:
        near = 0.0
        for j in range(K):
            if media[j] == PULP:
                near += math.exp(depths[j] / params[4])
        G += w * params[6] * params[3] * near
    if n_peel and params[8] > 0.0:
        muq += w * params[8] * embedded
    vx, vy, vz = velocity[0], velocity[1], velocity[2]
    nx, ny, nz = n[0], n[1], n[2]
    cx, cy, cz = c[0], c[1], c[2]
    v_c = vx * cx + vy * cy + vz * cz
    v_e = vx * e[0] + vy * e[1] + vz * e[2]
    v_n = vx * nx + vy * ny + vz * nz
    f_cut = 0.0
    if v_c > 0.0:
        xi = abs(v_e) / max(v_c, 1e-9)
        f_cut = G * math.tanh(v_c / v0) / (1.0 + xi * xi)
    # The probes beside the flat the blade is displaced toward (the reference locates both
    # sides and reads one): media[K:2K], depths[K:2K].
    push = state[1] + v_n * dt
    h = params[2] if push >= 0.0 else -params[2]
    hx, hy, hz = h * nx, h * ny, h * nz
    for j in range(K):
        s = spread[j] * length
        m, d = locate_point(
            (px + hx) + s * e[0],
            (py + hy) + s * e[1],
            (pz + hz) + s * e[2],
            fruit,
            waves,
            phases,
            amps,
        )
        media[K + j], depths[K + j] = m, d
    lo = K
    k = 0.0
    fy = 0.0
    mu_side = 0.0
    side_peel = False
    for j in range(K):
        m = media[lo + j]
        k += table[m, 3]
        fy += table[m, 4]
        mu_side += table[m, 5]
        side_peel = side_peel or m == PEEL
    k, fy, mu_side = w * k, w * fy, w * mu_side
    mu_side /= length
    if side_peel:
        any_back = False
        for j in range(K):
            if media[lo + j] == PEEL and depths[lo + j] <= depths[j]:
                any_back = True
        if any_back:
            y_sum = 0.0
            for j in range(K):
                m = media[lo + j]
                back = m == PEEL and depths[lo + j] <= depths[j]
                y_sum += table[PULP if back else m, 4]
            fy = w * y_sum
    fy += w * params[7] * embedded
    kd = state[0] + k * v_n * dt
    if abs(kd) > fy:
        kd = math.copysign(fy, kd)
    if k == 0.0:
        kd = 0.0
    state[0] = kd
    state[1] = kd / k if k > 0.0 else 0.0
    f_def = 0.0
    if n_peel and v_c > 0.0 and params[5] > 0.0:
        rx, ry, rz = px - fruit[0], py - fruit[1], pz - fruit[2]
        r = math.sqrt(rx * rx + ry * ry + rz * rz)
        inward = -(rx * nx + ry * ny + rz * nz) / max(r, 1e-9)
        f_def = params[5] * table[PEEL, 0] * w * n_peel * math.tanh(v_c / v0) * inward
    tx, ty, tz = vx - v_n * nx, vy - v_n * ny, vz - v_n * nz
    fr = (muq + mu_side * abs(kd)) / math.sqrt(tx * tx + ty * ty + tz * tz + v0 * v0)
    sample[0] = -f_cut * cx - fr * tx - b * vx + (f_def - kd) * nx
    sample[1] = -f_cut * cy - fr * ty - b * vy + (f_def - kd) * ny
    sample[2] = -f_cut * cz - fr * tz - b * vz + (f_def - kd) * nz
    sample[3] = PEEL if n_peel else mid_medium
    sample[4] = max(peel_depth, 0.0)
    sample[5] = max(pulp_margin, 0.0)
    sample[6] = n_peel / K
    sample[7] = state[1]


@njit(cache=True, nogil=True)
def pid_step(
    target: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    dt: float,
    gains: np.ndarray,
    limit: np.ndarray,
    integral: np.ndarray,
    command: np.ndarray,
) -> None:
    """The PR2 joint PID (``control_toolbox::Pid``, anti-windup clamp on the i-term).

    ``gains`` is (4, n): p, i, d, i-clamp. ``integral`` is advanced and ``command``
    receives the effort, clipped to ``±limit``; both in place.
    """
    nj = target.shape[0]
    clamp = False
    for j in range(nj):
        integral[j] += (target[j] - qpos[j]) * dt
        if abs(gains[1, j] * integral[j]) > gains[3, j]:
            clamp = True
    for j in range(nj):
        err = target[j] - qpos[j]
        i_term = gains[1, j] * integral[j]
        if clamp:
            i_term = min(max(i_term, -gains[3, j]), gains[3, j])
            integral[j] = i_term / gains[1, j]
        u = gains[0, j] * err + i_term - gains[2, j] * qvel[j]
        command[j] = min(max(u, -limit[j]), limit[j])


@njit(cache=True, nogil=True)
def control_period(
    t0: float,
    request: np.ndarray,
    noise: np.ndarray,
    step1: int,
    step2: int,
    object_velocity: int,
    model: int,
    data: int,
    n_sub: int,
    dt: float,
    lower: np.ndarray,
    upper: np.ndarray,
    target: np.ndarray,
    offset: np.ndarray,
    quantum: float,
    effort: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    ctrl: np.ndarray,
    gains: np.ndarray,
    limit: np.ndarray,
    integral: np.ndarray,
    command: np.ndarray,
    qpos_all: np.ndarray,
    qvel_all: np.ndarray,
    site_xpos: np.ndarray,
    site_xmat: np.ndarray,
    xipos: np.ndarray,
    xfrc: np.ndarray,
    site_type: int,
    edge_site: int,
    knife_body: int,
    fruit: np.ndarray,
    waves: np.ndarray,
    phases: np.ndarray,
    amps: np.ndarray,
    params: np.ndarray,
    table: np.ndarray,
    spread: np.ndarray,
    state: np.ndarray,
    sample: np.ndarray,
    depth: np.ndarray,
    scratch: np.ndarray,
    point: np.ndarray,
    hold_depth: float,
    tear_margin: float,
    period: np.ndarray,
    arm_functions: np.ndarray,
    arm_model: int,
    arm_data: int,
    arm_qpos: np.ndarray,
    arm_qadr: np.ndarray,
    arm_site_xpos: np.ndarray,
    arm_site_xmat: np.ndarray,
    arm_root: np.ndarray,
    arm_root_quat_inv: np.ndarray,
    tool_pose: np.ndarray,
) -> None:
    """One control period: ``n_sub`` physics steps of :meth:`CuttingEnv.step`, in place.

    ``t0``, ``request`` and ``noise`` change every period; the rest is fixed for a trial
    (:class:`edgecut.sim.physics.CompiledPeriod` builds it once per reset).

    ``step1``, ``step2``, ``object_velocity``: the addresses of MuJoCo's ``mj_step1``,
    ``mj_step2`` and ``mj_objectVelocity`` (:mod:`edgecut.robot.mjlib`); ``model``,
    ``data``: the world's ``mjModel*`` and ``mjData*``. ``request`` is the joint target
    asked for; ``target`` receives it clipped to [``lower``, ``upper``], what the PID
    tracks. After the period, ``effort`` receives the effort sensor's reading of the last
    command: ``command + offset + noise``, rounded to multiples of ``quantum`` if > 0.

    ``period`` (:data:`PERIOD_FIELDS`) keeps the pulp-margin sums across periods and the
    first failure once found (its ``outcome`` non-zero stops further checks); its extrema
    are reset here. ``point`` receives the edge's position at the last step's start.
    ``tool_pose`` (11) receives the tool's position and quaternion (root frame) at the
    period's end, by the arm model's FK (:func:`edgecut.robot.compiled.forward` on the
    ``arm_*`` arrays of its private data).
    """
    vel6 = scratch[:6]
    axes = scratch[6:15]
    n_samples = spread.shape[0]
    media = np.empty(3 * n_samples, dtype=np.int64)
    depths = scratch[15 : 15 + 3 * n_samples]
    e = axes[0:3]
    nrm = axes[3:6]
    cdir = axes[6:9]
    period[0] = 0.0
    period[1] = 0.0
    nj = target.shape[0]
    clipped = 0.0
    for j in range(nj):
        v = min(max(request[j], lower[j]), upper[j])
        if v != request[j]:
            clipped = 1.0
        target[j] = v
    period[8] = clipped
    m, d = np.uint64(model), np.uint64(data)
    site, edge = np.int32(site_type), np.int32(edge_site)
    for k in range(n_sub):
        ccall(step1, (m, d))
        pid_step(target, qpos, qvel, dt, gains, limit, integral, command)
        for j in range(nj):
            ctrl[j] = command[j]
        point[0] = site_xpos[edge_site, 0]
        point[1] = site_xpos[edge_site, 1]
        point[2] = site_xpos[edge_site, 2]
        ccall(object_velocity, (m, d, site, edge, np.uint64(vel6.ctypes.data), np.int32(0)))
        for i in range(3):
            e[i] = site_xmat[edge_site, 3 * i]
            nrm[i] = site_xmat[edge_site, 3 * i + 1]
            cdir[i] = -site_xmat[edge_site, 3 * i + 2]
        tissue_step(
            point,
            vel6[3:],
            e,
            nrm,
            cdir,
            dt,
            fruit,
            waves,
            phases,
            amps,
            params,
            table,
            spread,
            state,
            sample,
            depth,
            media,
            depths,
        )
        fx, fy, fz = sample[0], sample[1], sample[2]
        rx = point[0] - xipos[knife_body, 0]
        ry = point[1] - xipos[knife_body, 1]
        rz = point[2] - xipos[knife_body, 2]
        xfrc[knife_body, 0] = fx
        xfrc[knife_body, 1] = fy
        xfrc[knife_body, 2] = fz
        xfrc[knife_body, 3] = ry * fz - rz * fy
        xfrc[knife_body, 4] = rz * fx - rx * fz
        xfrc[knife_body, 5] = rx * fy - ry * fx
        ccall(step2, (m, d))
        if sample[4] > period[0]:
            period[0] = sample[4]
        fmag = math.sqrt(fx * fx + fy * fy + fz * fz)
        if fmag > period[1]:
            period[1] = fmag
        if sample[3] != AIR:
            period[2] += sample[5]
            period[3] += 1.0
        if period[4] == 0.0:
            if sample[4] > hold_depth:
                period[4], period[5], period[6] = 1.0, t0 + (k + 1) * dt, sample[4]
            elif sample[5] > tear_margin:
                period[4], period[5], period[6] = 2.0, t0 + (k + 1) * dt, sample[5]
    finite = 1.0
    for i in range(qpos_all.shape[0]):
        if not math.isfinite(qpos_all[i]):
            finite = 0.0
    for i in range(qvel_all.shape[0]):
        if not math.isfinite(qvel_all[i]):
            finite = 0.0
    period[7] = finite
    deepest = depth[0]
    for j in range(1, n_samples):
        deepest = max(deepest, depth[j])
    period[9] = deepest
    forward(
        arm_functions,
        arm_model,
        arm_data,
        qpos,
        arm_qpos,
        arm_qadr,
        arm_site_xpos,
        arm_site_xmat,
        arm_root,
        arm_root_quat_inv,
        tool_pose[0:3],
        tool_pose[3:7],
        tool_pose[7:11],
    )
    for j in range(nj):
        value = command[j] + offset[j] + noise[j]
        if quantum > 0.0:
            value = np.rint(value / quantum) * quantum
        effort[j] = value
