"""near-optimal's final look: the frozen methods on fresh seeds, recorded in docs/data, made once, and its verdicts computed from the data."""

from __future__ import annotations

import copy
import json

import pytest
from conftest import assert_one_line_error

from selfrescue_mj.experiments import near_optimal
from selfrescue_mj.reports.data import load_data
from selfrescue_mj.reports.near_optimal import data_name, final_look, page, readme_lines, results_from_data


@pytest.fixture(scope="module")
def looked(tmp_path_factory):
    """A quick final look on the paper model, and the docs folder it was recorded in."""
    from conftest import run_script

    root = tmp_path_factory.mktemp("final")
    proc = run_script("near_optimal.py", "--final", "--quick", "--env", "paper", "--out", root / "runs", "--docs", root / "docs", "--quiet")
    return proc, root


def final_data(looked) -> tuple[dict, str, list[str]]:
    """The quick look's docs/data (a fresh copy to alter), its final look's study name and columns."""
    data = load_data(looked[1] / "docs")
    name = data_name("paper", final=True)
    return data, name, data[name]["columns"]


@pytest.mark.slow
def test_the_final_look_runs_the_frozen_methods_on_fresh_seeds_and_records_them(looked):
    proc, root = looked
    store = json.loads((root / "docs" / "data" / f"{data_name('paper', final=True)}.json").read_text())
    seeds = sorted({row[store["columns"].index("seed")] for row in store["rows"]})
    methods = sorted({row[store["columns"].index("method")] for row in store["rows"]})
    assert seeds == list(range(near_optimal.FINAL["first_seed"], near_optimal.FINAL["first_seed"] + near_optimal.QUICK["seeds"]))
    assert min(seeds) > near_optimal.FIRST_SEED + max(near_optimal.SEEDS.values())  # none of the development seeds
    assert methods == sorted(near_optimal.FINAL["methods"])
    assert [look["commit"] for look in store["extra"]["earlier_looks"]] == [c for c, _, _ in near_optimal.EARLIER_LOOKS["paper"]]
    text = (root / "docs" / "NEAR_OPTIMAL.md").read_text()
    assert "### The final look: seeds 1000-1001, never used before, evaluated once" in text
    assert "near-optimal --final --env paper" in text
    assert "near_optimal against the goals, on the fresh seeds:" in proc.stdout or "near_optimal:" in proc.stdout


@pytest.mark.slow
def test_each_final_look_lists_its_own_envs_earlier_looks_and_says_where_their_data_are(looked):
    data, name, _ = final_data(looked)
    look = results_from_data(data, final=True)["paper"]
    paper = final_look(look, "paper")
    assert any("4ed3d10" in line for line in paper) and any("(below)" in line for line in paper)
    assert not any("the code that last wrote this data" in line for line in paper)  # a quick look has no readings since
    read_again = "\n".join(final_look({**look, "quick": False}, "paper"))
    assert "(the code that last wrote this data: the readings since the look are below)." in read_again
    assert "Since the final look its data was read again" in read_again
    data[data_name("rover", final=True)] = data.pop(name)  # the same look, recorded as the rover's
    text = page(data)
    rover = text[text.index("## the MuJoCo rover"):]
    assert "tuned on seeds 0-3" in rover and "tuned on seeds 0-19" not in rover and "4ed3d10" not in rover
    assert "The development seeds 100 on (their data are not in docs/data) were looked at" in rover
    assert "*No selfrescue_mj/PitEscape-v1 development-seed data in docs/data" in rover  # not "no data": its final look is above


@pytest.mark.slow
def test_a_second_final_look_or_one_without_docs_is_one_line_and_changes_nothing(looked, script):
    _, root = looked
    path = root / "docs" / "data" / f"{data_name('paper', final=True)}.json"
    before = path.read_bytes()
    again = script("near_optimal.py", "--final", "--quick", "--env", "paper", "--out", root / "runs", "--docs", root / "docs", check=False)
    assert_one_line_error(again, "holds the final look on paper already")
    assert path.read_bytes() == before
    undocumented = script("near_optimal.py", "--final", "--quick", "--env", "paper", "--out", root / "other", check=False)
    assert_one_line_error(undocumented, "--final records its one look in DIR/data: give --docs DIR")
    assert not (root / "other").exists()


