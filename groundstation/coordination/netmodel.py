"""Seeded packet-loss and delay models for one directed radio link (sender -> receiver).

Pure: no I/O, no clocks, no global RNG. Every random number is a function of
(seed, sender, receiver, seq, stream) alone, so

- a run repeats exactly with the same seed;
- adding a vehicle adds links but does not change the draws of the existing ones;
- anyone who knows the seed (the receiver, the ground station in lockstep, an offline analysis) can tell
  whether message ``seq`` on a link is lost and how late it is, without talking to anybody.

``seq`` is the sender's message counter (one per control period, counted from 0). Delays are in SIMULATION
seconds. Scheduled outages (mission ``[[network.outages]]``) are ranges of seq on a link where every
message is lost, so they are as predictable as the random losses. Loss models follow
docs/reference/literature.md §3: Bernoulli, and Gilbert-Elliott (two-state Markov chain, loss rate
P = beta / (alpha + beta), mean burst length B = 1 / alpha, alpha = P(bad -> good), beta = P(good -> bad)).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

_MASK64 = (1 << 64) - 1
_TO_UNIT = 2.0**-53

# Independent draws per message: one stream per purpose, so changing the jitter model never moves a loss.
_STREAM_LOSS = 0
_STREAM_TRANSITION = 1
_STREAM_JITTER = 2
_STREAM_INITIAL = 3
_STREAMS = 4
_CHECKPOINT_EVERY = 64


def _mix64(z: int) -> int:
    """SplitMix64 finaliser: a bijective 64-bit mix; consecutive inputs give independent-looking outputs."""
    z = (z + 0x9E3779B97F4A7C15) & _MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return z ^ (z >> 31)


def link_key(seed: int, sender: str, receiver: str) -> int:
    """64-bit key of the directed link's random stream (stable across Python versions and platforms)."""
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise TypeError(f"seed must be an int, got {seed!r}")
    text = f"{seed}\x1f{sender}\x1f{receiver}".encode()
    return int.from_bytes(hashlib.blake2b(text, digest_size=8, person=b"coopsim-link").digest(), "little")


def uniform(key: int, seq: int, stream: int) -> float:
    """Uniform draw in [0, 1) for message ``seq`` of the link with ``key``, purpose ``stream``."""
    return (_mix64(key ^ _mix64(seq * _STREAMS + stream)) >> 11) * _TO_UNIT


