"""In-process simulator: the time-domain plant driven in one loop with tendon models, no ROS.

Loop per sample k (the same order as the lockstep graph's plant node): the plant's
outputs of sample k go to each cable's tendon model, whose answers (ram displacements) are
held over [t_k, t_k+1) by `Plant.step`. Statistics are taken over the window
[warmup_s, end]: sigma_z_m is the RMS over both sides of the midspan displacement standard
deviations (sigma_Z1 = sigma_Z2 in the thesis, eq 138), mean_power_w the window mean of
-sum_c T_c dS_c/dt (eq 132's quantity, computed exactly for the held rams, see timedomain).

Sensor noise (`sensor_noise`, bridge_plant.sensors; off by default): the tendon models and the
records get the plant's MEASURED outputs (what the sensors report); sigma_Z, the power, slack
and divergence come from the TRUE outputs (the physics). With the noise off both are the same.

Tendon models follow the `TendonModel` protocol. `make_tendons` builds them: the controller
package's per-cable class (bridge_controller.tendon.TendonController through its
SimulatorTendon adapter, kind "controller", the default), or the stand-ins `PassiveTendon`
(ram fixed at 0, sensor none) and `IdealServoTendon` (the linear servo law of
bridge_controller.servo, eqs 12-15, integrated exactly per sample, kind "ideal").

Engines:

- "step" calls the tendons and Plant.step every sample: the bit-exact reference, equal number
  for number to a lockstep plant node and its tendon nodes. Every caller that needs that
  equality asks for it explicitly.
- "block", passive rams: whole blocks with Plant.run_passive (equal to rounding).
- "block", the controller package's tendons (`SimulatorTendon`): while every tendon is linear
  (ACTIVE, servo running, no limit acting: bridge_controller.linear), the plant and the four
  laws are one discrete LTI system with the buffeting loads and the dither as known inputs
  (bridge_plant.controlled_block), propagated per run of one quantized wind in its eigenbasis.
  Each block is checked for the first sample where a limit would have acted (stroke, slack
  range, ram rate on the servo state, the held value or the dithered command, dS/dt's
  velocity limit) or the response diverges; only the samples before it are taken, the
  tendons continue from there (TendonController.continue_block: servo state, counters,
  stamps, statistics, last command), the step engine takes that sample and
  EXACT_SAMPLES_AFTER_LIMIT more (twice as many after each further block that stops early,
  up to EXACT_SAMPLES_MAX), and a block is tried again (BLOCK_MIN_SAMPLES, doubling
  up to BLOCK_MAX_SAMPLES while blocks run through). A tendon not linear now (its first
  samples, a mode change, a filtered derivative in its signal path) makes the step engine
  take the sample. Equal to "step" to rounding (measured 2026-12-23: outputs within 5e-12
  relative, sigma_Z and power within 1e-12; tendon counters, limit counts and transitions
  equal; test/test_controlled_block.py); where limits keep an unstable deck bounded (above flutter
  with a weak law) rounding differences grow with the instability, and only "step" is
  reproducible. It falls back to "step" for the whole run with tendon
  models other than the controller's (kind "ideal", custom models), with sensor noise on,
  or with an on_sample hook (`controlled_block_refusal`); SimResult.engine says which ran,
  SimResult.block_samples how many samples the blocks took.
- "auto" = "block" (with its fallbacks).

Plain module: no ROS import.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol, TextIO, runtime_checkable

import numpy as np

from bridge_controller.linear import BlockSamples
from bridge_controller.params import config_from_params, dither_parameters
from bridge_controller.schema import TENDON
from bridge_controller.tendon import SimulatorTendon, TendonController
from bridge_graph.contract import CABLES, NS_PER_S, watts_to_hp
from bridge_plant.bridge import Bridge
from bridge_plant.controlled_block import ControlledBlock
from bridge_plant.derived import derive, mode_frequencies_hz, node_parameters
from bridge_plant.modal import N_OUTPUTS, ROW_ACC, ROW_DISP, ROW_DT, ROW_VEL, ROW_Z
from bridge_plant.sensors import SensorNoiseConfig
from bridge_plant.timedomain import LoadSource, Plant
from bridge_plant.wind import WindSchedule, as_schedule


@runtime_checkable
class TendonModel(Protocol):
    """One cable's controller: anchorage quantities in (REP-103, z up) -> ram displacement.

    update(t_s, displacement_m, velocity_mps, acceleration_mps2, tension_n) returns the ram
    displacement S (m, positive adds stay elongation = tension) to hold until the next
    sample. Inputs are those of sample t_s (s) at this cable's anchorage.
    """

    def update(
        self,
        t_s: float,
        displacement_m: float,
        velocity_mps: float,
        acceleration_mps2: float,
        tension_n: float,
    ) -> float: ...


class PassiveTendon:
    """Stand-in: ram fixed at neutral (S = 0)."""

    passive = True

    def update(
        self,
        t_s: float,
        displacement_m: float,
        velocity_mps: float,
        acceleration_mps2: float,
        tension_n: float,
    ) -> float:
        """Always 0 m."""
        return 0.0


class IdealServoTendon:
    """Stand-in: the hydraulic servo dS/dt + R1 S = R1 R0i L_i[nu] (eqs 12-15) per cable.

    nu is the thesis's anchorage motion (down positive) = -displacement (REP-103 up).
    L_i[nu] is read from the sample (displacement, velocity or acceleration) and held over
    the interval; the servo ODE is integrated exactly over it, and the value returned (held
    by the plant over [t_k, t_k+1)) is the exact mean of S(t) over that interval, which
    halves the delay of holding the end value. Gains from eps, tau (eq 134) through
    bridge_controller.servo.gains_from_nondimensional.
    """

    passive = False

    def __init__(
        self, sensor: str, eps: float, tau: float, omega_f_radps: float, dt_s: float
    ) -> None:
        from bridge_controller import servo

        self.order = servo.sensor_order(sensor)
        self.r1, self.r0 = servo.gains_from_nondimensional(eps, tau, omega_f_radps)
        self.dt_s = float(dt_s)
        a = self.r1 * self.dt_s
        self._decay = math.exp(-a)
        # mean over the interval of (1 - e^{-R1 t}) and of e^{-R1 t}
        self._mean_decay = (-math.expm1(-a) / a) if a > 0 else 1.0
        self.s_m = 0.0

    def update(
        self,
        t_s: float,
        displacement_m: float,
        velocity_mps: float,
        acceleration_mps2: float,
        tension_n: float,
    ) -> float:
        """Advance the servo one interval; return the interval-mean ram displacement (m)."""
        sig = (-displacement_m, -velocity_mps, -acceleration_mps2)[self.order]
        target = self.r0 * sig  # steady-state S for the held input
        s0 = self.s_m
        mean = target + (s0 - target) * self._mean_decay
        self.s_m = target + (s0 - target) * self._decay
        return mean


TENDON_KINDS: tuple[str, ...] = ("controller", "ideal")


def make_tendons(
    bridge: Bridge,
    sensor: str,
    eps: float,
    tau: float,
    rate_hz: float,
    kind: str = "controller",
    dither: bool = False,
) -> list[TendonModel]:
    """Four tendon models (CABLES order) for sensor none|displacement|velocity|acceleration.

    kind "controller": bridge_controller.tendon.TendonController (the controller package's
    per-cable class, with its default safety limits and slack protection from this bridge's
    T0, stay stiffness and angle) behind its SimulatorTendon adapter, activated from t = 0;
    kind "ideal": the IdealServoTendon stand-in (linear servo law, no limits), the one that
    the frequency-domain theory describes. sensor "none": PassiveTendon (S = 0).
    dither: the controller tendons add the default probe dither for this bridge's mode-1
    frequencies (bridge_controller.params.dither_parameters).
    """
    if kind not in TENDON_KINDS:
        raise ValueError(f"unknown tendon kind {kind!r}: expected one of {TENDON_KINDS}")
    if dither and (sensor == "none" or kind != "controller"):
        raise ValueError("the dither needs controller tendons with a sensor (not none/ideal)")
    if sensor == "none":
        return [PassiveTendon() for _ in CABLES]
    if kind == "ideal":
        return [
            IdealServoTendon(sensor, eps, tau, bridge.omega_f_radps, 1.0 / rate_hz) for _ in CABLES
        ]
    # through the tendon schema, as a tendon node: its defaults, this bridge's stay data
    values = {"sensor": sensor, "eps": eps, "tau": tau, **node_parameters(TENDON, derive(bridge))}
    if dither:
        hz = mode_frequencies_hz(bridge)
        values.update(dither_parameters(hz["bending"], hz["torsion"]))
    cfg = config_from_params(values)
    return [SimulatorTendon(TendonController(cfg, name=name), active=True) for name in CABLES]


@dataclass
class SimResult:
    """Summary of one run (SI units); the CLI's --json is asdict(SimResult)."""

    bridge: str
    sensor: str
    eps: float | None
    tau: float | None
    seed: int
    rate_hz: float
    engine: str
    tendon: str
    sigma_z_m: float
    sigma_z_left_m: float
    sigma_z_right_m: float
    mean_power_w: float
    mean_power_hp: float
    rms_power_w: float
    peak_power_w: float
    simulated_s: float
    window_s: float
    warmup_s: float
    steps: int
    wall_s: float
    diverged: bool
    divergence_t_s: float | None
    divergence_wind_mps: float | None
    divergence_reason: str | None
    wind_start_mps: float
    wind_end_mps: float
    slack_events: int
    slack_count: dict[str, int] = field(default_factory=dict)
    slack_first_t_s: dict[str, float | None] = field(default_factory=dict)
    sensor_noise: str = "off"  # SensorNoiseConfig.label of the plant's sensors
    block_samples: int = 0  # samples the controlled block engine propagated (the rest: step)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-ready)."""
        return asdict(self)


