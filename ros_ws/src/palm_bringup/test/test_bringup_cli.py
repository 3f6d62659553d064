"""The bringup's command line: what it refuses before anything starts."""

import pytest

from palm_bringup.bringup import parse_args, trial_folder, trials


def refusal(argv: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as exit_info:
        parse_args(argv)
    assert exit_info.value.code == 2
    return capsys.readouterr().err


@pytest.mark.parametrize(
    "argv,reason",
    [
        (["--seeds", "4,4"], "expected distinct seeds >= 0, got '4,4'"),
        (["--seeds", "4,x"], "expected comma-separated integers, got '4,x'"),
        (["--seeds", "-1"], "expected distinct seeds >= 0"),
        (["--seeds", "4,5", "--seed", "3"], "--seeds and --seed exclude each other"),
        (["--seeds", "4", "--nodes", "sim"], "--seeds runs trials: it needs the whole graph"),
    ],
)
def test_bad_seeds_are_refused_with_the_reason(argv, reason, capsys):
    assert reason in refusal(argv, capsys)


def test_seeds_give_a_folder_each_and_one_trial_the_run_folder(tmp_path):
    assert parse_args(["--seeds", "4, 5,6"]).seeds == [4, 5, 6]
    assert trial_folder(tmp_path, 7, several=True) == tmp_path / "seed_007"
    assert trial_folder(tmp_path, 7, several=False) == tmp_path
    several = {"trials": [{"seed": 4}, {"seed": 5}]}
    assert trials(several) == several["trials"] and trials({"seed": 4}) == [{"seed": 4}]
