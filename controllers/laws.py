"""Formation control laws behind one interface: the paper's (Eq. 9, 11) and others.

A law is built once per simulation by a factory ``factory(setup: LawSetup) -> Law`` and called
once per control step with a :class:`LawInput` (time, own states, observer estimates, the
messages held with their ages), returning ``(R, N, 3)`` ENU acceleration commands for the ``R``
runs of a batch. Built-in: ``delay_aware`` (Eq. 11), ``delay_unaware`` (Fig. 14), ``predictor``
and ``saturation_aware``; users register theirs in the ``wingman.laws`` entry-point group or
name them ``package.module:factory``.

With ``F = [f_p I3, f_v I3]`` (Sec. 5: ``f_p = 0.02``, ``f_v = 0.1``) the coupled law reads
``u_i(t) = -F [a sum_j Lambda_ij (rho_i(t - tau) - rho_j(t - tau)) + K_i rho_i(t - tau)]``,
i.e. ``u = -(Pi kron F) rho(t - tau)`` with ``Pi`` from
:meth:`controllers.topology.Topology.coupling_matrix`. The traditional law of Eq. 9,
``u_i = -K_i F rho_i``, is the case ``a = 0``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np
from wingman.controllers.model import N_AXES
from wingman.controllers.topology import Topology


def apply_f(rho: np.ndarray, position_gain: float, velocity_gain: float) -> np.ndarray:
    """Apply ``F = [f_p I3, f_v I3]`` of Sec. 5 to states ``(..., 6)``, giving ``(..., 3)``."""
    return position_gain * rho[..., :N_AXES] + velocity_gain * rho[..., N_AXES:]


def formation_errors(x: np.ndarray, xhat: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """``rho_i = x_i - xhat_0i - f_i`` of Eq. 8, for any leading batch shape.

    Parameters
    ----------
    x : numpy.ndarray
        ``(..., N, 6)`` follower states.
    xhat : numpy.ndarray
        ``(..., N, 6)`` their observers' leader estimates.
    offsets : numpy.ndarray
        ``(N, 6)`` desired relative states ``f_i`` (Table 2, zero velocity offsets).

    Returns
    -------
    numpy.ndarray
        ``(..., N, 6)`` formation errors.
    """
    return x - xhat - offsets


def coupled_command(
    pi: np.ndarray,
    position_gain: float,
    velocity_gain: float,
    rho_received: np.ndarray,
    available: np.ndarray,
    own_rho: np.ndarray | None = None,
    laplacian: bool = True,
) -> np.ndarray:
    """Coupled delayed law of Eq. 11 over received (already delayed) errors.

    Parameters
    ----------
    pi : numpy.ndarray
        ``(N, N)`` coupling matrix ``Pi`` (Eq. 13).
    position_gain, velocity_gain : float
        The blocks ``f_p``, ``f_v`` of ``F``.
    rho_received : numpy.ndarray
        Errors as the receivers have them now. ``(R, N, 6)`` when every link of a run has the
        same delay: ``rho_j(t - tau)``. ``(R, N, N, 6)`` for per-link delays:
        ``[r, i, j]`` is ``rho_j(t - tau_ij)`` at receiver ``i`` (its own on the diagonal).
    available : numpy.ndarray
        ``(R,)`` or ``(R, N, N)`` bool, matching ``rho_received``. Without its own message a
        follower commands nothing (zero command before ``t = tau``, Sec. 5.2, Fig. 15); a
        neighbour without a message (none yet, lost past a timeout, or its link absent from
        the graph) is dropped from the law: its coupling term ``a Lambda_ij (rho_i - rho_j)``
        goes, the Laplacian of the links that remain.
    own_rho : numpy.ndarray, optional
        ``(R, N, 6)``: the error each follower uses for itself instead of its delayed own
        message. The delay-unaware variant of Fig. 14 passes ``x_i(t) - xhat_0i(t - tau) - f_i``.
    laplacian : bool, optional
        Whether ``Pi``'s diagonal holds the link weights (the Laplacian forms), so that a
        dropped link also leaves the diagonal; False for the adjacency forms.

    Returns
    -------
    numpy.ndarray
        ``(R, N, 3)`` acceleration commands in m/s^2.
    """
    per_link = rho_received.ndim == 4
    if own_rho is not None and per_link:
        rho_received = rho_received.copy()
        idx = np.arange(rho_received.shape[1])
        rho_received[:, idx, idx] = own_rho
    f_rho = apply_f(rho_received, position_gain, velocity_gain)
    if per_link:
        n = pi.shape[0]
        idx = np.arange(n)
        off = ~np.eye(n, dtype=bool)
        heard = available & off  # (R, N, N) neighbours present
        weights = np.where(heard, pi, 0.0)
        diag = np.broadcast_to(np.diag(pi), heard.shape[:2]).copy()
        if laplacian:
            diag += np.where(off & ~heard, pi, 0.0).sum(axis=-1)
        weights[:, idx, idx] = diag
        u = np.einsum("rij,rijc->ric", weights, f_rho)
        return -u * available[:, idx, idx][..., None]
    u = pi @ f_rho
    if own_rho is not None:
        u += np.diag(pi)[:, None] * apply_f(own_rho - rho_received, position_gain, velocity_gain)
    return -u * available[:, None, None]


class CoupledLaw:
    """Eq. 11 as one operator ``-(Pi kron F)``, formed once for a loop that applies it per step.

    Calling it equals :func:`coupled_command` with the same ``pi`` and gains (the per-link and
    delay-unaware forms are delegated to it); the common form, one delay per run, is a single
    ``(1 x 6N) @ (6N x 3N)`` product per run.

    Parameters
    ----------
    pi : numpy.ndarray
        ``(N, N)`` coupling matrix ``Pi`` (Eq. 13).
    position_gain, velocity_gain : float
        The blocks ``f_p``, ``f_v`` of ``F``.
    laplacian : bool, optional
        Whether ``Pi``'s diagonal holds the link weights (see :func:`coupled_command`).
    """

    def __init__(
        self, pi: np.ndarray, position_gain: float, velocity_gain: float, laplacian: bool = True
    ) -> None:
        self.pi, self.position_gain, self.velocity_gain = pi, position_gain, velocity_gain
        self.laplacian = laplacian
        f = np.hstack([position_gain * np.eye(N_AXES), velocity_gain * np.eye(N_AXES)])
        self._gain_t = np.ascontiguousarray(-np.kron(pi, f).T)

    def __call__(
        self, rho_received: np.ndarray, available: np.ndarray, own_rho: np.ndarray | None = None
    ) -> np.ndarray:
        """``(R, N, 3)`` commands from received errors; arguments as for :func:`coupled_command`."""
        if rho_received.ndim == 4 or own_rho is not None:
            return coupled_command(
                self.pi,
                self.position_gain,
                self.velocity_gain,
                rho_received,
                available,
                own_rho,
                self.laplacian,
            )
        runs, n = rho_received.shape[:2]
        u = rho_received.reshape(runs, 1, 6 * n) @ self._gain_t
        u *= available[:, None, None]
        return u.reshape(runs, n, N_AXES)


class LawError(ValueError):
    """A law that cannot be found, built or called as the interface says (bad input)."""


@dataclass(frozen=True)
class LawSetup:
    """What a formation law is built with, once per simulation.

    Attributes
    ----------
    topology : Topology
        The graph (Lambda, pinning) of Sec. 5.
    feedback_gains : numpy.ndarray
        ``(N,)`` the ``K_i^u`` of Eq. 9 / 11.
    position_gain, velocity_gain : float
        ``f_p``, ``f_v`` of ``F``.
    coupling_gain : float
        ``a`` of Eq. 11.
    coupling_form : str
        How the coupling enters ``Pi`` (:meth:`Topology.coupling_matrix`).
    offsets : numpy.ndarray
        ``(N, 6)`` desired relative states ``f_i`` (Table 2).
    dt_s : float
        Control period.
    n_runs : int
        Runs stepped together (the batch axis ``R`` of every array).
    params : dict
        The law's own parameters, ``[controller.params]`` of the scenario.
    limits : dict or None
        The plant's acceleration authority in m/s^2 (``along_track_max_mps2``,
        ``along_track_min_mps2``, ``lateral_mps2``, ``vertical_up_mps2``,
        ``vertical_down_mps2``), or None for a plant without limits (the ideal model).
    """

    topology: Topology
    feedback_gains: np.ndarray
    position_gain: float
    velocity_gain: float
    coupling_gain: float
    coupling_form: str
    offsets: np.ndarray
    dt_s: float
    n_runs: int
    params: dict
    limits: dict | None = None

    @property
    def pi(self) -> np.ndarray:
        """``(N, N)`` coupling matrix ``Pi = Theta + a L`` (Eq. 13)."""
        return self.topology.coupling_matrix(
            self.feedback_gains, self.coupling_gain, self.coupling_form
        )


@dataclass(frozen=True)
class Messages:
    """The messages each follower holds at a control step, its own delayed one included.

    A message is what its sender transmitted: its error ``rho_j`` (Eq. 8) and its state
    ``x_j`` as it knew them. With one delay per run the arrays are ``(R, N, 6)`` (``[r, j]``:
    sender ``j``, the same for every receiver); per link they are ``(R, N, N, 6)``
    (``[r, i, j]``: what receiver ``i`` holds from ``j``, its own on the diagonal).
    ``available`` is False where nothing has arrived yet (or the link timed out); ``age_s`` is
    how old each message is.
    """

    rho: np.ndarray
    x: np.ndarray
    available: np.ndarray
    age_s: np.ndarray

    @property
    def per_link(self) -> bool:
        """Whether the messages are per link (receiver by sender)."""
        return self.rho.ndim == 4

    def own(self) -> tuple[np.ndarray, np.ndarray]:
        """``(R, N, 6)`` each follower's own delayed ``rho`` and ``x``."""
        if not self.per_link:
            return self.rho, self.x
        idx = np.arange(self.rho.shape[1])
        return self.rho[:, idx, idx], self.x[:, idx, idx]


