"""Seeded loss and delay models: statistics against their definitions, determinism, link independence."""

from __future__ import annotations

import math
import random

import pytest

from groundstation.coordination.netmodel import (
    BernoulliLoss,
    GilbertElliottLoss,
    LinkModel,
    NetModel,
    NoLoss,
    parse_loss,
)

N = 20_000


def _losses(net: NetModel, sender: str, receiver: str, n: int = N) -> list[bool]:
    link = net.link(sender, receiver)
    return [link.lost(k) for k in range(n)]


def _bursts(losses: list[bool]) -> list[int]:
    out, run = [], 0
    for lost in losses:
        if lost:
            run += 1
        elif run:
            out.append(run)
            run = 0
    if run:
        out.append(run)
    return out


@pytest.mark.parametrize("p", [0.05, 0.3])
def test_bernoulli_loss_rate_within_binomial_tolerance(p: float) -> None:
    losses = _losses(NetModel(seed=7, default=LinkModel(BernoulliLoss(p))), "asv1", "asv2")
    rate = sum(losses) / N
    sigma = math.sqrt(p * (1.0 - p) / N)  # binomial standard error: 0.0032 at p = 0.3
    assert abs(rate - p) < 4.0 * sigma


def test_gilbert_elliott_loss_rate_and_mean_burst_length() -> None:
    model = GilbertElliottLoss.from_rate_and_burst(mean_loss_rate=0.2, mean_burst_length=4.0)
    # docs/reference/literature.md §3: B = 1/alpha, P = beta / (alpha + beta)
    assert model.p_bad_to_good == pytest.approx(0.25)
    assert model.p_good_to_bad == pytest.approx(0.0625)
    assert model.mean_loss_rate == pytest.approx(0.2)
    assert model.mean_burst_length == pytest.approx(4.0)

    losses = _losses(NetModel(seed=11, default=LinkModel(model)), "quad1", "asv1")
    rate = sum(losses) / N
    # A two-state chain's samples are correlated: the variance of the mean grows by (1 + lam) / (1 - lam),
    # lam = 1 - alpha - beta (= 0.6875 -> factor 5.4, sigma 0.0066).
    lam = 1.0 - model.p_bad_to_good - model.p_good_to_bad
    sigma_rate = math.sqrt(0.2 * 0.8 / N * (1.0 + lam) / (1.0 - lam))
    assert abs(rate - 0.2) < 4.0 * sigma_rate

    bursts = _bursts(losses)
    mean_burst = sum(bursts) / len(bursts)
    # Bursts are geometric with mean 1/alpha, standard deviation sqrt(1 - alpha)/alpha; ~1000 bursts here.
    alpha = model.p_bad_to_good
    sigma_burst = math.sqrt(1.0 - alpha) / alpha / math.sqrt(len(bursts))
    assert abs(mean_burst - 4.0) < 4.0 * sigma_burst
    # Bernoulli at the same rate has mean burst 1/(1 - 0.2) = 1.25: the chain really is bursty.
    assert mean_burst > 3.0


def test_gilbert_elliott_with_loss_in_both_states_has_the_stationary_rate() -> None:
    model = GilbertElliottLoss(p_good_to_bad=0.05, p_bad_to_good=0.2, loss_good=0.02, loss_bad=0.6)
    expected = 0.8 * 0.02 + 0.2 * 0.6  # pi_bad = 0.05 / 0.25 = 0.2
    assert model.mean_loss_rate == pytest.approx(expected)
    rate = sum(_losses(NetModel(seed=3, default=LinkModel(model)), "a", "b")) / N
    lam = 1.0 - 0.05 - 0.2
    sigma = math.sqrt(expected * (1 - expected) / N * (1 + lam) / (1 - lam))
    assert abs(rate - expected) < 4.0 * sigma


