"""The constant-curvature plant compiled: RK4, generalised force, tendon law and steppers in C.

:class:`CompiledCCPlant` is a :class:`~softwrist.simulation.plant.Plant` whose RK4 step is the
one of :class:`~softwrist.simulation.plant.CCPlant` (the reference) written in C for one set of
wrist parameters: the folded inertia series of
:class:`~softwrist.model.compiled.CompiledWrist` (every coefficient written with ``repr``, so
the C holds the Python's doubles), the series-elastic tendon law F_i = k_t max(x_i - B_i^T u, 0)
and the generalised force Q = B F. The C is compiled without FMA contraction
(:data:`~softwrist.export.project_files.OWN_FLAGS`) with the system compiler by
:func:`~softwrist.export.build.build_shared`, cached by the hash of its source, and loaded with
ctypes.

Beyond the protocol, :meth:`CompiledCCPlant.step_many` integrates many fixed steps per call:
with a :class:`~softwrist.simulation.rig.StepperBank` it moves the motors
(:meth:`~softwrist.simulation.rig.StepperBank.advance`, the same arithmetic) before each RK4
step, and it stops after a step whose state has diverged
(:func:`~softwrist.simulation.divergence.divergence`). What the C does not compile runs in the
reference: a tip force, gravity, and any RK4 stage with a bending of 2 rad or more (where
``CompiledWrist`` leaves its series for the closed form).
"""

from __future__ import annotations

import ctypes
import hashlib
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from softwrist.export.build import build_shared
from softwrist.export.generate import GeneratedLibrary
from softwrist.model.compiled import COMPILED_RANGE, NEAR_RANGE
from softwrist.model.functions import N_TERMS
from softwrist.model.params import WristParams
from softwrist.simulation.divergence import DIVERGENCE_ALPHA_RAD, divergence
from softwrist.simulation.plant import CCPlant, Drive, TipForce
from softwrist.simulation.rig import StepperBank

__all__ = ["MAX_TENDONS", "CompiledCCPlant", "PlantLibrary", "plant_source", "wrist_data"]

FloatArray = NDArray[np.float64]
_SOURCE = "softwrist_plant.c"


@dataclass(frozen=True)
class PlantLibrary(GeneratedLibrary):
    """The generated plant source as :func:`~softwrist.export.build.build_shared` builds it:
    one C file, no DAQP."""

    @property
    def include_dirs(self) -> tuple[Path, ...]:
        """No headers of its own."""
        return ()

    @property
    def own_sources(self) -> tuple[Path, ...]:
        """The one C file."""
        return (self.root / _SOURCE,)

    @property
    def daqp_sources(self) -> tuple[Path, ...]:
        """None."""
        return ()


#: Largest tendon count and series length the C takes.
MAX_TENDONS = 16
MAX_TERMS = 2 * N_TERMS


class _Series(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int), ("cm0", ctypes.c_double), ("cw0", ctypes.c_double),
                ("c", ctypes.c_double * (4 * MAX_TERMS))]  # fmt: skip


class _Wrist(ctypes.Structure):
    """``sw_wrist`` of the C source: the numbers of one wrist."""

    _fields_ = [
        ("nt", ctypes.c_int), ("kb", ctypes.c_double), ("beta", ctypes.c_double),
        ("s11", ctypes.c_double), ("s12", ctypes.c_double), ("s22", ctypes.c_double),
        ("bx", ctypes.c_double * MAX_TENDONS), ("by", ctypes.c_double * MAX_TENDONS),
        ("near", _Series), ("far", _Series),
    ]  # fmt: skip


def _series(h: Any) -> _Series:
    """A ``_Horner`` of CompiledWrist as the C's (cm, cw, dcm, dcw per power, highest first)."""
    out = _Series()
    out.n, out.cm0, out.cw0 = len(h.all), h.cm0, h.cw0
    _put(out.c, [float(v) for row in h.all for v in row] + [0.0] * (4 * (MAX_TERMS - len(h.all))))
    return out