@dataclass(frozen=True)
class LawInput:
    """What a law receives at each control step (every array batched over the ``R`` runs).

    Attributes
    ----------
    k : int
        Control step; ``t_s = k dt``.
    t_s : float
        Time.
    x : numpy.ndarray
        ``(R, N, 6)`` each follower's own state now, as it knows it (ENU position, velocity).
    xhat : numpy.ndarray
        ``(R, N, 6)`` its observer's estimate of the leader now (Eq. 5-7).
    rho : numpy.ndarray
        ``(R, N, 6)`` its own error now, ``x - xhat - f`` (Eq. 8).
    messages : Messages
        What it holds from the others (and its own message, as delayed as theirs).
    """

    k: int
    t_s: float
    x: np.ndarray
    xhat: np.ndarray
    rho: np.ndarray
    messages: Messages


class Law(Protocol):
    """A formation law: called once per control step, returns ``(R, N, 3)`` ENU commands.

    Built by a factory ``factory(setup: LawSetup) -> Law``; it may keep any state between
    steps on itself (it is built anew for every simulation).
    """

    def __call__(self, step: LawInput) -> np.ndarray:
        """Acceleration commands (m/s^2)."""
        ...


def _paper_law(setup: LawSetup) -> CoupledLaw:
    """Eq. 11 for a setup (the Laplacian forms carry the link weights on the diagonal)."""
    laplacian = setup.coupling_form.endswith("laplacian")
    return CoupledLaw(setup.pi, setup.position_gain, setup.velocity_gain, laplacian)