class _Stats:
    """Running sums of z_left, z_right over the window."""

    def __init__(self) -> None:
        self.n = 0
        self.s = np.zeros(2)
        self.ss = np.zeros(2)

    def add_block(self, z: np.ndarray) -> None:
        if z.size:
            self.n += z.shape[0]
            self.s += z.sum(axis=0)
            self.ss += (z * z).sum(axis=0)

    def sigma(self) -> np.ndarray:
        if self.n < 2:
            return np.zeros(2)
        m = self.s / self.n
        return np.sqrt(np.clip(self.ss / self.n - m * m, 0.0, None))


def summarize_run(
    bridge: Bridge,
    plant: Plant,
    stats: _Stats,
    *,
    sensor: str,
    eps: float,
    tau: float,
    seed: int,
    rate_hz: float,
    engine: str,
    tendon: str,
    done: int,
    n_warm: int,
    energy_at_warm: float,
    warmup_s: float,
    wall_s: float,
    passive: bool,
    block_samples: int = 0,
) -> SimResult:
    """The SimResult of a finished run (statistics over the samples after the warm-up)."""
    sig = stats.sigma()
    window_s = max(0.0, (done - n_warm) / rate_hz)
    mean_power = (plant.energy_j - energy_at_warm) / window_s if window_s > 0 else 0.0
    div = plant.divergence
    sched = plant.wind
    return SimResult(
        bridge=bridge.name,
        sensor=sensor if not passive else "none",
        eps=None if passive else eps,
        tau=None if passive else tau,
        seed=seed,
        rate_hz=rate_hz,
        engine=engine,
        tendon="passive" if passive else tendon,
        sigma_z_m=float(math.sqrt(0.5 * (sig[0] ** 2 + sig[1] ** 2))),
        sigma_z_left_m=float(sig[0]),
        sigma_z_right_m=float(sig[1]),
        mean_power_w=float(mean_power),
        mean_power_hp=float(watts_to_hp(mean_power)),
        rms_power_w=plant.rms_power_w,
        peak_power_w=plant.peak_power_w,
        simulated_s=done / rate_hz,
        window_s=window_s,
        warmup_s=warmup_s,
        steps=done,
        wall_s=wall_s,
        diverged=div is not None,
        divergence_t_s=None if div is None else div.t_s,
        divergence_wind_mps=None if div is None else div.wind_mps,
        divergence_reason=None if div is None else div.reason,
        wind_start_mps=sched(0.0),
        wind_end_mps=sched(done / rate_hz),
        slack_events=plant.slack.total,
        slack_count=dict(plant.slack.count),
        slack_first_t_s=dict(plant.slack.first_t_s),
        sensor_noise=plant.sensor_noise.label,
        block_samples=block_samples,
    )