@pytest.mark.slow
def test_the_final_looks_verdicts_follow_its_data(looked):
    _, root = looked
    data = load_data(root / "docs")
    name = data_name("paper", final=True)
    missed = final_look(results_from_data(data, final=True)["paper"], "paper")
    assert any(line.startswith("- missed: median escape from the bottom") for line in missed)
    # The same look with every near_optimal run at 1% over minimum time from the bottom: met.
    better = copy.deepcopy(data)
    columns = better[name]["columns"]
    for row in better[name]["rows"]:
        if row[columns.index("method")] == "near_optimal":
            row[columns.index("bottom_ratio")] = 1.01
            row[columns.index("bottom_escaped")] = True
    met = final_look(results_from_data(better, final=True)["paper"], "paper")
    assert "- met: median escape from the bottom 1.010 [1.010, 1.010] x the fastest found (goal 1.05)" in met
    assert met != missed
    # README's line follows the same data.
    lines = [line for line in readme_lines(better) if line]
    assert lines[0].startswith("Beyond the paper, the `near_optimal` preset on 2 seeds of PaperMountainCar-v0 (1000-1001: never used "
                               "before, evaluated once; ")
    assert lines[0].endswith("against its 4 goals (a goal is met only where the far end of its 95% interval is within it):")
    assert "- met: median escape from the bottom 1.010 [1.010, 1.010] x the fastest found (goal 1.05)" in lines
    assert len([line for line in lines if line.startswith("- ")]) == 4  # every goal, the missed ones too
    assert any(line.startswith("- missed: median escape from the bottom") for line in readme_lines(data))


@pytest.mark.slow
def test_the_readme_counts_the_paper_learners_seeds_that_do_not_get_out(looked):
    data, name, columns = final_data(looked)
    paper_rows = [row for row in data[name]["rows"] if row[columns.index("method")] == "heuristic (paper)"]
    for row in paper_rows:
        row[columns.index("bottom_escaped")] = True
    assert "do not get out" not in readme_lines(data)[-1]
    paper_rows[0][columns.index("bottom_escaped")] = False
    assert readme_lines(data)[-1].endswith(f"(1 of {len(paper_rows)} seeds do not get out, censored at the step cap).")


def test_the_success_goal_needs_enough_starts_and_the_rovers_final_look_has_them():
    from selfrescue_mj.core.stats import wilson_interval

    n = near_optimal.starts_to_show(near_optimal.GOALS["success"])
    assert wilson_interval(n, n)[0] >= near_optimal.GOALS["success"] > wilson_interval(n - 1, n - 1)[0]
    assert near_optimal.spec("rover", final=True).starts == n and near_optimal.FINAL["starts"]["rover"] == n
    assert near_optimal.spec("rover").starts == near_optimal.STARTS  # the development seeds keep theirs


@pytest.mark.slow
def test_the_success_goal_is_said_out_of_reach_only_from_too_few_starts(looked):
    data, name, columns = final_data(looked)
    for row in data[name]["rows"]:
        row[columns.index("success_rate")] = 1.0
    few = final_look(results_from_data(data, final=True)["paper"], "paper")
    success = next(line for line in few if line.startswith("- ") and "random starts" in line)
    assert success.startswith("- undecided:") and "so this goal cannot be met here: that takes" in success
    data[name]["extra"]["starts"] = near_optimal.starts_to_show(near_optimal.GOALS["success"])
    enough = final_look(results_from_data(data, final=True)["paper"], "paper")
    success = next(line for line in enough if line.startswith("- ") and "random starts" in line)
    assert success.startswith("- met:") and "cannot be met" not in success
    assert f"success from {data[name]['extra']['starts']} random starts" in "\n".join(enough)


def test_the_page_says_how_to_make_a_final_look_where_there_is_none():
    lines = final_look(None, "rover")
    assert lines[0].startswith("*No final look on selfrescue_mj/PitEscape-v1 yet: `selfrescue-mj near-optimal --final --env rover")
    assert "seeds 1000-1019" in lines[0]
    assert "### The final look" not in page({})
    assert f"from {near_optimal.STARTS} random starts" in page({})  # the plan, where nothing is measured yet


