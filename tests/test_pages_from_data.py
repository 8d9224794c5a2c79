"""RESULTS.md from docs/data: each finding's sentence follows the data (altered data flip it), censored values stay censored, and the quick pipeline's page regenerates from its data byte for byte."""

from __future__ import annotations

import copy
import hashlib
import re
import shutil

import numpy as np
import pytest

from selfrescue_mj.envs import PAPER_ENV_ID, ROVER_ENV_ID
from selfrescue_mj.reports.data import load_data, rows_of, study, write_study
from selfrescue_mj.reports.results import page

SEEDS = 20


def run(reward: str, seed: int, first: int | None, escaped: bool = True, steps: int = 120, **options) -> dict:
    """One run's row as the sweep engine types it."""
    row = {"env_id": PAPER_ENV_ID, "reward": reward, "learner": "q_learning", "bins_x": 20, "bins_v": 20, "episodes": 300, "alpha": 0.5,
           "gamma": 0.95, "epsilon": 0.1, "q_init": 0.0, "max_steps": 1000, "seed": seed, "starts": 100, "first_escape": first,
           "escapes": 1, "trials": 300, "steps": 30000, "bottom_escaped": int(escaped), "bottom_steps": steps if escaped else 1000,
           "success_rate": 1.0, "mean_steps": 120.0, "median_steps": 120.0, "cpu_seconds": 0.1}
    return {**row, **options}


def claim(heuristic_first=1, standard_first=20) -> dict:
    rows = [run(reward, s, first) for s in range(SEEDS) for reward, first in
            (("heuristic", heuristic_first), ("heuristic_geq", heuristic_first), ("standard", standard_first + s % 5))]
    return study(rows, command="test", description="claim")


def credit(strict_escapes=True) -> dict:
    rows = [run("heuristic", s, 1, escaped=strict_escapes or s < 3, steps=119, gamma=0.0) for s in range(SEEDS)]
    rows += [run("heuristic_geq", s, 1, steps=200, gamma=0.0) for s in range(SEEDS)]
    return study(rows, command="test", description="credit")


def minimum() -> dict:
    data = study([], command="test", description="minimum")
    data["extra"] = {"steps": 103, "how": "breadth-first search", "rocking": 119, "dt": None, "curves": {}}
    return data


def matched(energy_steps, stuck: int = 0) -> dict:
    """The matched budget's runs; the first ``stuck`` energy seeds never get out from the bottom."""
    rows = [run("energy", 100 + s, 1, escaped=s >= stuck, steps=energy_steps[s % len(energy_steps)], episodes=6000) for s in range(SEEDS)]
    rows += [run(r, 100 + s, 1, steps=150, episodes=6000) for s in range(SEEDS) for r in ("heuristic", "heuristic_geq")]
    return study(rows, command="test", description="matched")


@pytest.mark.slow
def test_the_claim_is_stated_as_agreeing_only_when_its_test_holds():
    text = page({"claim_paper": claim()})
    assert "**Agrees with the paper under the strict" in text
    assert "p <= 1/20,001" in text  # at the permutation floor: a bound
    flipped = page({"claim_paper": claim(heuristic_first=80, standard_first=1)})  # the standard reward wins
    assert "**Agrees with the paper" not in flipped and "**Not shown under the strict" in flipped


def test_a_median_on_runs_that_never_escaped_is_written_censored():
    data = claim()
    data = study([{**r, "first_escape": None} if r["reward"] == "standard" else r for r in rows_of(data)], command="test")
    assert "| standard | > 300 [> 300, > 300] | 0 of 20 |" in page({"claim_paper": data})


@pytest.mark.slow
def test_gamma_zero_says_the_reward_writes_the_answer_in_only_when_it_does():
    text = page({"credit_paper": credit(), "minimum_paper": minimum()})
    assert "The reward writes the answer in" in text and "20 of 20 seeds exactly as many" in text
    geq = text.split("**Gamma 0, \">= 0\"")[1]
    assert "needs no credit assignment" in geq and "is not rocking itself" in geq  # gets out, but not by rocking
    flipped = page({"credit_paper": credit(strict_escapes=False), "minimum_paper": minimum()})
    strict = flipped.split("**Gamma 0, strict")[1].split("**Gamma 0")[0]
    assert "writes the answer in" not in strict and "needs credit assignment" in strict