def wrist_data(plant: CCPlant) -> _Wrist:
    """The C's numbers of ``plant``: the folded series of its CompiledWrist, its stiffness,
    damping, sliding inertia and actuation matrix, each the Python's double."""
    fast = plant.fast
    bx, by = zip(*fast._cols, strict=True)
    nt = len(bx)
    if nt > MAX_TENDONS or max(len(fast._near.all), len(fast._far.all)) > MAX_TERMS:
        raise ValueError(f"the compiled plant takes at most {MAX_TENDONS} tendons")
    w = _Wrist()
    w.nt, w.kb, w.beta = nt, float(fast.kb), float(fast.beta)
    w.s11, w.s12, w.s22 = fast._s
    _put(w.bx, [*bx, *[0.0] * (MAX_TENDONS - nt)])
    _put(w.by, [*by, *[0.0] * (MAX_TENDONS - nt)])
    w.near, w.far = _series(fast._near), _series(fast._far)
    return w


_BODY = r"""
#define RANGE_STOP 2
#define DIVERGED 1

typedef struct { int n; double cm0, cw0; double c[4 * MAX_TERMS]; } sw_series;
typedef struct {
    int nt;
    double kb, beta, s11, s12, s22;
    double bx[MAX_TENDONS], by[MAX_TENDONS];
    sw_series near, far;
} sw_wrist;

int swp_steps(const sw_wrist *w, double *x, int n, double dt, const double *drive, int travel,
              double k_t, int *status);
int swp_motor_steps(const sw_wrist *w, double *x, double *motor, int n, double dt,
                    const double *cfg, double k_t, int *status);

/* m, m', w, w' of CompiledWrist.profile; nonzero when |a| needs the closed form. */
static int profile(const sw_wrist *wr, double a, double *m, double *dm, double *w, double *dw) {
    double x2 = a * a, pm = 0.0, pw = 0.0, pdm = 0.0, pdw = 0.0;
    const sw_series *h = x2 <= NEAR_R * NEAR_R ? &wr->near : &wr->far;
    const double *c = h->c;
    int i;
    if (h == &wr->far && fabs(a) >= FAR_R) return 1;
    for (i = 0; i < h->n; ++i, c += 4) {
        pm = pm * x2 + c[0]; pw = pw * x2 + c[1];
        pdm = pdm * x2 + c[2]; pdw = pdw * x2 + c[3];
    }
    *m = pm * x2 + h->cm0; *w = pw * x2 + h->cw0;
    *dm = pdm * a; *dw = pdw * a;
    return 0;
}

/* x' of CCPlant._rhs: tensions of the drive (travel: series-elastic law), Q = B F, u''. */
static int rhs(const sw_wrist *wr, const double *x, const double *drive, int travel,
               double k_t, double *out) {
    double ux = x[0], uy = x[1], vx = x[2], vy = x[3], qx = 0.0, qy = 0.0;
    double a, ex, ey, m, dm, w, dw, pr, tr, mw_a, radial, tang, bx, by, d;
    double m11, m12, m22, fx, fy, det, f, s;
    int i;
    for (i = 0; i < wr->nt; ++i) {
        if (travel) {
            s = drive[i] - (wr->bx[i] * ux + wr->by[i] * uy);
            f = k_t * (0.0 > s ? 0.0 : s);
        } else {
            f = drive[i];
        }
        qx += wr->bx[i] * f;
        qy += wr->by[i] * f;
    }
    a = hypot(ux, uy);
    if (a > 0.0) { ex = ux / a; ey = uy / a; } else { ex = 1.0; ey = 0.0; }
    if (profile(wr, a, &m, &dm, &w, &dw)) return RANGE_STOP;
    pr = ex * vx + ey * vy;
    tr = -ey * vx + ex * vy;
    mw_a = a > 0.0 ? (m - w) / a : 0.0;
    radial = 0.5 * dm * pr * pr + (mw_a - 0.5 * dw) * tr * tr;
    tang = dw * pr * tr;
    bx = (radial * ex - tang * ey) + wr->kb * ux + wr->beta * vx;
    by = (radial * ey + tang * ex) + wr->kb * uy + wr->beta * vy;
    d = m - w;
    m11 = w + d * ex * ex + wr->s11; m12 = d * ex * ey + wr->s12; m22 = w + d * ey * ey + wr->s22;
    fx = qx - bx; fy = qy - by;
    det = m11 * m22 - m12 * m12;
    out[0] = vx; out[1] = vy;
    out[2] = (m22 * fx - m12 * fy) / det;
    out[3] = (m11 * fy - m12 * fx) / det;
    return 0;
}

/* One classical RK4 step of CCPlant.step; x is left unchanged on RANGE_STOP. */
static int rk4(const sw_wrist *w, double *x, double h, const double *drive, int travel,
               double k_t) {
    double k1[4], k2[4], k3[4], k4[4], y[4], h2 = h / 2, h6 = h / 6;
    int i;
    if (rhs(w, x, drive, travel, k_t, k1)) return RANGE_STOP;
    for (i = 0; i < 4; ++i) y[i] = x[i] + h2 * k1[i];
    if (rhs(w, y, drive, travel, k_t, k2)) return RANGE_STOP;
    for (i = 0; i < 4; ++i) y[i] = x[i] + h2 * k2[i];
    if (rhs(w, y, drive, travel, k_t, k3)) return RANGE_STOP;
    for (i = 0; i < 4; ++i) y[i] = x[i] + h * k3[i];
    if (rhs(w, y, drive, travel, k_t, k4)) return RANGE_STOP;
    for (i = 0; i < 4; ++i) x[i] = x[i] + h6 * (((k1[i] + 2 * k2[i]) + 2 * k3[i]) + k4[i]);
    return 0;
}

static int diverged(const double *x) {
    int i;
    for (i = 0; i < 4; ++i)
        if (!isfinite(x[i])) return 1;
    return hypot(x[0], x[1]) > DIV_LIMIT;
}

/* StepperBank.advance: trapezoidal motors in discrete time, travel in whole microsteps. */
static void motors(int nt, double *pos, double *vel, const double *tgt, double *travel,
                   double dt, const double *cfg) {
    double vmax = cfg[0], amax = cfg[1], spm = cfg[2], dv = amax * dt, p, v, d, want, lim, acc;
    int i;
    for (i = 0; i < nt; ++i) {
        p = pos[i]; v = vel[i]; d = tgt[i] - p;
        if (d == 0.0 && v == 0.0) continue;
        if (fabs(d) <= fabs(v) * dt && fabs(v) <= dv) {
            pos[i] = tgt[i]; vel[i] = 0.0;
        } else {
            lim = sqrt(2.0 * amax * fabs(d));
            want = copysign(lim < vmax ? lim : vmax, d);
            acc = want - v;
            acc = acc < dv ? acc : dv;
            acc = acc > -dv ? acc : -dv;
            v = v + acc;
            pos[i] = p + v * dt; vel[i] = v;
        }
        travel[i] = nearbyint(pos[i]) / spm;
    }
}

/* n steps of dt under a fixed drive (travel != 0: travel [m] on tendons of k_t). Returns the
   steps done; *status: 0, DIVERGED (after the last step done) or RANGE_STOP (the next step
   needs the reference; nothing of it was done). */
int swp_steps(const sw_wrist *w, double *x, int n, double dt, const double *drive, int travel,
              double k_t, int *status) {
    int j;
    *status = 0;
    for (j = 0; j < n; ++j) {
        if (rk4(w, x, dt, drive, travel, k_t)) { *status = RANGE_STOP; return j; }
        if (diverged(x)) { *status = DIVERGED; return j + 1; }
    }
    return n;
}

/* n steps of dt, each moving the motors and then the wrist on their travel; as swp_steps.
   motor = positions [microsteps], speeds [microsteps/s], targets [microsteps], travel [m],
   nt each; cfg = max speed [steps/s], max acceleration [steps/s^2], steps per metre. On
   RANGE_STOP the motors of the step not done are restored. */
int swp_motor_steps(const sw_wrist *w, double *x, double *motor, int n, double dt,
                    const double *cfg, double k_t, int *status) {
    int nt = w->nt, i, j;
    double saved[4 * MAX_TENDONS], *pos = motor, *vel = motor + nt, *tgt = motor + 2 * nt;
    double *travel = motor + 3 * nt;
    *status = 0;
    for (j = 0; j < n; ++j) {
        for (i = 0; i < 4 * nt; ++i) saved[i] = motor[i];
        motors(nt, pos, vel, tgt, travel, dt, cfg);
        if (rk4(w, x, dt, travel, 1, k_t)) {
            for (i = 0; i < 4 * nt; ++i) motor[i] = saved[i];
            *status = RANGE_STOP;
            return j;
        }
        if (diverged(x)) { *status = DIVERGED; return j + 1; }
    }
    return n;
}
"""