class _Lookahead:
    """A load source that serves rows pushed back to it before its source's next ones, so
    that a block may read ahead and return what it did not use (the same rows, in order)."""

    def __init__(self, source: LoadSource) -> None:
        self.source = source
        self._pending = np.zeros((0, 0))

    def push_back(self, rows: np.ndarray) -> None:
        """Serve rows (in order) before the pending and the source's next ones."""
        if rows.shape[0]:
            self._pending = (
                rows.copy() if not self._pending.shape[0] else np.vstack([rows, self._pending])
            )

    def take(self) -> np.ndarray:
        """The next row."""
        if self._pending.shape[0]:
            row: np.ndarray = self._pending[0]
            self._pending = self._pending[1:]
            return row
        return self.source.take()

    def take_many(self, n: int) -> np.ndarray:
        """The next n rows (n, width)."""
        m = min(n, self._pending.shape[0])
        head, self._pending = self._pending[:m], self._pending[m:]
        if m == n:
            return head
        rest = np.asarray(self.source.take_many(n - m), dtype=float)
        return rest if m == 0 else np.vstack([head, rest])


def controlled_block_refusal(
    tendons: Sequence[TendonModel],
    plant: Plant,
    on_sample: SampleHook | None,
) -> str | None:
    """Why the controlled block engine cannot run these tendons (None: it can).

    It needs the controller package's tendons (`SimulatorTendon`, kind "controller" of
    `make_tendons` or given), no on_sample hook (it is called per sample) and the
    sensor noise off (quantization and noise are not linear maps of the state).
    """
    if not all(isinstance(t, SimulatorTendon) for t in tendons):
        return "tendon models other than the controller package's (kind 'ideal', custom)"
    if on_sample is not None:
        return "an on_sample hook"
    if plant.noisy:
        return "sensor noise"
    return None