def test_the_rovers_gamma_ablation_says_what_its_runs_show_without_the_paper_models_one_step_argument():
    def rover_credit(steps: int) -> dict:
        rows = [run(r, s, 1, steps=steps, gamma=g, env_id=ROVER_ENV_ID, episodes=200) for s in range(SEEDS)
                for r in ("heuristic", "heuristic_geq") for g in (0.0, 0.5)]
        return study(rows, command="test", description="credit")

    rocking = minimum()
    rocking["extra"].update(rocking=138, steps=104, how="bang-bang: push left first, reverse at decisions [35]",
                            curves={"fastest escape found": {"t": [0, 1], "x": [-0.52, -0.53], "v": [0.0, -0.001]}})

    def section(steps: int) -> str:
        text = page({"credit_rover": rover_credit(steps), "minimum_rover": rocking})
        return text.split("## Credit assignment")[1].split("\n## ")[0]

    rocks = section(138)
    assert "No gamma-ablation (paper) data" in rocks and "states of the box" not in rocks  # equation (1)'s analysis is not the rover's
    assert "20 of 20 greedy policies take exactly rocking's 138 decisions from the bottom: with no credit assignment the reward" in rocks
    assert "What the reward leads to is not rocking itself (0 of 20 greedy policies take exactly" in section(150)
    summary = page({"credit_rover": rover_credit(138)}).split("| finding on the MuJoCo rover")[1]
    assert "| with gamma 0, every seed escapes in trial 1 (no credit assignment needed) (gamma ablation) | yes | yes |" in summary


def test_fewer_greedy_escapes_at_the_papers_gamma_are_counted_only_where_there_are_fewer():
    worse = study([{**r, "bottom_escaped": 0, "bottom_steps": 1000} if r["reward"] == "heuristic_geq" and r["seed"] < 6 else r
                   for r in rows_of(claim())], command="test")
    text = page({"credit_paper": credit(), "claim_paper": worse})
    assert ('fewer greedy policies get out at gamma 0.95 than at 0: 20 of 20 at gamma 0, 14 of 20 at gamma 0.95 (counts; no test '
            "is made of them)") in text
    assert "fewer greedy policies get out" not in page({"credit_paper": credit(), "claim_paper": claim()})


def test_which_way_each_models_fastest_escape_pushes_first_is_read_from_its_curve():
    def fastest(first_v: float, how: str) -> dict:
        data = minimum()
        data["extra"].update(how=how, curves={"fastest escape found": {"t": [0, 1, 2], "x": [-0.52, -0.52, -0.51], "v": [0.0, first_v, 0.002]}})
        return data

    def words(rover_first_v: float) -> str:
        return page({"minimum_paper": fastest(0.001, "breadth-first search"),
                     "minimum_rover": fastest(rover_first_v, "bang-bang: push left first, reverse at decisions [35]")})

    assert "pushes left first, equation (1)'s right: the fastest escapes found on the two models part already at the first decision" in words(-0.001)
    assert "pushes right first, equation (1)'s right." in words(0.001)


@pytest.mark.slow
def test_the_matched_goal_is_met_only_when_the_whole_interval_is_within_it():
    met = page({"matched_paper": matched([105, 106, 107]), "minimum_paper": minimum()})
    assert "| energy (the preset) | 106 [" in met and "| met |" in met
    crossing = page({"matched_paper": matched([104, 106, 112]), "minimum_paper": minimum()})  # the interval crosses 1.05
    assert "| undecided |" in crossing.split("energy (the preset)")[1].split("\n")[0]


