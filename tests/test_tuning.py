"""The search (CMA-ES over the unit cube), its journal, and a whole tuning: determinism,
resume after an interruption, the held-out verdict (short runs on the analytic plant)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from ddwmr_twin.controllers.tunables import Tunable, TuningSpace
from ddwmr_twin.errors import JournalError
from ddwmr_twin.sim.scenario import load_scenario
from ddwmr_twin.studies.sample import spec_for
from ddwmr_twin.tuning import tune as tune_mod
from ddwmr_twin.tuning.evaluate import Evaluation
from ddwmr_twin.tuning.journal import TuneJournal, tune_header
from ddwmr_twin.tuning.objective import Objective
from ddwmr_twin.tuning.search import SearchSettings, search
from ddwmr_twin.tuning.tune import TuneSettings, holdout_seed, tune, verdict

SHORT = """name = "short"
duration_s = 2.0
[initial_pose]
x_m = 0.3
y_m = 0.0
theta_rad = 0.8
[reference]
type = "eight"
center_m = [0.5, 0.3]
amplitude_m = [0.7, 0.7]
period_s = 30.0
"""

# ------------------------------------------------------------------------------ search

SPACE = TuningSpace((Tunable(key="a", initial=1.0, low=0.01, high=100.0),
                     Tunable(key="b", initial=-5.0, low=-500.0, high=-0.5)))
OPTIMUM = (7.0, -40.0)


def _ev(values: tuple[float, ...]) -> Evaluation:
    """A made-up evaluation: (RRMSE X + Y)/2 is the squared log-distance to OPTIMUM."""
    d = sum(np.log(abs(v) / abs(o)) ** 2 for v, o in zip(values, OPTIMUM, strict=True))
    fig = {"stable": True, "rrmse_x": float(d), "rrmse_y": float(d)}
    return Evaluation(values=tuple(values), nominal=fig, samples=(fig,), wall_time_s=1.0)


def _search(seed: int = 0, **kw):
    settings = SearchSettings(seed=seed, popsize=6, **kw)
    obj = Objective("rrmse")
    return search(SPACE, settings=settings, start=_ev(SPACE.initial()),
                  objective=lambda e: obj.aggregate(e.samples), evaluate=_ev,
                  infeasible=lambda v: None, elapsed_s=lambda: 0.0, mean_eval_s=lambda: 1.0)


def test_search_finds_the_minimum_and_is_reproducible() -> None:
    a = _search(generations=40)
    assert a.best_objective < 1e-3 < a.start_objective
    assert a.best.values == pytest.approx(OPTIMUM, rel=0.05)
    b = _search(generations=40)
    assert a.history == b.history                       # same seed: the same candidates
    assert a.stopped.startswith("converged: tolx") and a.generations < 40
    three = _search(generations=3)
    assert three.stopped == "generations" and three.generations == 3
    assert _search(seed=1, generations=3).history != three.history


def test_search_stops_at_the_budget_and_redraws_infeasible_candidates() -> None:
    clock = iter(range(1000))
    obj = Objective("rrmse")
    r = search(SPACE, settings=SearchSettings(seed=0, popsize=4, budget_s=10.0),
               start=_ev(SPACE.initial()), objective=lambda e: obj.aggregate(e.samples),
               evaluate=_ev, infeasible=lambda v: "too fast" if v[0] > 3.0 else None,
               elapsed_s=lambda: float(next(clock)), mean_eval_s=lambda: 1.0,
               reserve_s=lambda per: 2.0 * per)
    # the k-th check sees elapsed k s: a generation (4 x 1 s) and the reserve (2 s) fit in
    # the 10 s while k + 6 <= 10, so generations 1..5 run and the 6th check stops
    assert r.stopped == "budget" and r.generations == 5
    assert all(h["values"][0] <= 3.0 for h in r.history if h["infeasible"] is None)


# ----------------------------------------------------------------------------- journal


def _record(values, objective_x: float) -> dict:
    fig = {"stable": True, "rrmse_x": objective_x, "rrmse_y": objective_x}
    return Evaluation(values=values, nominal=fig, samples=(fig,), wall_time_s=0.5).record(
        kind="candidate", which=None, elapsed_s=3.25)


def test_journal_resumes_its_records_and_refuses_another_tuning(tmp_path: Path) -> None:
    path = tmp_path / "t.tune.jsonl"
    head = tune_header(scenario="eight", seed=3, tunables=[["a", 1.0]])
    jr = TuneJournal.open(path, head, resume=False)
    jr.append(_record((1.0, -5.0), 0.1 + 0.2))
    jr.append(_record((2.5, -6.0), 7.0))
    jr.close()
    with path.open("ab") as fh:                 # a last line cut short by a kill
        fh.write(b'{"kind": "candi')
    jr = TuneJournal.open(path, head, resume=True)
    assert set(jr.candidates) == {(1.0, -5.0), (2.5, -6.0)}
    assert jr.candidates[(1.0, -5.0)]["samples"][0]["rrmse_x"] == 0.1 + 0.2   # bit for bit
    assert jr.elapsed_s == 3.25
    jr.close()
    assert path.read_bytes().endswith(b"\n")    # the cut line is gone
    with pytest.raises(JournalError, match="seed 3 there, 4 here"):
        TuneJournal.open(path, {**head, "seed": 4}, resume=True)
    with pytest.raises(JournalError, match="add --resume"):
        TuneJournal.open(path, head, resume=False)
    with pytest.raises(JournalError, match="nothing to resume"):
        TuneJournal.open(tmp_path / "none.jsonl", head, resume=True)


# ------------------------------------------------------------------------ a whole tuning


def _settings(**kw) -> TuneSettings:
    sc = load_scenario(kw.pop("path"))
    base = dict(spec=spec_for(sc, samples=2, seed=5), objective=Objective("rrmse"),
                search=SearchSettings(seed=5, popsize=3, generations=1), holdout_samples=2,
                plant="analytic", tune=("inner_poles",))
    base.update(kw)
    return sc, TuneSettings(**base)


def _strip(r) -> dict:
    """A result's content without the wall times."""
    hist = r.found.history
    return {"values": r.found.best.values, "history": hist, "validation": r.validation,
            "accepted": r.accepted, "reasons": r.reasons}