#: Samples of the first block try, and the most per block.
BLOCK_MIN_SAMPLES = 64
BLOCK_MAX_SAMPLES = 2048
#: Samples the step engine takes after a block stopped at a limit (or divergence); doubled
#: after each further block that stops early, up to EXACT_SAMPLES_MAX (limits acting most of
#: the time: the step engine's cost, not more), back to this after a block that ran through.
EXACT_SAMPLES_AFTER_LIMIT = 20
EXACT_SAMPLES_MAX = 2000


@dataclass
class _Progress:
    """A run's statistics, records and progress reports, fed block by block."""

    stats: _Stats
    n_warm: int
    record: bool
    progress: Callable[[float, float], None] | None
    rate_hz: float
    n_steps: int
    done: int = 0
    block_samples: int = 0
    energy_at_warm: float = 0.0
    recs: list[np.ndarray] = field(default_factory=list)
    last_report: float = field(default_factory=time.perf_counter)

    def add(self, Y: np.ndarray) -> None:
        """Count the true outputs Y of the next samples."""
        self.stats.add_block(Y[max(0, self.n_warm - self.done) :, ROW_Z])
        if self.record:
            self.recs.append(Y.copy())
        self.done += Y.shape[0]
        now = time.perf_counter()
        if self.progress is not None and now - self.last_report > 0.1:
            self.progress(self.done / self.rate_hz, self.n_steps / self.rate_hz)
            self.last_report = now