@pytest.mark.slow
def test_a_matched_policy_that_never_gets_out_is_censored_and_not_met():
    def energy_line(stuck: int) -> str:
        text = page({"matched_paper": matched([105, 106, 107], stuck=stuck), "minimum_paper": minimum()})
        return text.split("| energy (the preset) |")[1].split("\n")[0]

    # 2 of 20 seeds stuck: the median and its interval still observed, so the goal on the median is judged as
    # NEAR_OPTIMAL.md judges it, the stuck seeds counted beside it.
    few = energy_line(2)
    assert "| 1.029 [1.024, 1.039] | met | 18 of 20 |" in few
    half = energy_line(12)  # 12 of 20: the median only a lower bound, its interval crossing the goal
    assert "| > 9.709 [1.034, > 9.709] | undecided | 8 of 20 |" in half
    most = energy_line(16)  # 16 of 20: the whole interval a lower bound past the goal
    assert "| > 9.709 [> 9.709, > 9.709] | missed | 4 of 20 |" in most


@pytest.mark.slow
def test_the_matched_sentence_follows_its_test():
    faster = page({"matched_paper": matched([105, 106, 107]), "minimum_paper": minimum()})
    assert "the preset's energy reward settles faster" in faster and "reward and tuning are not separated" in faster
    slower = page({"matched_paper": matched([150, 151, 149]), "minimum_paper": minimum()})
    assert "is not shown to settle faster" in slower


def test_sections_without_data_say_so_and_quote_nothing():
    text = page({"claim_paper": claim()})
    assert "No Fig. 3 (rover) data in docs/data" in text and "PitEscape-v0" not in text
    assert "The rover (PitEscape-v1) has no minimum-time data" in text


@pytest.mark.slow
@pytest.mark.subprocess
def test_the_committed_pages_figures_and_readme_table_regenerate_from_the_committed_data_byte_for_byte(tmp_path):
    from conftest import ROOT, run_script

    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")

    def sums():
        files = [p for p in (tmp_path / "docs").rglob("*") if p.is_file()] + [tmp_path / "README.md"]
        return {p.relative_to(tmp_path): hashlib.sha256(p.read_bytes()).hexdigest() for p in files}

    before = sums()
    for name in ("RESULTS.md", "NEAR_OPTIMAL.md"):  # the pages written from data, and every figure they show
        text = (tmp_path / "docs" / name).read_text()
        for stem in set(re.findall(r"figures/([\w-]+)\.png", text)):
            for fmt in ("png", "svg"):
                (tmp_path / "docs" / "figures" / f"{stem}.{fmt}").unlink()
        (tmp_path / "docs" / name).unlink()
    readme = (tmp_path / "README.md").read_text()
    (tmp_path / "README.md").write_text(readme.replace("20 of 20", "0 of 20"))  # the table is written, not kept
    out = run_script("reproduce.py", "--from-data", "--docs", tmp_path / "docs")
    assert "README.md" in out.stdout
    assert sums() == before


def test_the_second_search_says_it_found_something_faster_only_when_it_did():
    budget = {"switches": [1, 2], "restarts": 1, "iterations": 3, "samples": 8, "elite": 0.2}

    def found(steps):
        rows = [{"x0": -0.5236, "rocking": 119, "reference": 103, "reference_how": "breadth-first", "cross_entropy": steps, "first": "right",
                 "switches": [16, 52]}]
        return {"min_time_check_paper": study(rows, command="test", columns=tuple(rows[0]), envs=[PAPER_ENV_ID], extra={"budget": budget})}

    assert "finds nothing faster than the reference from any of the 1 starts" in page(found(103))
    assert "finds a faster escape than the reference from 1 of 1 starts (x0 = -0.5236: 101 against 103)" in page(found(101))


def test_load_data_leaves_out_other_pages_files(tmp_path):
    write_study(tmp_path, "claim_paper", claim())
    (tmp_path / "data" / "controller.json").write_text('{"soak": [1, 2]}')
    assert set(load_data(tmp_path)) == {"claim_paper"}