def _check_probability(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be a probability in [0, 1], got {value!r}")
    return float(value)


@dataclass(frozen=True)
class NoLoss:
    """Every message arrives."""

    stateful = False

    def loss_probability(self, bad: bool) -> float:
        return 0.0

    @property
    def mean_loss_rate(self) -> float:
        return 0.0


@dataclass(frozen=True)
class BernoulliLoss:
    """Each message is lost independently with probability ``p``."""

    p: float
    stateful = False

    def __post_init__(self) -> None:
        _check_probability("BernoulliLoss.p", self.p)

    def loss_probability(self, bad: bool) -> float:
        return self.p

    @property
    def mean_loss_rate(self) -> float:
        return self.p


@dataclass(frozen=True)
class GilbertElliottLoss:
    """Bursty loss: a good/bad Markov chain stepped once per message, with a loss probability per state.

    ``p_good_to_bad`` is beta and ``p_bad_to_good`` is alpha in docs/reference/literature.md §3. The chain
    starts from its stationary distribution at seq 0, so the loss rate has no start-up transient.
    """

    p_good_to_bad: float
    p_bad_to_good: float
    loss_good: float = 0.0
    loss_bad: float = 1.0
    stateful = True

    def __post_init__(self) -> None:
        _check_probability("GilbertElliottLoss.p_good_to_bad", self.p_good_to_bad)
        _check_probability("GilbertElliottLoss.p_bad_to_good", self.p_bad_to_good)
        _check_probability("GilbertElliottLoss.loss_good", self.loss_good)
        _check_probability("GilbertElliottLoss.loss_bad", self.loss_bad)
        if self.p_good_to_bad + self.p_bad_to_good == 0.0:
            raise ValueError(
                "GilbertElliottLoss: p_good_to_bad and p_bad_to_good are both 0 (the chain never moves); "
                "use BernoulliLoss for a constant loss probability"
            )

    @classmethod
    def from_rate_and_burst(cls, mean_loss_rate: float, mean_burst_length: float) -> GilbertElliottLoss:
        """Simple Gilbert model (no loss in good, all lost in bad) with loss rate P and mean burst length B.

        B = 1 / alpha and P = beta / (alpha + beta) (docs/reference/literature.md §3), so alpha = 1 / B and
        beta = alpha * P / (1 - P).
        """
        _check_probability("mean_loss_rate", mean_loss_rate)
        if mean_loss_rate >= 1.0:
            raise ValueError("mean_loss_rate must be < 1 for a Gilbert-Elliott link (1 is a cut link)")
        if (
            isinstance(mean_burst_length, bool)
            or not isinstance(mean_burst_length, int | float)
            or not (mean_burst_length >= 1.0 and math.isfinite(mean_burst_length))
        ):
            raise ValueError(
                f"mean_burst_length must be a finite number of messages >= 1, got {mean_burst_length!r}"
            )
        alpha = 1.0 / mean_burst_length
        beta = alpha * mean_loss_rate / (1.0 - mean_loss_rate)
        if beta > 1.0:
            raise ValueError(
                f"mean_loss_rate {mean_loss_rate} with mean_burst_length {mean_burst_length} needs "
                f"p_good_to_bad = {beta:.3f} > 1; use longer bursts (mean_burst_length >= "
                f"{mean_loss_rate / (1.0 - mean_loss_rate):.3f}) or a lower loss rate"
            )
        return cls(p_good_to_bad=beta, p_bad_to_good=alpha)

    @property
    def stationary_bad(self) -> float:
        """Long-run fraction of messages sent in the bad state."""
        return self.p_good_to_bad / (self.p_good_to_bad + self.p_bad_to_good)

    @property
    def mean_loss_rate(self) -> float:
        pi_bad = self.stationary_bad
        return (1.0 - pi_bad) * self.loss_good + pi_bad * self.loss_bad

    @property
    def mean_burst_length(self) -> float:
        """Mean stay in the bad state, in messages (= mean loss-burst length if loss_bad 1, loss_good 0)."""
        return math.inf if self.p_bad_to_good == 0.0 else 1.0 / self.p_bad_to_good

    def loss_probability(self, bad: bool) -> float:
        return self.loss_bad if bad else self.loss_good

    def initial_bad(self, u: float) -> bool:
        return u < self.stationary_bad

    def next_bad(self, bad: bool, u: float) -> bool:
        return (u >= self.p_bad_to_good) if bad else (u < self.p_good_to_bad)


LossModel = NoLoss | BernoulliLoss | GilbertElliottLoss


def parse_loss(spec: Mapping[str, Any]) -> LossModel:
    """A loss model from a mission-file table, e.g. ``{kind = "bernoulli", p = 0.3}``.

    Kinds: ``none``; ``bernoulli`` (p); ``gilbert_elliott`` with either (p_good_to_bad, p_bad_to_good
    [, loss_good, loss_bad]) or (mean_loss_rate, mean_burst_length).
    """
    kind = spec.get("kind")
    rest = {k: v for k, v in spec.items() if k != "kind"}
    try:
        if kind == "none" and not rest:
            return NoLoss()
        if kind == "bernoulli":
            return BernoulliLoss(**rest)
        if kind == "gilbert_elliott":
            if set(rest) == {"mean_loss_rate", "mean_burst_length"}:
                return GilbertElliottLoss.from_rate_and_burst(**rest)
            return GilbertElliottLoss(**rest)
    except TypeError as exc:
        raise ValueError(f"loss model {kind!r}: bad fields {sorted(rest)} ({exc})") from None
    raise ValueError(
        f"loss kind {kind!r} with fields {sorted(rest)} is not known; use kind = 'none', 'bernoulli' (p) or "
        "'gilbert_elliott' (p_good_to_bad, p_bad_to_good[, loss_good, loss_bad] or mean_loss_rate, "
        "mean_burst_length)"
    )


@dataclass(frozen=True)
class LinkModel:
    """Loss plus delay of one directed link. Delay = delay_s + jitter_s * U[0, 1), in simulation seconds."""

    loss: LossModel = field(default_factory=NoLoss)
    delay_s: float = 0.0
    jitter_s: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.loss, NoLoss | BernoulliLoss | GilbertElliottLoss):
            raise TypeError(
                f"LinkModel.loss must be NoLoss, BernoulliLoss or GilbertElliottLoss, got {self.loss!r}"
            )
        for name in ("delay_s", "jitter_s"):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not (value >= 0.0 and math.isfinite(value))
            ):
                raise ValueError(
                    f"LinkModel.{name} must be a finite number of sim seconds >= 0, got {value!r}"
                )


@dataclass(frozen=True)
class Fate:
    """What the link does to one message: lost or not, and its delay in simulation seconds."""

    delivered: bool
    delay_s: float


@dataclass(frozen=True)
class LinkCounters:
    sent: int
    delivered: int
    dropped: int