def plant_source() -> str:
    """The C source of the compiled step (module docstring); the wrist is its data
    (:func:`wrist_data`), so one build serves every wrist."""
    head = [
        "/* Generated by softwrist: the constant-curvature plant's RK4 step. */",
        "#include <math.h>",
        f"#define MAX_TENDONS {MAX_TENDONS}",
        f"#define MAX_TERMS {MAX_TERMS}",
        f"#define NEAR_R {float(NEAR_RANGE)!r}",
        f"#define FAR_R {float(COMPILED_RANGE)!r}",
        f"#define DIV_LIMIT {DIVERGENCE_ALPHA_RAD!r}",
    ]
    return "\n".join(head) + "\n" + _BODY


_LOADED: dict[Path | None, ctypes.CDLL] = {}


def _library(cache: Path | None) -> ctypes.CDLL:
    """The compiled step, built once per cache and loaded once per process."""
    if cache not in _LOADED:
        _LOADED[cache] = ctypes.CDLL(str(_build(plant_source(), cache)))
    return _LOADED[cache]


def _build(source: str, cache: Path | None) -> Path:
    with tempfile.TemporaryDirectory(prefix="softwrist-plant-") as tmp:
        root = Path(tmp)
        (root / _SOURCE).write_text(source)
        digest = hashlib.sha256(b"plant\0" + source.encode()).hexdigest()
        return build_shared(PlantLibrary(root, "double", digest), cache)