def test_near_optimal_calls_a_goal_met_only_when_its_interval_is_within_it():
    from selfrescue_mj.experiments import near_optimal

    def result(bottom):
        def ci(values):
            return tuple((v, False) for v in values)

        summary = {"method": "near_optimal", "runs": 10, "first_escape": ci((1.0, 1.0, 1.0)), "first_in_trial_1": 10,
                   "bottom_ratio": ci(bottom), "bottom_escaped": 10, "success_at_goal": 10, "success_min": 1.0, "starts": 100,
                   "success_low": 0.963, "success_below": 0, "mean_ratio": ci((1.2, 1.1, 1.3)), "capped_seeds": 0}
        return {"summaries": [summary]}

    crossing = near_optimal.verdicts(result((1.048, 1.019, 1.058)))  # the rover's v1 figure the referee quoted
    assert crossing[1].startswith("undecided: median escape from the bottom 1.048")
    assert near_optimal.verdicts(result((1.02, 1.015, 1.029)))[1].startswith("met:")
    assert near_optimal.verdicts(result((1.2, 1.1, 1.3)))[1].startswith("missed:")
    # Every seed out from 100 of 100 random starts: each seed's interval still reaches below 99%, so the goal is undecided.
    assert near_optimal.verdicts(result((1.02, 1.015, 1.029)))[2].startswith("undecided: 10 of 10 seeds at 99% or more from the 100 random")


def test_the_success_goal_is_met_only_when_every_seeds_wilson_interval_is_at_it_and_missed_when_one_is_below():
    from selfrescue_mj.experiments import near_optimal

    def verdict(rates, starts):
        records = [{"success_rate": r, "first_escape": 1, "trials": 10, "bottom_escaped": True, "bottom_ratio": 1.0, "bottom_steps": 100,
                    "mean_ratio": 1.0, "escaped": 21, "reference_starts": 21, "steps": 1, "cpu_seconds": 1.0, "engine": "compiled"}
                   for r in rates]
        return near_optimal.success_verdict(near_optimal.summarise("near_optimal", records, np.random.default_rng(0), starts))

    assert verdict([1.0, 1.0], 100) == "undecided"  # 100 of 100: Wilson's lower end 0.963
    assert verdict([1.0, 1.0], 400) == "met"  # 400 of 400: 0.9905
    assert verdict([1.0, 0.9], 100) == "missed"  # 90 of 100: wholly below 0.99


def rover_runs(strict_first=1, geq_escapes=False, standard_first=37) -> list[dict]:
    """Fig. 3-style rover runs: 20 seeds of each reward, 200 trials."""
    from selfrescue_mj.envs import ROVER_ENV_ID

    rows = []
    for s in range(SEEDS):
        rows.append(run("heuristic", s, strict_first + (s % 2 if strict_first > 1 else 0), steps=144, env_id=ROVER_ENV_ID, episodes=200))
        rows.append(run("heuristic_geq", s, 1 + s % 2, escaped=geq_escapes or s > 2, steps=268, env_id=ROVER_ENV_ID, episodes=200))
        rows.append(run("standard", s, standard_first + s % 7, escaped=s % 2 == 0, steps=800, env_id=ROVER_ENV_ID, episodes=200))
    return rows


def rover_findings(text: str) -> dict[str, tuple[str, str]]:
    table = text.split("| finding on the MuJoCo rover (PitEscape-v1) |")[1].split("\n\n")[0]
    return {cells[1].strip(): (cells[2].strip(), cells[3].strip()) for cells in (line.split("|") for line in table.splitlines()[2:])}


def test_the_rovers_findings_under_each_reading_follow_its_data():
    found = rover_findings(page({"fig3_rover": study(rover_runs(), command="test", description="Fig. 3")}))
    assert found["every seed's first escape in trial 1 (Fig. 3 runs)"] == ("yes", "no")
    assert found["fewer trials to the first escape than the standard reward, the 95% intervals apart (Fig. 3 runs)"] == ("yes", "yes")
    assert found["every greedy policy gets out from the bottom (Fig. 3 runs)"] == ("yes", "no")
    flipped = rover_findings(page({"fig3_rover": study(rover_runs(strict_first=36, geq_escapes=True, standard_first=30), command="test",
                                                       description="Fig. 3")}))
    assert flipped["every seed's first escape in trial 1 (Fig. 3 runs)"] == ("no", "no")
    assert flipped["fewer trials to the first escape than the standard reward, the 95% intervals apart (Fig. 3 runs)"] == ("no", "yes")
    assert flipped["every greedy policy gets out from the bottom (Fig. 3 runs)"] == ("yes", "yes")
    assert "finding on the MuJoCo rover" not in page({"claim_paper": claim()})  # no rover data, no rover table


