"""Logs to header with default options only, on plants of the FSM class that no default was tuned on.

The chain of ``benchmarks/default_chain.py`` (which prints the distribution over ten plants of the class,
the shipped and the prototype logs, and a recipe, in BENCHMARKS.md) as one ``apt-run`` of a
recipe that names its stages and no option on a seeded plant of ``apt_design.sim.fsm_class``, and command by
command on the prototype logs, each judged on the plant that made its logs. The same chain command by command
on another plant of the class (a Bouc-Wen exponent of 2) is the tutorial's (``tests/test_docs.py`` runs it and
judges it the same way); on the shipped logs it is ``tests/test_help_examples.py``'s.
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from default_chain import chain  # noqa: E402

SEEDS = ("recipe:302", "prototype")


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    from concurrent.futures import ProcessPoolExecutor

    root = tmp_path_factory.mktemp("chain")
    with ProcessPoolExecutor(2) as ex:
        return list(ex.map(chain, SEEDS, [root] * len(SEEDS)))


def test_every_step_succeeds_with_default_options(rows):
    bad = [f"seed {r['seed']}: {r['failed']}" for r in rows if "failed" in r]
    assert not bad, "; ".join(bad)


def test_the_feedbacks_keep_3_db_and_30_deg_on_the_true_plant(rows):
    for r in rows:
        for k in ("pi", "mu"):
            m = r[k]
            assert m["stable"] and m["gm_db"] >= 3.0 and abs(m["pm_deg"]) >= 30.0, (r["seed"], k, m)


def test_the_composite_step_overshoots_at_most_5_percent_on_the_true_plant(rows):
    for r in rows:
        assert r["overshoot_pct"] <= 5.0, r


def test_one_loop_has_one_set_of_margins_in_every_command(rows):
    for r in rows:
        ref = r["margins_synth"]
        for k in ("margins_composite", "margins_export")[:2 if "margins_export" in r else 1]:
            assert abs(r[k][0] - ref[0]) <= 0.01 and abs(r[k][1] - ref[1]) <= 0.01, (r["seed"], k, r[k], ref)