def _values(arr: ctypes.Array[ctypes.c_double]) -> list[float]:
    """The doubles of a ctypes array as a list."""
    return cast(list[float], arr[:])


def _put(arr: ctypes.Array[ctypes.c_double], values: Sequence[float]) -> None:
    """Fill a ctypes array of doubles with ``values`` (as many)."""
    arr[:] = cast(list[Any], values)


class CompiledCCPlant:
    """The constant-curvature wrist with its step in C (module docstring); equal to
    :class:`~softwrist.simulation.plant.CCPlant` to rounding.

    Parameters
    ----------
    params : WristParams
        The true wrist (consistent variant).
    cache : Path or None
        Build cache (default ``~/.cache/softwrist``).

    Raises
    ------
    ExportError
        When there is no C compiler or the source does not compile.
    """

    def __init__(self, params: WristParams, cache: Path | None = None) -> None:
        self.reference = CCPlant(params)
        self._lib = lib = _library(cache)
        self._wrist = wrist_data(self.reference)
        self._w = ctypes.byref(self._wrist)
        vp, ci, cd = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
        lib.swp_steps.argtypes = [vp, vp, ci, cd, vp, ci, cd, vp]
        lib.swp_motor_steps.argtypes = [vp, vp, vp, ci, cd, vp, cd, vp]
        nt = params.tendons.count
        self._nt = nt
        self._x = (ctypes.c_double * 4)()
        self._drive = (ctypes.c_double * nt)()
        self._motor = (ctypes.c_double * (4 * nt))()  # positions, speeds, targets, travel
        self._cfg = (ctypes.c_double * 3)()
        self._cfg_of: object = None
        self._status = ctypes.c_int()
        self._status_p = ctypes.byref(self._status)
        self._compiled = not params.gravity_on

    @property
    def params(self) -> WristParams:
        """The simulated wrist."""
        return self.reference.params

    def reset(self) -> None:
        """At rest and straight."""
        self.reference.reset()
        self._x[:] = [0.0] * 4

    def state(self) -> FloatArray:
        """(ux, uy, ux', uy') [rad, rad/s], shape (4,) (a copy)."""
        return np.array(_values(self._x))

    def tensions(self, drive: Drive) -> list[float]:
        """Tensions [N] ``drive`` applies in the present state."""
        x = self._x
        return self.reference.tensions_at(drive, x[0], x[1])

    def _reference_step(self, t: float, dt: float, drive: Drive, tip: TipForce | None) -> None:
        ref = self.reference
        ref.x = np.array(_values(self._x))
        ref.step(t, dt, drive, tip)
        _put(self._x, ref.x.tolist())

    def _load_drive(self, drive: Drive) -> bool:
        """The drive's travel [m] or tensions [N] into the C buffer; True for travel."""
        values = drive.travel if drive.travel is not None else drive.tensions
        assert values is not None
        self._drive[:] = [float(v) for v in values]
        return drive.travel is not None

    def step(self, t: float, dt: float, drive: Drive, tip_force: TipForce | None = None) -> None:
        """One classical RK4 step from ``t`` by ``dt`` [s] (in C unless a tip force, gravity or
        a bending of 2 rad or more needs the reference)."""
        if tip_force is not None or not self._compiled:
            self._reference_step(t, dt, drive, tip_force)
            return
        travel = self._load_drive(drive)
        lib, k_t = self._lib, drive.k_t
        lib.swp_steps(self._w, self._x, 1, dt, self._drive, int(travel), k_t, self._status_p)
        if self._status.value == 2:
            self._reference_step(t, dt, drive, None)

    def step_many(
        self, k: int, n: int, dt: float, drive: Drive, bank: StepperBank | None = None
    ) -> tuple[int, bool]:
        """Steps k, k+1, ..., k+n-1 of ``dt`` [s] (time k dt on the simulator's clock): each
        moves ``bank``'s motors (if given, and then drives the wrist with their travel) and
        takes one RK4 step; ``drive`` is the fixed drive without a bank.

        Returns
        -------
        done : int
            The steps taken: n, or fewer when the state of the last one has diverged.
        diverged : bool
            The state of the last step taken has diverged.
        """
        done, diverged = 0, False
        if bank is not None:
            self._load(bank)
        else:
            travel = self._load_drive(drive)
        while done < n:
            status = 2
            if self._compiled and bank is not None:
                done += self._lib.swp_motor_steps(self._w, self._x, self._motor, n - done, dt,
                                                  self._cfg, bank.k_t, self._status_p)  # fmt: skip
                status = self._status.value
            elif self._compiled:
                done += self._lib.swp_steps(self._w, self._x, n - done, dt, self._drive,
                                            int(travel), drive.k_t, self._status_p)  # fmt: skip
                status = self._status.value
            if status == 2:
                self._fallback(k + done, dt, drive, bank)
                done += 1
                status = int(divergence(self.state()) is not None)
            if status == 1:
                diverged = True
                break
        if bank is not None:
            self._store(bank)
        return done, diverged

    def _load(self, bank: StepperBank) -> None:
        """The bank's motors into the C buffer (and its limits, once per bank)."""
        pos, vel, tgt = bank.motors()
        _put(self._motor, pos + vel + tgt + bank.travel)
        if self._cfg_of is not bank.cfg:
            c = bank.cfg
            self._cfg[:] = [c.max_speed_steps_s, c.max_accel_steps_s2, c.steps_per_metre]
            self._cfg_of = c

    def _store(self, bank: StepperBank) -> None:
        """The C buffer's motors back into the bank."""
        m, nt = _values(self._motor), self._nt
        bank.set_motors(m[:nt], m[nt : 2 * nt], m[3 * nt :])

    def _fallback(self, k: int, dt: float, drive: Drive, bank: StepperBank | None) -> None:
        """Step k in the reference (the motors in Python too)."""
        if bank is None:
            self._reference_step(k * dt, dt, drive, None)
            return
        self._store(bank)
        bank.advance(dt)
        self._load(bank)
        self._reference_step(k * dt, dt, bank.drive, None)
