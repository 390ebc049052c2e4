"""Every script in benchmarks/ runs in its ``--smoke`` mode (tiny sizes, its results to a
temporary folder, never benchmarks/results) and writes a JSON whose measured numbers are
finite: a benchmark that stops running fails the tests.

Each script runs in its own process, as a user runs it (with the session's XLA compilation
cache, conftest.py, so programs that two scripts share compile once).
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"

#: per script: the JSON it writes and the entries that must be finite numbers (paths of keys
#: separated by "/"; "*": every item of a list or every value of a dict at that level)
EXPECTED = {
    "shock_1d.py": (
        "shock_1d.json",
        [
            "runs/*/compile_time_s",
            "runs/*/median_run_s",
            "runs/*/particle_steps_per_s",
            "runs/*/errors/displacement_l2",
            "runs/*/errors/pressure_l1",
        ],
    ),
    "speed_vs_error_1d.py": (
        "speed_vs_error_1d.json",
        [
            "cases/*/*/wall_time_s",
            "cases/*/*/compile_time_s",
            "cases/*/*/displacement_l2",
            "cases/*/*/speedup_vs_same_step",
            "cases/*/*/difference_vs_same_step_l2",
        ],
    ),
    "convergence_1d.py": (
        "convergence_1d.json",
        ["studies/*/fitted_orders/*", "studies/*/levels/*/wall_time_s", "studies/*/levels/*/displacement_l2"],
    ),
    "hard_cases_1d.py": (
        "hard_cases_1d.json",
        ["long/*/wall_time_s", "long/*/energy_max_relative_rise", "impedance/*/wall_time_s", "at_0.9_of_limits/*/m"],
    ),
    "seed_m1000.py": (
        "seed_m1000.json",
        ["displacement_difference_l2", "runs/*/wall_time_s", "runs/*/compile_time_s", "runs/*/errors/*"],
    ),
    "gradients.py": (
        "gradients.json",
        [
            "forward/median_s",
            "reverse/median_s",
            "forward_mode/median_s",
            "forward/compile_s",
            "ratio_reverse_to_forward",
            "ratio_forward_mode_to_forward",
        ],
    ),
    "dam_break_elastic_wall.py": (
        "dam_break_elastic_wall.json",
        ["runs/*/wall_time_s", "runs/*/compile_time_s", "runs/*/time_per_step_s", "runs/*/energy_max_relative_rise"],
    ),
    "dam_break_resolution.py": (
        "dam_break_resolution.json",
        ["runs/*/wall_time_s", "runs/*/compile_time_s", "runs/*/front_error_max_T_le_3", "runs/*/Z_at_T/*"],
    ),
    "fluid_2d.py": (
        "fluid_2d.json",
        [
            "sizes/*/particle_steps_per_s",
            "sizes/*/compile_s",
            "sizes/*/neighbour_build_s",
            "sizes/*/xla_bytes_per_particle",
            "memory/xla_bytes_per_particle_median/*",
            "rebuild_policy/*/list_builds_per_step",
            "profile_ms/*",
        ],
    ),
    "speed_vs_error_2d.py": (
        "speed_vs_error_2d.json",
        ["cases/*/wall_time_s", "cases/*/compile_time_s", "cases/*/midspan_mean_m", "cases/*/mean_error_fe"],
    ),
    "partition_2d.py": (
        "partition_2d.json",
        ["cases/*/ms_per_step/*", "cases/*/compile_s/*", "cases/*/slowdown", "cases/*/max_relative_difference/*"],
    ),
    "compile_times.py": (
        "compile_times.json",
        ["scenes/*/cold_compile_s", "scenes/*/warm_compile_s", "scenes/*/against/cold_ratio"],
    ),
    "compiler_options.py": (
        "compiler_options.json",
        ["cases/*/*/compile_median_s", "cases/*/*/call_median_s", "cases/*/*/compile_ratio", "cases/*/*/call_ratio"],
    ),
    "computed_once.py": (
        "computed_once.json",
        ["cases/*/*/compile_median_s", "cases/*/*/call_median_s", "cases/*/*/fusion_instructions"],
    ),
    "coupled_profile.py": (
        "coupled_profile.json",
        ["cases/*/macro_step_s", "cases/*/in_chunk/step_s", "cases/*/in_chunk/parts/*/kernel_s"],
    ),
    "micro_steps.py": (
        "micro_steps.json",
        [
            "cases/*/same_step/time_per_step_us",
            "cases/*/schemes/*/time_per_macro_step_us/*",
            "cases/*/schemes/*/fit_a_us",
            "cases/*/schemes/*/fit_b_us_per_micro_step",
        ],
    ),
    "sweep_throughput.py": (
        "sweep_throughput.json",
        ["sizes/*/compile_s", "sizes/*/median_s", "sizes/*/runs_per_s", "serial/runs_per_s", "serial/compile_s"],
    ),
}

#: scripts that name their JSON file with --out instead of taking a --results folder
OUT_FILE = {"compile_times.py", "coupled_profile.py"}
#: scripts whose JSON does not carry the ``smoke`` flag
NO_SMOKE_FLAG = {"compile_times.py", "coupled_profile.py", "fluid_2d.py"}

#: scripts that write a second JSON beside the first: (its name, the entries to check)
ALSO = {
    "dam_break_elastic_wall.py": (
        "dam_break_elastic_wall_resolutions.json",
        ["runs/*/t_reached_s", "runs/*/energy_max_relative_rise", "runs/*/particles_inside_obstacle_max"],
    ),
}

SCRIPTS = sorted(p.name for p in BENCH.glob("*.py") if not p.name.startswith("_"))


def _values(doc, path: str):
    """The values at ``path`` ("a/b/c") of ``doc`` ("*": all items at that level)."""
    nodes = [doc]
    for key in path.split("/"):
        nxt = []
        for node in nodes:
            if key == "*":
                nxt.extend(node.values() if isinstance(node, dict) else node)
            else:
                nxt.append(node[key])
        nodes = nxt
    return nodes


def test_the_expected_benchmarks_exist():
    """A renamed or removed script is noticed (a new one is smoke-run below all the same)."""
    assert SCRIPTS, "no benchmark scripts found"
    mine = {k for k in EXPECTED if k not in OUT_FILE}
    assert mine <= set(SCRIPTS), sorted(mine - set(SCRIPTS))


def _written(stdout: str) -> Path:
    """The JSON a script says it wrote (its last ``wrote PATH.json`` line)."""
    paths = [ln.split(" ", 1)[1].strip() for ln in stdout.splitlines() if ln.startswith("wrote ")]
    paths = [p for p in paths if p.endswith(".json")]
    assert paths, f"no 'wrote ....json' line in:\n{stdout[-2000:]}"
    return Path(paths[-1])


@pytest.mark.parametrize("script", SCRIPTS)
def test_benchmark_smoke(script, tmp_path):
    """A script without an entry in EXPECTED runs with ``--smoke`` alone and must say where it
    wrote its JSON (not benchmarks/results); one with an entry writes to ``tmp_path`` and its
    entries are checked."""
    name, paths = EXPECTED.get(script, (None, []))
    if name is None:
        target = []
    elif script in OUT_FILE:
        target = ["--out", str(tmp_path / name)]
    else:
        target = ["--results", str(tmp_path)]
    real = BENCH / "results" / (name or script.replace(".py", ".json"))
    res = subprocess.run(
        [sys.executable, str(BENCH / script), "--smoke", *target],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    written = tmp_path / name if name else _written(res.stdout)
    assert (BENCH / "results") not in written.resolve().parents, f"{script} wrote into benchmarks/results"
    docs = [(json.loads(written.read_text()), paths)]
    if script in ALSO:
        docs.append((json.loads((tmp_path / ALSO[script][0]).read_text()), ALSO[script][1]))
    for doc, paths in docs:
        _check_finite(script, doc, paths)
        if name is not None and script not in NO_SMOKE_FLAG:
            assert doc.get("smoke") is True, f"{script}: the JSON does not say it is a smoke run"
    # the real results are left alone (compared by content: a real run may write them meanwhile)
    assert not real.exists() or real.read_text() != written.read_text(), f"{script} wrote over {real}"


def _check_finite(script: str, doc: dict, paths: list[str]) -> None:
    """Every value at each of ``paths`` of ``doc`` is a finite number."""
    for path in paths:
        values = _values(doc, path)
        assert values, f"{script}: nothing at {path}"
        for v in values:
            assert isinstance(v, int | float) and not isinstance(v, bool), f"{script}: {path} = {v!r}"
            assert math.isfinite(v), f"{script}: {path} = {v!r}"