@pytest.fixture()
def short(tmp_path: Path) -> Path:
    p = tmp_path / "short.toml"
    p.write_text(SHORT, encoding="utf-8")
    return p


def test_tuning_is_deterministic_and_resumes_to_the_same_gains(
        short: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    sc, st = _settings(path=short)
    first = tune(sc, st, out=tmp_path / "a.toml")
    assert first.found.evaluations == 4 and first.validation   # start + 3, then validated
    # another tuning of the same inputs, interrupted at its 3rd evaluation and resumed from
    # its journal: the very result of the first, bit for bit
    real, calls = tune_mod.evaluate, []

    def flaky(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(tune_mod, "evaluate", flaky)
    with pytest.raises(KeyboardInterrupt):
        tune(sc, st, out=tmp_path / "c.toml")
    journal = tmp_path / "c.toml.tune.jsonl"
    assert len(journal.read_text(encoding="utf-8").splitlines()) == 1 + 2
    monkeypatch.setattr(tune_mod, "evaluate", real)
    resumed = tune(sc, st, out=tmp_path / "c.toml", resume=True)
    assert _strip(resumed) == _strip(first)
    # a resume with other settings is another tuning
    with pytest.raises(JournalError, match="belongs to another tuning"):
        tune(sc, dataclasses.replace(st, objective=Objective("rmse")),
             out=tmp_path / "c.toml", resume=True)


def test_held_out_samples_are_drawn_with_another_seed(short: Path) -> None:
    _, st = _settings(path=short)
    held = st.held_out
    assert held.seed == holdout_seed(5) != 5 and held.samples == 2
    tuning = [st.spec.factors(k) for k in range(2)]
    assert all(held.factors(k) not in tuning for k in range(2))
    with pytest.raises(Exception, match="must differ"):
        _ = dataclasses.replace(st, holdout_seed=5).held_out


def _summary(objective: float, unstable: list[int]) -> dict:
    return {"objective": objective, "unstable_samples": unstable}


def test_verdict_refuses_worse_or_destabilising_gains() -> None:
    ok_rows = [{"sample": 0, "inner_loop": {"spectral_radius": 0.95}}]
    good = {"start": {"summary": _summary(7.0, [])},
            "tuned": {"summary": _summary(6.0, []), "per_sample": ok_rows}}
    assert verdict(good, improved=True) == []
    worse = json.loads(json.dumps(good))
    worse["tuned"]["summary"]["objective"] = 7.0
    assert "not better" in verdict(worse, improved=True)[0]
    unstable = json.loads(json.dumps(good))
    unstable["tuned"]["summary"]["unstable_samples"] = [4]
    assert "4 are not stable" in verdict(unstable, improved=True)[0]
    radius = json.loads(json.dumps(good))
    radius["tuned"]["per_sample"] = [{"sample": 3, "inner_loop": {"spectral_radius": 1.0}}]
    assert "unstable on held-out samples 3" in verdict(radius, improved=True)[0]
    assert "no gains better" in verdict({}, improved=False)[0]


def test_a_tuning_that_finds_nothing_better_is_refused(short: Path, tmp_path: Path) -> None:
    sc, st = _settings(path=short, search=SearchSettings(seed=5, generations=0))
    r = tune(sc, st, out=tmp_path / "n.toml")
    assert not r.accepted and r.tuned_scenario is sc and not r.validation