def test_same_seed_same_sequence_other_seed_differs() -> None:
    ge = LinkModel(GilbertElliottLoss.from_rate_and_burst(0.3, 3.0), delay_s=0.1, jitter_s=0.05)
    runs = []
    for seed in (42, 42, 43):
        link = NetModel(seed=seed, default=ge).link("asv1", "asv2")
        runs.append([link.fate(k) for k in range(2000)])
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_links_are_independent_and_unmoved_by_new_vehicles() -> None:
    p = 0.3
    net = NetModel(seed=5, default=LinkModel(BernoulliLoss(p)))
    ab = _losses(net, "a", "b")
    for other in (_losses(net, "b", "a"), _losses(net, "a", "c")):
        # Pearson correlation of two independent Bernoulli sequences: |r| < 4 / sqrt(N) = 0.028.
        both = sum(x and y for x, y in zip(ab, other, strict=True)) / N
        ra, ro = sum(ab) / N, sum(other) / N
        r = (both - ra * ro) / math.sqrt(ra * (1 - ra) * ro * (1 - ro))
        assert abs(r) < 4.0 / math.sqrt(N)

    # A new model with more vehicles, links used in another order: the a -> b draws do not move.
    bigger = NetModel(seed=5, default=LinkModel(BernoulliLoss(p)))
    for v in ("c", "d", "e"):
        _losses(bigger, v, "a", 100)
    assert _losses(bigger, "a", "b") == ab


def test_gilbert_elliott_answer_does_not_depend_on_query_order() -> None:
    model = LinkModel(GilbertElliottLoss.from_rate_and_burst(0.25, 5.0))
    forward = _losses(NetModel(seed=9, default=model), "x", "y", 3000)
    link = NetModel(seed=9, default=model).link("x", "y")
    order = list(range(3000))
    random.Random(1).shuffle(order)
    shuffled = {k: link.lost(k) for k in order}
    assert [shuffled[k] for k in range(3000)] == forward


def test_delay_and_uniform_jitter_in_sim_seconds() -> None:
    link = NetModel(seed=1, default=LinkModel(NoLoss(), delay_s=0.2, jitter_s=0.1)).link("a", "b")
    delays = [link.delay_s(k) for k in range(N)]
    assert min(delays) >= 0.2
    assert max(delays) < 0.3
    # Uniform on [0.2, 0.3): mean 0.25, standard deviation 0.1 / sqrt(12).
    assert abs(sum(delays) / N - 0.25) < 4.0 * 0.1 / math.sqrt(12.0 * N)
    fixed = NetModel(seed=1, default=LinkModel(delay_s=0.15)).link("a", "b")
    assert {fixed.delay_s(k) for k in range(100)} == {0.15}


def test_counters_per_link_count_transmissions_only() -> None:
    net = NetModel(
        seed=2,
        default=LinkModel(BernoulliLoss(0.5)),
        links={("a", "c"): LinkModel(BernoulliLoss(1.0))},
    )
    ab, ac = net.link("a", "b"), net.link("a", "c")
    for k in range(1000):
        ab.fate(k)  # a pure query: not counted
        ab.transmit(k)
        ac.transmit(k)
    c = net.counters()
    assert c[("a", "b")].sent == 1000
    assert c[("a", "b")].delivered + c[("a", "b")].dropped == 1000
    assert c[("a", "b")].dropped == sum(ab.lost(k) for k in range(1000))
    assert (c[("a", "c")].delivered, c[("a", "c")].dropped) == (0, 1000)


def test_bad_parameters_name_the_field() -> None:
    with pytest.raises(ValueError, match="BernoulliLoss.p"):
        BernoulliLoss(1.5)
    with pytest.raises(ValueError, match="mean_burst_length"):
        GilbertElliottLoss.from_rate_and_burst(0.2, 0.5)
    with pytest.raises(ValueError, match="p_good_to_bad"):
        GilbertElliottLoss.from_rate_and_burst(0.9, 1.0)  # would need beta = 9
    with pytest.raises(ValueError, match="jitter_s"):
        LinkModel(jitter_s=-0.1)
    with pytest.raises(ValueError, match="seq"):
        NetModel(seed=0).link("a", "b").lost(-1)
    with pytest.raises(ValueError, match="loss kind"):
        parse_loss({"kind": "radio"})


def test_parse_loss_from_mission_tables() -> None:
    assert parse_loss({"kind": "none"}) == NoLoss()
    assert parse_loss({"kind": "bernoulli", "p": 0.3}) == BernoulliLoss(0.3)
    ge = parse_loss({"kind": "gilbert_elliott", "mean_loss_rate": 0.1, "mean_burst_length": 2.0})
    assert isinstance(ge, GilbertElliottLoss)
    assert ge.mean_loss_rate == pytest.approx(0.1)
    explicit = parse_loss({"kind": "gilbert_elliott", "p_good_to_bad": 0.1, "p_bad_to_good": 0.5})
    assert explicit == GilbertElliottLoss(0.1, 0.5)
