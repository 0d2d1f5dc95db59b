"""The leader's broadcast as a follower receives it: a continuous link or a slow, lossy modem.

The paper assumes a continuous, perfect link: a follower knows its reference vehicle's
state at every instant. Acoustic modems are slow and lossy, so :class:`BroadcastLink`
also models a sampled link: the reference's state is sent every ``1 / rate`` s (at
``t_k = k / rate``), arrives ``delay`` s later unless the packet is lost (probability
``packet_loss``, independent per follower and packet, seeded), and the follower holds the
last received value (zero-order hold). Until its first packet arrives a follower has no
broadcast and regulates its path only (the communication flag of
:attr:`symform.sim.guidance.HybridGuidance.law` is 0), as after a communication loss.

The loss pattern of follower ``i`` comes from ``numpy.random.default_rng([seed, i])``, so
it does not depend on how the fleet is split into chunks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from symform._checks import as_int, as_real
from symform.errors import SimulationError

__all__ = ["BroadcastLink", "DenseTrajectory", "CONTINUOUS"]


@dataclass(frozen=True)
class BroadcastLink:
    """How followers receive their reference's state.

    Parameters
    ----------
    rate : float or None
        Packets per second (Hz); ``None`` (default): the paper's continuous link.
    delay : float
        Transport delay of every packet (s), ``>= 0``.
    packet_loss : float
        Probability in ``[0, 1)`` that a packet is lost.
    seed : int
        Seed of the loss pattern.
    """

    rate: float | None = None
    delay: float = 0.0
    packet_loss: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.rate is not None:
            rate = as_real(self.rate, "communication rate (--comm-rate, Hz)", lo=0.0,
                           lo_open=True, error=SimulationError)
            if rate > 1e3:
                raise SimulationError(f"communication rate {rate:g} Hz is above 1000 Hz; "
                                      "omit --comm-rate for the continuous link")
            object.__setattr__(self, "rate", rate)
        object.__setattr__(self, "delay", as_real(
            self.delay, "communication delay (--comm-delay, s)", lo=0.0, error=SimulationError))
        object.__setattr__(self, "packet_loss", as_real(
            self.packet_loss, "packet loss probability (--packet-loss)", lo=0.0, hi=1.0,
            hi_open=True, error=SimulationError))
        object.__setattr__(self, "seed", as_int(self.seed, "link seed", minimum=0,
                                                error=SimulationError))
        if self.rate is None and (self.delay > 0 or self.packet_loss > 0):
            raise SimulationError("a communication delay or packet loss needs a sampled link; "
                                  "give --comm-rate HZ as well")

    @property
    def continuous(self) -> bool:
        """True for the paper's continuous, lossless link."""
        return self.rate is None

    def check(self, duration: float) -> None:
        """Refuse a delay that no packet could outlive within the run."""
        if self.delay >= duration:
            raise SimulationError(
                f"communication delay {self.delay:g} s is not shorter than the run "
                f"({duration:g} s): no packet would arrive; use a smaller --comm-delay"
            )

    def send_times(self, duration: float) -> np.ndarray:
        """Times ``k / rate`` of the packets that arrive within ``[0, duration]``."""
        if self.rate is None:
            return np.zeros(0)
        count = int(np.floor((duration - self.delay) * self.rate + 1e-9)) + 1
        return np.arange(max(count, 0)) / self.rate

    def received(self, follower_ids: np.ndarray, packets: int) -> np.ndarray:
        """``(m, packets)`` bool: which packets each follower receives (seeded per follower)."""
        ids = np.asarray(follower_ids, dtype=np.int64)
        if self.packet_loss == 0.0:
            return np.ones((ids.size, packets), dtype=bool)
        return np.stack([np.random.default_rng([self.seed, int(i)]).random(packets)
                         >= self.packet_loss for i in ids]).reshape(ids.size, packets)

    def to_dict(self) -> dict:
        return {"rate": self.rate, "delay": self.delay, "packet_loss": self.packet_loss,
                "seed": self.seed}


#: The paper's link.
CONTINUOUS = BroadcastLink()


class DenseTrajectory:
    """One vehicle's trajectory as the integrator's dense output (RK45's quartic per step).

    Built from the steps of :class:`scipy.integrate.RK45`: for each step its start ``t0``,
    length ``h``, start state ``y0`` and interpolation matrix ``Q`` restricted to the
    vehicle's states, so ``y(t) = y0 + h Q [x, x^2, x^3, x^4]``, ``x = (t - t0) / h``:
    the same interpolant ``solve_ivp(dense_output=True)`` would give, for one vehicle.
    Its size grows with the steps, never with the fleet.
    """

    def __init__(self, nx: int) -> None:
        self.nx = nx
        self._t0: list[float] = []
        self._h: list[float] = []
        self._y0: list[np.ndarray] = []
        self._Q: list[np.ndarray] = []
        self._frozen: tuple[np.ndarray, ...] | None = None

    def add(self, t0: float, h: float, y0: np.ndarray, Q: np.ndarray) -> None:
        """Append one step (``h > 0``)."""
        self._t0.append(float(t0))
        self._h.append(float(h))
        self._y0.append(np.array(y0, dtype=float))
        self._Q.append(np.array(Q, dtype=float))
        self._frozen = None

    def freeze(self) -> DenseTrajectory:
        """Stack the steps into arrays (done before the trajectory is shipped or read)."""
        if self._frozen is None:
            self._frozen = (np.asarray(self._t0), np.asarray(self._h),
                            np.asarray(self._y0).reshape(-1, self.nx),
                            np.asarray(self._Q).reshape(-1, self.nx, 4))
        return self

    def __getstate__(self):
        self.freeze()
        return {"nx": self.nx, "frozen": self._frozen}

    def __setstate__(self, state) -> None:
        self.nx = state["nx"]
        self._frozen = state["frozen"]
        t0, h, y0, Q = self._frozen
        self._t0, self._h = list(t0), list(h)
        self._y0, self._Q = list(y0), list(Q)

    @property
    def end(self) -> float:
        t0, h = self.freeze()._frozen[:2]
        return float(t0[-1] + h[-1]) if t0.size else 0.0

    def __call__(self, t: float) -> np.ndarray:
        """The state ``(nx,)`` at time ``t`` (clamped to the integrated interval)."""
        t0, h, y0, Q = self.freeze()._frozen
        k = min(max(int(np.searchsorted(t0, t, side="right")) - 1, 0), t0.size - 1)
        x = (t - t0[k]) / h[k]
        return y0[k] + h[k] * (Q[k] @ np.array([x, x * x, x ** 3, x ** 4]))
