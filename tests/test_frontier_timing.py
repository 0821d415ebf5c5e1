"""The final frontier's real timing (`time_frontier`): every returned point is timed, the
calibration and validation programs count as timed, and the margin against the cost model's
winner's curse times fewer programs without letting a candidate that clearly beats the measured
frontier stay untimed."""

import numpy as np
import pytest

from smoothjax.search._frontier_timing import time_frontier
from smoothjax.search._genetic import genome_key
from smoothjax.search._pareto import frontier_indices


class BiasedModel:
    """A stand-in for `CostModel`: the true time of a candidate (its first gene) times a fixed
    factor per candidate (its second gene) or per group of candidates (`group=True`: its third
    gene), which refits do not change (the residual a linear model keeps)."""

    plain_seconds = 1.0

    def __init__(self, factor, fit=((), ()), group=False):
        self.factor, self.group = factor, group
        self.fit_genomes, self.fit_seconds = list(fit[0]), list(fit[1])

    def seconds(self, genomes):
        genomes = np.asarray(genomes)
        row = 2 if self.group else 1
        return np.array([true_seconds(g) * self.factor[int(g[row, 0])] for g in genomes])

    def refit(self, genomes, seconds):
        return BiasedModel(self.factor, (self.fit_genomes + list(genomes),
                                         self.fit_seconds + list(seconds)),
                           self.group)


def true_seconds(genome):
    return float(genome[0, 0])


def candidates(count, seed):
    """`count` genomes: gene (0, 0) a time in 1..100 (x 1000, integers), gene (1, 0) the
    candidate's number; errors falling with time, with noise."""
    rng = np.random.default_rng(seed)
    times = np.sort(rng.uniform(1.0, 100.0, count))
    genomes = np.zeros((count, 2, 3), np.int64)
    genomes[:, 0, 0] = np.round(times * 1000)
    genomes[:, 1, 0] = np.arange(count)
    errors = 1.0 / genomes[:, 0, 0] * rng.uniform(0.8, 1.2, count)
    return genomes, errors


def timer(log):
    def time_many(batch):
        log.extend(genome_key(g) for g in batch)
        return [true_seconds(g) for g in batch]
    return time_many


def test_exact_model_times_the_frontier_once():
    genomes, errors = candidates(200, 0)
    model = BiasedModel(np.ones(200))
    log = []
    timing = time_frontier(model, genomes, errors, timer(log), step=0.0)
    truth = [true_seconds(g) for g in genomes]
    assert timing.rounds == [len(frontier_indices(truth, errors))]
    assert sorted(timing.frontier(errors, 0.0)) == sorted(frontier_indices(truth, errors))
    assert len(log) == len(set(log)) == timing.rounds[0]


@pytest.mark.parametrize("margin", [0.0, 0.15, 0.3])
def test_frontier_is_measured_and_no_candidate_beats_it_by_the_margin(margin):
    genomes, errors = candidates(300, 1)
    factor = np.random.default_rng(2).uniform(0.7, 1.1, 300)  # underpriced, most of them
    log = []
    timing = time_frontier(BiasedModel(factor), genomes, errors, timer(log), step=0.03,
                           margin=margin, rounds=50)
    front = timing.frontier(errors, 0.03)
    assert all(timing.measured[i] and timing.seconds[i] == true_seconds(genomes[i]) for i in front)
    assert len(log) == len(set(log)) == int(timing.measured.sum())  # nothing timed twice
    assert len(timing.rounds) < 50  # it ended: an untimed candidate, counted (1 + margin) times
    # its prediction, would not be on the frontier of the measured programs
    measured_front = [(timing.seconds[i], errors[i]) for i in front]
    for i in np.flatnonzero(~timing.measured):
        t, e = timing.seconds[i] * (1 + margin), errors[i]
        assert any(tm <= t and em <= e / (1 - 0.03) for tm, em in measured_front)


def test_margin_times_fewer_programs():
    genomes, errors = candidates(300, 3)
    factor = np.random.default_rng(4).uniform(0.7, 1.1, 300)
    counts = {}
    for margin in (0.0, 0.3):
        log = []
        time_frontier(BiasedModel(factor), genomes, errors, timer(log), step=0.03, margin=margin,
                      rounds=50)
        counts[margin] = len(log)
    assert counts[0.3] < counts[0.0]


def test_known_times_start_measured_and_the_model_is_refitted_with_them():
    genomes, errors = candidates(50, 5)
    fit = [genomes[0]], [true_seconds(genomes[0])]
    validation = [genomes[10], genomes[20]], [true_seconds(genomes[10]), true_seconds(genomes[20])]
    log = []
    timing = time_frontier(BiasedModel(np.full(50, 0.5), fit), genomes, errors, timer(log),
                           timed=validation, rounds=0)
    assert list(np.flatnonzero(timing.measured)) == [0, 10, 20]
    assert timing.rounds == [] and log == []
    assert len(timing.model.fit_genomes) == 3
    assert timing.seconds[10] == true_seconds(genomes[10])
    assert timing.seconds[5] == pytest.approx(0.5 * true_seconds(genomes[5]))
    assert all(timing.measured[i] for i in timing.frontier(errors, 0.0))


def test_neighbours_correct_a_group_the_model_underprices():
    """Half the candidates (third gene 1) are priced at half their time: with one neighbour,
    the programs of that group timed in the first round correct the rest of the group (their
    genomes differ from each other on fewer nodes than from the other group's)."""
    genomes, errors = candidates(200, 6)
    genomes = np.concatenate([genomes, np.zeros((200, 1, 3), np.int64)], axis=1)
    genomes[1::2, 2, 0] = 1
    model = BiasedModel(np.array([1.0, 0.5]), group=True)
    counts = {}
    for k in (0, 1):
        log = []
        timing = time_frontier(model, genomes, errors, timer(log), step=0.03, neighbours=k,
                               rounds=50)
        counts[k] = len(log)
        assert all(timing.measured[i] for i in timing.frontier(errors, 0.03))
        if k:
            untimed = np.flatnonzero(~timing.measured)
            truth = np.array([true_seconds(g) for g in genomes[untimed]])
            np.testing.assert_allclose(timing.seconds[untimed], truth, rtol=1e-12)
    assert counts[1] < counts[0]
