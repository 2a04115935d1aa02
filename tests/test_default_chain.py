"""Logs to header with default options only, on plants of the FSM class that no default was tuned on.

The chain of ``benchmarks/default_chain.py`` (which prints the distribution over ten other plants of the
class, the shipped and the prototype logs, and a recipe, in BENCHMARKS.md): for each of the ten plants of
``conftest.CLASS_SEEDS`` (``make test-class``; ``make test`` runs one of them, ``conftest.FAST_SEEDS``) its
generated commissioning logs, then ``apt-identify fsm`` → ``apt-synth pi`` →
``apt-synth mu`` → ``apt-synth composite`` → ``apt-export`` (law, and μ with ``--model``), none with an option,
each through its console entry point; (``make test-class``) the same command by command on the prototype logs and as one
``apt-run`` of a recipe that names its stages and no option on another plant. Each chain is judged on the plant
that made its logs. On the shipped logs the chain is ``tests/test_help_examples.py``'s; on a plant with a
Bouc-Wen exponent of 2, command by command as a user types it, the tutorial's (``tests/test_docs.py``).
"""

import pytest
from conftest import CHAIN_EXTRA, CLASS_SEEDS, FULL, class_seeds

pytestmark = pytest.mark.class_plants


@pytest.fixture(scope="module")
def rows(class_chains):
    return list(class_chains[0].values())


def test_every_plant_of_the_class_and_the_extra_chains_ran(rows):
    assert len(CLASS_SEEDS) >= 10 and set(class_seeds()) <= set(CLASS_SEEDS)
    assert [r["seed"] for r in rows] == [*class_seeds(), *CHAIN_EXTRA]
    assert not FULL or "recipe:302" in CHAIN_EXTRA


def test_every_step_succeeds_with_default_options(rows):
    bad = [f"seed {r['seed']}: {r['failed']}" for r in rows if "failed" in r]
    assert not bad, "; ".join(bad)


def _ran(rows):
    return [r for r in rows if "failed" not in r]


def test_the_feedbacks_keep_3_db_and_30_deg_on_the_true_plant(rows):
    bad = [(r["seed"], k, r[k]) for r in _ran(rows) for k in ("pi", "mu")
           if not (r[k]["stable"] and r[k]["gm_db"] >= 3.0 and abs(r[k]["pm_deg"]) >= 30.0)]
    assert not bad


def test_the_composite_step_overshoots_at_most_5_percent_on_the_true_plant(rows):
    bad = [(r["seed"], r["overshoot_pct"]) for r in _ran(rows) if r["overshoot_pct"] > 5.0]
    assert not bad


def test_one_loop_has_one_set_of_margins_in_every_command(rows):
    bad = []
    for r in _ran(rows):
        ref = r["margins_synth"]
        for k in ("margins_composite", "margins_export")[:2 if "margins_export" in r else 1]:
            if not (abs(r[k][0] - ref[0]) <= 0.01 and abs(r[k][1] - ref[1]) <= 0.01):
                bad.append((r["seed"], k, r[k], ref))
    assert not bad