def _run_controlled_block(plant: Plant, tendons: Sequence[SimulatorTendon], run: _Progress) -> None:
    """The controlled block engine (module docstring): blocks of the closed-loop LTI system
    while every tendon is linear, the exact per-sample loop from a limit on."""
    ctrls = [t.controller for t in tendons]
    look = _Lookahead(plant.loads)
    plant.loads = look
    dt = plant.dt_s
    t0 = plant.t0_n
    nx = 2 * plant.model.n_q
    blk: ControlledBlock | None = None
    block_n = BLOCK_MIN_SAMPLES
    exact = 0
    exact_n = EXACT_SAMPLES_AFTER_LIMIT
    stepped: list[np.ndarray] = []  # outputs of the step engine's samples not yet counted
    while run.done + len(stepped) < run.n_steps and not plant.diverged:
        laws = [] if exact > 0 else [c.linear_law(dt) for c in ctrls]
        if exact > 0 or any(law is None for law in laws):
            if run.done + len(stepped) == run.n_warm:
                run.energy_at_warm = plant.energy_j
            if not plant.step(np.array(_tendon_strokes(tendons, plant, t0))):
                break
            stepped.append(plant.y)
            if len(stepped) >= BLOCK_MAX_SAMPLES:
                run.add(np.array(stepped))
                stepped = []
            exact = max(0, exact - 1)
            continue
        if stepped:
            run.add(np.array(stepped))
            stepped = []
        linear = [law for law in laws if law is not None]
        if blk is None or not blk.matches(linear):
            blk = ControlledBlock(plant, linear)
        m = min(block_n, run.n_steps - run.done)
        starts = [c.block_start() for c in ctrls]
        stamps = SimulatorTendon.stamps_ns((plant.k + np.arange(m + 1)) * dt)
        t_msg = stamps / NS_PER_S
        offsets: dict[tuple[object, ...], np.ndarray] = {}
        for ctrl in ctrls:
            if ctrl.dither_key not in offsets:
                offsets[ctrl.dither_key] = ctrl.dither_offsets(t_msg, dt)
        dither = np.column_stack([offsets[ctrl.dither_key] for ctrl in ctrls])
        rows = look.take_many(m)
        res = blk.run(
            m,
            np.array([st.s_m for st in starts]),
            np.array([st.u_prev for st in starts]),
            dither,
            rows,
        )
        S, U, Yk = res.servo_state(nx), res.servo_input(nx), res.Y[:m]
        tension = t0 + Yk[:, ROW_DT]
        disp = Yk[:, ROW_DISP]
        blocks = [
            BlockSamples(
                stamps[:m], U[:, c], S[:, c], res.H[:, c], res.D[:, c], tension[:, c], disp[:, c]
            )
            for c in range(4)
        ]
        n_ok = min(
            [m]
            + [
                ctrl.first_nonlinear(linear[c], starts[c], blocks[c])
                for c, ctrl in enumerate(ctrls)
            ]
        )
        Yn = res.Y[1:]
        bad = plant.diverging(Yn)
        if bad.any():
            n_ok = min(n_ok, int(np.argmax(bad)))
        if n_ok > 0:
            for c, t in enumerate(tendons):
                t.continue_block(starts[c], blocks[c].head(n_ok))
            H = res.H[:n_ok]
            work = plant.ram_work(Yk[:n_ok], np.vstack([plant.ram[None, :], H[:-1]]), H)
            if run.done <= run.n_warm < run.done + n_ok:
                run.energy_at_warm = plant.energy_j + float(work[: run.n_warm - run.done].sum())
            plant.commit_block(Yn[:n_ok], res.Z[n_ok, :nx], H[-1], rows[n_ok - 1], work)
            run.add(Yn[:n_ok])
            run.block_samples += n_ok
        look.push_back(rows[n_ok:])
        if n_ok == m:
            block_n = min(2 * block_n, BLOCK_MAX_SAMPLES)
            exact_n = EXACT_SAMPLES_AFTER_LIMIT
        else:
            block_n = BLOCK_MIN_SAMPLES
            exact, exact_n = exact_n, min(2 * exact_n, EXACT_SAMPLES_MAX)
    if stepped:
        run.add(np.array(stepped))


#: on_sample(k, plant, tendons, strokes_m) of `run_simulation`.
SampleHook = Callable[[int, Plant, Sequence[TendonModel], list[float]], None]