def _check_params(name: str, params: dict, known: dict) -> dict:
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise LawError(
            f"law {name!r}: unknown parameter(s) {', '.join(unknown)} "
            f"(known: {', '.join(sorted(known)) or 'none'})"
        )
    return {**known, **params}


class DelayAwareLaw:
    """Eq. 11: ``u = -(Pi kron F) rho(t - tau)``, own and neighbour errors equally delayed."""

    PARAMS: ClassVar[dict] = {}

    def __init__(self, setup: LawSetup) -> None:
        _check_params("delay_aware", setup.params, self.PARAMS)
        self._law = _paper_law(setup)

    def __call__(self, step: LawInput) -> np.ndarray:
        """Commands from the delayed errors."""
        m = step.messages
        return self._law(m.rho, m.available)


class DelayUnawareLaw(DelayAwareLaw):
    """Fig. 14: own state now, leader information tau late, ``x_i(t) - xhat_0i(t - tau) - f_i``.

    That is ``rho_i(t - tau) + x_i(t) - x_i(t - tau)`` from the follower's own delayed message.
    """

    def __call__(self, step: LawInput) -> np.ndarray:
        """Commands with the own term taken now."""
        m = step.messages
        rho_own, x_own = m.own()
        return self._law(m.rho, m.available, rho_own + step.x - x_own)