def test_a_seed_that_does_not_get_out_is_censored_in_the_table_and_never_averaged(looked):
    _, root = looked
    data = load_data(root / "docs")
    name = data_name("paper", final=True)
    stuck = copy.deepcopy(data)
    columns = stuck[name]["columns"]
    rows = [row for row in stuck[name]["rows"] if row[columns.index("method")] == "near_optimal"]
    for row in rows:  # every near_optimal seed fails from the bottom, and from one reference start
        cap = 200  # QUICK's step cap
        row[columns.index("bottom_escaped")] = False
        row[columns.index("bottom_steps")] = cap
        row[columns.index("bottom_ratio")] = cap / 103
        row[columns.index("escapes")][0] = False
        row[columns.index("escaped")] = sum(row[columns.index("escapes")])
    lines = final_look(results_from_data(stuck, final=True)["paper"], "paper")
    (table_row,) = [line for line in lines if line.startswith("| near_optimal |")]
    assert f"> 200.0 [> 200.0, > 200.0] (0 of {len(rows)})" in table_row and f"> {cap / 103:.3f} [> " in table_row
    start = lines.index("near_optimal against the goals, on the fresh seeds:")
    verdict = next(line for line in lines[start:] if "median escape from the bottom" in line)
    assert verdict.startswith("- missed:") and f"{len(rows)} of {len(rows)} seeds do not get out, censored at the step cap" in verdict
    free = copy.deepcopy(stuck)  # the same seeds all getting out: nothing censored
    for row in (r for r in free[name]["rows"] if r[columns.index("method")] == "near_optimal"):
        row[columns.index("bottom_escaped")] = True
        row[columns.index("bottom_steps")] = 110
        row[columns.index("bottom_ratio")] = 110 / 103
        row[columns.index("escapes")] = [True] * len(row[columns.index("escapes")])
        row[columns.index("escaped")] = len(row[columns.index("escapes")])
    lines = final_look(results_from_data(free, final=True)["paper"], "paper")
    start = lines.index("near_optimal against the goals, on the fresh seeds:")
    bottom = next(line for line in lines[start:] if "median escape from the bottom" in line)
    assert bottom.startswith("- missed: median escape from the bottom 1.068 [1.068, 1.068]") and "do not get out" not in bottom


def test_the_ratios_are_held_against_the_faster_of_the_two_searches_and_the_page_says_which():
    from conftest import ROOT

    data = load_data(ROOT / "docs")
    check = data["min_time_check_paper"]
    stored = {r[0]: (r[2], r[4]) for r in check["rows"]}  # x0: (the first search's, the second's)
    faster = [(x0, a, b) for x0, (a, b) in stored.items() if b is not None and b < a]
    assert faster  # the committed check finds one faster escape (x0 = -0.5895: 103 against 104)
    tight = results_from_data(data, final=True)["paper"]
    loose = results_from_data({k: v for k, v in data.items() if k != "min_time_check_paper"}, final=True)["paper"]
    assert tight["tightened"] == faster and loose["tightened"] == [] and not loose["checked"]
    i = tight["reference"]["starts"].index(faster[0][0])
    assert tight["reference"]["decisions"][i] == faster[0][2] and loose["reference"]["decisions"][i] == faster[0][1]
    for a, b in zip(tight["records"], loose["records"], strict=True):
        steps = round(b["ratios"][i] * faster[0][1])
        assert a["ratios"][i] == steps / faster[0][2] and a["mean_ratio"] >= b["mean_ratio"]  # a tighter bound, never a kinder ratio
        assert [x for j, x in enumerate(a["ratios"]) if j != i] == [x for j, x in enumerate(b["ratios"]) if j != i]
    text = page(data)
    assert f"on PaperMountainCar-v0 the second's at x0 = {faster[0][0]:.4f} ({faster[0][2]} against {faster[0][1]}), the first's elsewhere" in text
    assert "on PaperMountainCar-v0 the first's, no second search being in docs/data" in page(
        {k: v for k, v in data.items() if k != "min_time_check_paper"})
    same = copy.deepcopy(data)  # a second search that finds nothing faster changes nothing
    for row in same["min_time_check_paper"]["rows"]:
        row[4] = row[2]
    assert "the second finding nothing faster where it ran" in page(same)
    assert results_from_data(same, final=True)["paper"]["records"] == loose["records"]
