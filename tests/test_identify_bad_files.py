"""`jaxfsi identify` refuses a data file it cannot fit with one line on stderr and exit status
2, before anything is compiled: a file that is not HDF5, one without /series/, one without the
wanted series, one written by another scene."""

import re

import h5py
import numpy as np
import pytest

from jaxfsi.cli import main


def _run_file(path, scene="shock-1d", series=("interface_displacement",), group=True):
    """A minimal run file: the ``scene`` attribute and ``/series/t`` plus ``series``."""
    with h5py.File(path, "w") as f:
        if scene is not None:
            f.attrs["scene"] = scene
        if group:
            g = f.create_group("series")
            g["t"] = np.linspace(0.0, 1e-3, 11)
            for name in series:
                g[name] = np.zeros(11)
    return path


def _identify(path, capsys, *extra):
    rc = main(["identify", "shock-1d", "--data", str(path), "--fit", "solid.E=3e10", "--no-plots", *extra])
    err = capsys.readouterr().err
    return rc, err


def _not_hdf5(tmp_path):
    path = tmp_path / "run.h5"
    path.write_text("time,displacement\n0,0\n")
    return path


CASES = {
    "not HDF5": (_not_hdf5, "is not an HDF5 file"),
    "no /series/": (lambda tmp: _run_file(tmp / "run.h5", group=False), "has no /series/t"),
    "series missing": (
        lambda tmp: _run_file(tmp / "run.h5", series=("interface_velocity",)),
        r"series must be one of interface_velocity \(got 'interface_displacement'\)",
    ),
    "another scene": (
        lambda tmp: _run_file(tmp / "run.h5", scene="dam-break"),
        "was written by scene dam-break, not shock-1d",
    ),
    "missing file": (lambda tmp: tmp / "absent.h5", "does not exist"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_identify_refuses_bad_file_with_one_line(case, tmp_path, capsys):
    make, message = CASES[case]
    rc, err = _identify(make(tmp_path), capsys, "--out", str(tmp_path / "fit"))
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("jaxfsi: error: ")
    assert re.search(message, lines[0]), lines[0]
    assert not (tmp_path / "fit").exists()  # refused before anything ran


def test_a_file_without_scene_attribute_is_read(tmp_path):
    """The scene check needs the attribute; a file without it is not refused for that."""
    from jaxfsi.diff.data import read_observation

    path = _run_file(tmp_path / "run.h5", scene=None)
    obs = read_observation(path, scene="shock-1d")
    assert obs.series == "interface_displacement" and len(obs.t) == 11