class PredictorLaw(DelayAwareLaw):
    """Eq. 11 on errors predicted over each message's age (truncated predictor feedback).

    Every received error is propagated with the double integrator's free motion over its age,
    ``rho_hat_j(t) = e^{A age} rho_j(t - age) = [p_j + age v_j; v_j]``, and Eq. 11 is applied
    to the predictions: the truncated predictor of Lin and Fang (2007) and Zhou, Lin and Duan
    (Automatica 48 (2012) 2586), ``u = -K e^{A tau} x(t - tau)``, here per message. It
    compensates the phase lag of the delay on the position loop; the command history inside the
    delay, which a full predictor would add, is left out (neighbours do not transmit it).
    """

    PARAMS: ClassVar[dict] = {"horizon_factor": 1.0}

    def __init__(self, setup: LawSetup) -> None:
        p = _check_params("predictor", setup.params, self.PARAMS)
        if not 0.0 <= float(p["horizon_factor"]) <= 2.0:
            raise LawError("law 'predictor': horizon_factor must be in [0, 2]")
        self._factor = float(p["horizon_factor"])
        self._law = _paper_law(setup)

    def __call__(self, step: LawInput) -> np.ndarray:
        """Commands from the predicted errors."""
        m = step.messages
        horizon = (
            self._factor * m.age_s[..., None, None]
            if not m.per_link
            else (self._factor * m.age_s[..., None])
        )
        pred = m.rho.copy()
        pred[..., :N_AXES] += horizon * m.rho[..., N_AXES:]
        return self._law(pred, m.available)