def test_the_learners_budget_sentence_says_what_the_rows_were_given():
    from selfrescue_mj.reports.learners_data import budget_words

    tabular = [run("heuristic", s, 1, episodes=200) for s in range(2)]
    deep = [run("standard", s, 1, learner="dqn", timesteps=0) for s in range(2)] + [run("standard", 0, 1, learner="ppo", timesteps=5000)]
    assert budget_words(tabular + deep) == ("The tabular methods train for 200 trials of at most 1,000 decisions each; the deep learners "
                                            "for a budget of env steps: DQN 120,000; PPO 5,000.")
    assert budget_words([{**r, "max_steps": 500} for r in tabular]) == "The tabular methods train for 200 trials of at most 500 decisions each."
    from selfrescue_mj.envs import PAPER_CONTINUOUS_ID

    throttle = [run("continuous", 0, None, learner=learner, env_id=PAPER_CONTINUOUS_ID, timesteps=steps)
                for learner, steps in (("sac", 50_000), ("td3", 50_000), ("td3", 300_000))]
    assert budget_words(throttle[:2]).endswith("SAC 50,000; TD3 50,000 (17% of the RL Zoo's 300,000).")  # a budget cut below the Zoo's says so
    assert budget_words(throttle[::2]).endswith("SAC 50,000; TD3 300,000.")


def test_the_readmes_rover_lines_say_the_intervals_are_apart_only_when_they_are():
    from selfrescue_mj.reports.results import readme_block

    def rover(standard_first: int) -> dict:
        rows = [run(r, s, first, env_id=ROVER_ENV_ID, episodes=200) for s in range(SEEDS)
                for r, first in (("heuristic", 1), ("heuristic_geq", 1 + s % 3), ("standard", standard_first + (s % 5 if standard_first > 1 else 0)))]
        return study(rows, command="test", description="fig3")

    apart = "\n".join(readme_block({"claim_paper": claim(), "fig3_rover": rover(30)}))
    assert "On the MuJoCo rover (PitEscape-v1), Fig. 3's runs: each reward trained for 200 trials on each of 20 seeds." in apart
    assert "lies wholly below the standard reward's under the strict, \"> 0\" and the \">= 0\" readings" in apart
    close = "\n".join(readme_block({"claim_paper": claim(), "fig3_rover": rover(1)}))
    assert "Under neither reading does the 95% interval of the heuristic's median first escape lie wholly below" in close
    assert "On the MuJoCo rover" not in "\n".join(readme_block({"claim_paper": claim()}))


def test_rows_of_a_reward_tuned_on_the_paper_models_seeds_are_said_to_be_on_tuning_seeds_only_when_they_are():
    def energy(first_seed: int) -> dict:
        rows = [run(r, first_seed + s, 1) for s in range(SEEDS) for r in ("heuristic", "standard", "energy_progress")]
        return study(rows, command="test", description="claim")

    assert "energy_progress reward were chosen on the paper model's seeds 0-19, and 20 of these runs' seeds" in page({"claim_paper": energy(0)})
    assert "on tuning seeds" not in page({"claim_paper": energy(1000)})


def test_the_single_lives_table_names_each_methods_budget_so_its_never_count_reads_against_it():
    from conftest import ROOT

    from selfrescue_mj.reports.learners_data import learners_section

    store = load_data(ROOT / "docs")["learners_rover"]
    rows = [r for r in rows_of(store) if r["episodes"] == 1 and r["learner"] == "q_learning" and r["reward"] == "standard"]
    assert rows and {r["max_steps"] for r in rows} == {30_000}

    def lives(data: dict) -> str:
        text = "\n".join(learners_section({"learners_rover": data}))
        return text.split("Single life, each method")[1]

    assert "| Q-learning, standard | 20 | 30,000 | " in lives(store)
    longer = copy.deepcopy(store)
    cap, episodes = longer["columns"].index("max_steps"), longer["columns"].index("episodes")
    changed = [row for row in longer["rows"] if row[episodes] == 1][:1]
    changed[0][cap] = 200_000
    assert " 30,000 to 200,000 | " in lives(longer)