def check_run_arguments(duration_s: float, warmup_s: float) -> None:
    """Raise ValueError unless duration_s > 0 and 0 <= warmup_s < duration_s (s)."""
    if not duration_s > 0.0:
        raise ValueError(f"duration must be > 0 s, got {duration_s}")
    if not 0.0 <= warmup_s < duration_s:
        raise ValueError(f"warmup must be in [0, duration), got {warmup_s}")


def _tendon_strokes(tendons: Sequence[TendonModel], plant: Plant, t0_n: float) -> list[float]:
    """Each tendon's ram stroke S (m) answering the plant's current (measured) sample."""
    y = plant.y_measured_list
    t = plant.t_s
    disp, vel, acc, dt = y[ROW_DISP], y[ROW_VEL], y[ROW_ACC], y[ROW_DT]
    return [tendons[c].update(t, disp[c], vel[c], acc[c], t0_n + dt[c]) for c in range(4)]


def run_simulation(
    bridge: Bridge,
    wind: WindSchedule | float,
    duration_s: float,
    sensor: str = "none",
    eps: float = 0.1,
    tau: float = 10.0,
    seed: int = 0,
    rate_hz: float = 200.0,
    warmup_s: float = 0.0,
    engine: str = "auto",
    tendon_kind: str = "controller",
    tendons: Sequence[TendonModel] | None = None,
    progress: Callable[[float, float], None] | None = None,
    plant_kwargs: dict[str, Any] | None = None,
    record: bool = False,
    on_sample: SampleHook | None = None,
    dither: bool = False,
    sensor_noise: SensorNoiseConfig | None = None,
) -> tuple[SimResult, dict[str, Any] | None]:
    """Run the plant for duration_s simulated seconds; return (summary, records or None).

    record=True also returns {'t_s', 'y', 'y_true'} arrays: the measured (what the sensors
    report) and the true outputs of every sample after the first, rows as in
    modal.ModalModel.output_matrices ('y_true' IS 'y' with the sensor noise off).
    progress(done_s, total_s) is called at most every 0.1 wall seconds and once at the end.
    sensor_noise: the plant's sensor noise (None = off; see the module docstring).

    engine: "step", "block" or "auto" (the module docstring; "step" is the bit-exact reference,
    "block"/"auto" fall back to it where a block cannot run, and "block" with on_sample is
    refused).
    on_sample(k, plant, tendons, s) is called for every sample k = 0 .. n (step engine only)
    once the tendons have answered it with ram strokes s (m; zeros for passive tendons, which
    are not called), before the plant steps on; also for the last sample, as the tendon nodes
    of the lockstep graph answer it. After a divergence the last call is the last good sample.
    """
    check_run_arguments(duration_s, warmup_s)
    if engine not in ("auto", "step", "block"):
        raise ValueError(f"engine must be auto, step or block, got {engine!r}")
    sched = as_schedule(wind)
    tendons_given = tendons
    plant = Plant(
        bridge,
        rate_hz=rate_hz,
        seed=seed,
        wind=sched,
        sensor_noise=sensor_noise,
        **(plant_kwargs or {}),
    )
    if tendons is None:
        tendons = make_tendons(bridge, sensor, eps, tau, rate_hz, tendon_kind, dither)
    if len(tendons) != 4:
        raise ValueError(f"need four tendon models ({', '.join(CABLES)})")
    passive = all(getattr(t, "passive", False) for t in tendons)
    if engine == "block" and on_sample is not None:
        raise ValueError("engine 'block' cannot call on_sample: use engine 'step'")
    use_block = engine != "step" and passive and on_sample is None
    use_controlled = (
        engine != "step"
        and not passive
        and controlled_block_refusal(tendons, plant, on_sample) is None
    )
    n_steps = int(round(duration_s * rate_hz))
    n_warm = int(round(warmup_s * rate_hz))
    stats = _Stats()
    recs: list[np.ndarray] = []  # true outputs
    recs_m: list[np.ndarray] = []  # measured outputs (only with the noise on)
    noisy = plant.noisy
    energy_at_warm = 0.0
    block_samples = 0
    wall0 = time.perf_counter()
    last_report = wall0
    chunk = max(1, int(rate_hz * 10))
    done = 0
    if use_block:
        while done < n_steps and not plant.diverged:
            m = min(chunk, n_steps - done)
            Y, Ym = plant.run_passive_measured(m)
            lo = max(0, n_warm - done)
            stats.add_block(Y[lo:, ROW_Z])
            if record:
                recs.append(Y)
                if noisy:
                    recs_m.append(Ym)
            done += Y.shape[0]
            now = time.perf_counter()
            if progress is not None and now - last_report > 0.1:
                progress(done / rate_hz, n_steps / rate_hz)
                last_report = now
    elif use_controlled:
        run = _Progress(stats, n_warm, record, progress, rate_hz, n_steps)
        _run_controlled_block(plant, [t for t in tendons if isinstance(t, SimulatorTendon)], run)
        done, energy_at_warm, recs = run.done, run.energy_at_warm, run.recs
        block_samples = run.block_samples
    else:
        t0 = plant.t0_n
        tl = list(tendons)
        zero = [0.0] * 4
        buf = np.empty((min(chunk, n_steps), N_OUTPUTS))
        buf_m = np.empty_like(buf) if record and noisy else None
        while done < n_steps and not plant.diverged:
            m = min(chunk, n_steps - done)
            j = 0
            for j in range(m):
                if done + j == n_warm:
                    energy_at_warm = plant.energy_j
                # known passive stand-ins: S stays 0 (same numbers, no calls)
                s = zero if passive else _tendon_strokes(tl, plant, t0)
                if on_sample is not None:
                    on_sample(done + j, plant, tl, s)
                if not (plant.step() if passive else plant.step(np.array(s))):
                    j -= 1
                    break
                buf[j] = plant.y
                if buf_m is not None:
                    buf_m[j] = plant.y_measured
            else:
                j = m - 1
            Y = buf[: j + 1]
            lo = max(0, n_warm - done)
            stats.add_block(Y[lo:, ROW_Z])
            if record:
                recs.append(Y.copy())
                if buf_m is not None:
                    recs_m.append(buf_m[: j + 1].copy())
            done += j + 1
            now = time.perf_counter()
            if progress is not None and now - last_report > 0.1:
                progress(done / rate_hz, n_steps / rate_hz)
                last_report = now
        if on_sample is not None and not plant.diverged:
            on_sample(done, plant, tl, zero if passive else _tendon_strokes(tl, plant, t0))
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(done / rate_hz, n_steps / rate_hz)
    res = summarize_run(
        bridge,
        plant,
        stats,
        sensor=sensor,
        eps=eps,
        tau=tau,
        seed=seed,
        rate_hz=rate_hz,
        engine="block" if use_block or use_controlled else "step",
        tendon=tendon_kind if tendons_given is None else "custom",
        done=done,
        n_warm=n_warm,
        energy_at_warm=energy_at_warm,
        warmup_s=warmup_s,
        wall_s=wall,
        passive=passive,
        block_samples=block_samples,
    )
    out = None
    if record:
        y = np.vstack(recs) if recs else np.zeros((0, N_OUTPUTS))
        y_m = (np.vstack(recs_m) if recs_m else np.zeros((0, N_OUTPUTS))) if noisy else y
        out = {"t_s": (np.arange(y.shape[0]) + 1) / rate_hz, "y": y_m, "y_true": y}
    return res, out


def tty_progress(stream: TextIO = sys.stderr) -> Callable[[float, float], None] | None:
    """A progress-bar callback writing to stream if it is a terminal, else None."""
    if not (hasattr(stream, "isatty") and stream.isatty()):
        return None
    start = time.perf_counter()

    def show(done_s: float, total_s: float) -> None:
        frac = 0.0 if total_s <= 0 else min(1.0, done_s / total_s)
        n = int(frac * 30)
        el = time.perf_counter() - start
        rate = done_s / el if el > 0 else 0.0
        stream.write(
            f"\r[{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f}% {done_s:9.1f}/{total_s:.1f} s "
            f"simulated ({rate:7.0f} sim-s/s)"
        )
        if frac >= 1.0:
            stream.write("\n")
        stream.flush()

    return show