class SaturationAwareLaw(DelayAwareLaw):
    """Eq. 11 scaled, as a vector, into the airframe's acceleration authority.

    The command's path-frame components (along track, lateral, normal; Appendix A) are compared
    with the plant's authority and the whole vector is scaled by the largest factor ``s <= 1``
    that fits every component, ``u_i <- s_i u_i``: the direction the law asks for is kept,
    where clipping each component would turn it (Hu and Lin, Control Systems with Actuator
    Saturation, 2001, on scaled versus clipped control). Without plant limits (the ideal model)
    it is Eq. 11 itself, unless ``[controller.params]`` gives them.
    """

    PARAMS: ClassVar[dict] = {
        "along_track_max_mps2": None,
        "along_track_min_mps2": None,
        "lateral_mps2": None,
        "vertical_up_mps2": None,
        "vertical_down_mps2": None,
    }

    def __init__(self, setup: LawSetup) -> None:
        p = _check_params("saturation_aware", setup.params, self.PARAMS)
        given = {k: v for k, v in p.items() if v is not None}
        limits = {**(setup.limits or {}), **given}
        self._limits = None
        if limits:
            missing = sorted(set(self.PARAMS) - set(limits))
            if missing:
                raise LawError(f"law 'saturation_aware': limits missing: {', '.join(missing)}")
            try:
                finite = all(np.all(np.isfinite(np.asarray(v, float))) for v in limits.values())
            except (TypeError, ValueError):
                finite = False
            if not finite:
                raise LawError("law 'saturation_aware': limits must be finite numbers")
            self._limits = limits
        self._law = _paper_law(setup)

    def __call__(self, step: LawInput) -> np.ndarray:
        """Commands of Eq. 11, scaled into the authority."""
        m = step.messages
        u = self._law(m.rho, m.available)
        if self._limits is None:
            return u
        lim = self._limits
        v = step.x[..., N_AXES:]
        t = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)
        up = np.array([0.0, 0.0, 1.0])
        left = np.cross(up, t)
        left /= np.maximum(np.linalg.norm(left, axis=-1, keepdims=True), 1e-9)
        normal = np.cross(t, left)
        comp = np.stack([(u * t).sum(-1), (u * left).sum(-1), (u * normal).sum(-1)], axis=-1)
        # one authority for all, or one per follower (a mixed fleet): (3,) or (N, 3)
        hi = np.stack(
            np.broadcast_arrays(
                lim["along_track_max_mps2"], lim["lateral_mps2"], lim["vertical_up_mps2"]
            ),
            axis=-1,
        ).astype(float)
        lo = np.stack(
            np.broadcast_arrays(
                lim["along_track_min_mps2"],
                -np.asarray(lim["lateral_mps2"]),
                -np.asarray(lim["vertical_down_mps2"]),
            ),
            axis=-1,
        ).astype(float)
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(comp > 0, hi / comp, np.where(comp < 0, lo / comp, np.inf))
        scale = np.minimum(1.0, room.min(axis=-1))
        return u * scale[..., None]


BUILTIN_LAWS: dict[str, Callable[[LawSetup], Law]] = {
    "delay_aware": DelayAwareLaw,
    "delay_unaware": DelayUnawareLaw,
    "predictor": PredictorLaw,
    "saturation_aware": SaturationAwareLaw,
}
ENTRY_POINT_GROUP = "wingman.laws"


def resolve_law(name: str) -> Callable[[LawSetup], Law]:
    """The factory of a law: built-in, registered in ``wingman.laws``, or ``module:factory``.

    Raises
    ------
    LawError
        If the name is none of these, the module cannot be imported, or the attribute is not
        callable.
    """
    if name in BUILTIN_LAWS:
        return BUILTIN_LAWS[name]
    from importlib import import_module
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            try:
                return ep.load()
            except (Exception, SystemExit) as exc:
                raise LawError(f"law {name!r}: entry point cannot be loaded ({exc})") from None
    module, sep, attr = name.partition(":")
    if not sep or not module or not attr:
        raise LawError(
            f"unknown law {name!r}: a built-in ({', '.join(BUILTIN_LAWS)}), a name registered "
            f"in the {ENTRY_POINT_GROUP} entry-point group, or package.module:factory"
        )
    try:
        loaded = import_module(module)
    except (Exception, SystemExit) as exc:  # not found, or its code fails on import
        raise LawError(
            f"law {name!r}: cannot import {module} ({type(exc).__name__}: {exc})"
        ) from None
    factory = getattr(loaded, attr, None)
    if factory is None:
        raise LawError(f"law {name!r}: {module} has no {attr}")
    if not callable(factory):
        raise LawError(f"law {name!r}: {attr} is not callable")
    return factory


def build_law(name: str, setup: LawSetup) -> Law:
    """Build a law and check it is callable; any error is a :class:`LawError` naming it."""
    factory = resolve_law(name)
    try:
        law = factory(setup)
    except LawError:
        raise
    except (Exception, SystemExit) as exc:
        raise LawError(f"law {name!r}: its factory failed: {type(exc).__name__}: {exc}") from None
    if not callable(law):
        raise LawError(f"law {name!r}: the factory must return a callable law(step)")
    return law