def test_a_method_whose_seeds_repeat_a_training_is_counted_as_fewer_distinct_trainings():
    from selfrescue_mj.reports.learners_data import repeat_note

    rows = [run("standard", s, 10 + s, learner="sarsa_lambda", epsilon=0.0, first_escape_steps=500 + s, greedy_escape_steps=None)
            for s in range(SEEDS)]
    assert repeat_note(rows) == []
    rows[3] = {**rows[2], "seed": 3, "mean_steps": 130.0}  # the same training, evaluated from other random starts
    assert repeat_note(rows)[0].startswith("Distinct trainings, where some seeds repeat another seed's training") and "Sarsa(lambda) 19 of 20" in repeat_note(rows)[0]
    never = {"first_escape": None, "first_escape_steps": None, "steps": 50_000, "greedy_escape_steps": None, "bottom_escaped": False,
             "bottom_steps": 1000}
    rows = [{**run("standard", s, 10, learner="td3"), **never} for s in range(3)]
    assert repeat_note(rows) == []  # runs that never got out are alike only in their caps, not in how they trained


def fig4(slow_cell: tuple[int, float] | None = None, never: tuple[int, str] | None = None) -> dict:
    """A Fig. 4 study on two grids: alpha swept at epsilon 0.1, epsilon at alpha 0.5; the heuristic out in trial 1, the standard
    reward in 10 + n / 5 trials. ``slow_cell`` (n, alpha) makes the heuristic slower than the standard reward there; ``never``
    (n, reward) leaves that grid's runs at alpha 0.5 and epsilon 0.1 without an escape."""
    grid = [{"alpha": [0.1, 0.5], "bins": [5, 20], "epsilon": [0.1], "reward": ["standard", "heuristic"]},
            {"alpha": [0.5], "bins": [5, 20], "epsilon": [0.0, 0.1], "reward": ["standard", "heuristic"]}]
    cells = {(n, a, e) for g in grid for n in g["bins"] for a in g["alpha"] for e in g["epsilon"]}
    rows = []
    for n, alpha, epsilon in sorted(cells):
        for reward in ("standard", "heuristic"):
            first = 1 if reward == "heuristic" else 10 + n // 5
            if reward == "heuristic" and slow_cell == (n, alpha):
                first = 60
            if never == (n, reward) and (alpha, epsilon) == (0.5, 0.1):
                first = None
            rows += [run(reward, s, first, episodes=100, bins_x=n, bins_v=n, alpha=alpha, epsilon=epsilon) for s in range(SEEDS)]
    return study(rows, command="test", extra={"grid": grid, "budget": 100}, description="Fig. 4")


def test_fig4s_findings_and_its_survival_table_follow_the_data():
    text = page({"fig4_paper": fig4()})
    assert "its median first escape is below the standard reward's in 6 of the 6 cells (grid, alpha, epsilon), every cell." in text
    assert "the median trials rise with n: 11 at n = 5, 14 at n = 20." in text
    assert "| 20 | 1.00 / 1.00 | 0.00 / 0.00 |" in text  # the standard reward still in after trial 10, the heuristic out in trial 1
    assert "figures/fig4_survival_paper.png" in text
    slow = page({"fig4_paper": fig4(slow_cell=(20, 0.1))})
    assert "below the standard reward's in 5 of the 6 cells (grid, alpha, epsilon)." in slow and "every cell" not in slow
    never = page({"fig4_paper": fig4(never=(20, "heuristic"))})
    assert "| 20 | 1.00 / 1.00 | 1.00 / 1.00 |" in never  # censored runs keep the curve at 1
    assert "In 5 of its 6 cells its median first escape is within trial 2." in never