class Link:
    """One directed link's random stream. ``fate(seq)`` is pure; ``transmit(seq)`` also counts."""

    def __init__(
        self,
        seed: int,
        sender: str,
        receiver: str,
        model: LinkModel,
        outages: tuple[tuple[int, int], ...] = (),
    ) -> None:
        self.sender = sender
        self.receiver = receiver
        self.model = model
        self.outages = outages  # (first seq, last seq) ranges, inclusive
        self._key = link_key(seed, sender, receiver)
        # Gilbert-Elliott chain: state of message _chain_seq, advanced forward; a query about an earlier seq
        # (or far ahead of it) restarts from the checkpoint below it (one saved state every _CHECKPOINT_EVERY
        # messages), so any query order gives the same answers at bounded cost.
        self._chain_seq = -1
        self._chain_bad = False
        self._checkpoints: list[bool] = []
        self.sent = 0
        self.delivered = 0
        self.dropped = 0

    def _bad_at(self, seq: int) -> bool:
        loss = self.model.loss
        key = self._key
        if self._chain_seq < 0:
            self._chain_seq = 0
            self._chain_bad = loss.initial_bad(uniform(key, 0, _STREAM_INITIAL))
            self._checkpoints.append(self._chain_bad)
        index = seq // _CHECKPOINT_EVERY
        if index < len(self._checkpoints) and (
            seq < self._chain_seq or index * _CHECKPOINT_EVERY > self._chain_seq
        ):
            self._chain_seq = index * _CHECKPOINT_EVERY
            self._chain_bad = self._checkpoints[index]
        bad = self._chain_bad
        checkpoints = self._checkpoints
        for k in range(self._chain_seq + 1, seq + 1):
            bad = loss.next_bad(bad, uniform(key, k, _STREAM_TRANSITION))
            if k % _CHECKPOINT_EVERY == 0 and k // _CHECKPOINT_EVERY == len(checkpoints):
                checkpoints.append(bad)
        self._chain_seq = seq
        self._chain_bad = bad
        return bad

    def lost(self, seq: int) -> bool:
        """Whether message ``seq`` is lost on this link (pure function of seed, link and seq)."""
        if isinstance(seq, bool) or not isinstance(seq, int) or seq < 0:
            raise ValueError(f"seq must be an int >= 0 (the sender's message counter), got {seq!r}")
        for first, last in self.outages:
            if first <= seq <= last:
                return True
        loss = self.model.loss
        if isinstance(loss, NoLoss):
            return False
        bad = self._bad_at(seq) if loss.stateful else False
        return uniform(self._key, seq, _STREAM_LOSS) < loss.loss_probability(bad)

    def delay_s(self, seq: int) -> float:
        """Delay of message ``seq`` in simulation seconds."""
        m = self.model
        if m.jitter_s == 0.0:
            return m.delay_s
        return m.delay_s + m.jitter_s * uniform(self._key, seq, _STREAM_JITTER)

    def fate(self, seq: int) -> Fate:
        return Fate(delivered=not self.lost(seq), delay_s=self.delay_s(seq))

    def transmit(self, seq: int) -> Fate:
        """The fate of message ``seq``, counted as sent and delivered or dropped."""
        f = self.fate(seq)
        self.sent += 1
        if f.delivered:
            self.delivered += 1
        else:
            self.dropped += 1
        return f

    def counters(self) -> LinkCounters:
        return LinkCounters(self.sent, self.delivered, self.dropped)


class NetModel:
    """All directed links of a mission: one default link model, optional per-link overrides and scheduled
    outages (per (sender, receiver): inclusive seq ranges)."""

    def __init__(
        self,
        seed: int,
        default: LinkModel | None = None,
        links: Mapping[tuple[str, str], LinkModel] | None = None,
        outages: Mapping[tuple[str, str], tuple[tuple[int, int], ...]] | None = None,
    ) -> None:
        link_key(seed, "", "")  # validates the seed type
        self.seed = seed
        self.default = default if default is not None else LinkModel()
        self.overrides = dict(links or {})
        self.outages = dict(outages or {})
        for pair, model in self.overrides.items():
            if not (isinstance(pair, tuple) and len(pair) == 2):
                raise ValueError(f"per-link override keys must be (sender, receiver) pairs, got {pair!r}")
            if not isinstance(model, LinkModel):
                raise TypeError(f"per-link override for {pair} must be a LinkModel, got {model!r}")
        self._links: dict[tuple[str, str], Link] = {}

    def link(self, sender: str, receiver: str) -> Link:
        pair = (sender, receiver)
        link = self._links.get(pair)
        if link is None:
            link = Link(
                self.seed,
                sender,
                receiver,
                self.overrides.get(pair, self.default),
                self.outages.get(pair, ()),
            )
            self._links[pair] = link
        return link

    def counters(self) -> dict[tuple[str, str], LinkCounters]:
        return {pair: link.counters() for pair, link in sorted(self._links.items())}
