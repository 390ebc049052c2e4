"""Bad input is refused before compiling, with the parameter and its allowed range named;
the CLI turns it into one line and exit status 2."""

import dataclasses
import subprocess
import sys

import pytest

from jaxfsi.scenes import shock_1d as sc
from jaxfsi.scenes.params import apply_overrides


@pytest.mark.parametrize(
    "setting, name",
    [
        ("fluid.rho0=0", "fluid.rho0"),
        ("fluid.rho0=-1000", "fluid.rho0"),
        ("fluid.c0=-1", "fluid.c0"),
        ("fluid.length=0", "fluid.length"),
        ("solid.rho=-2700", "solid.rho"),
        ("solid.E=0", "solid.E"),
        ("solid.E=-67.5e9", "solid.E"),
        ("solid.area=0", "solid.area"),
        ("solid.length=-1", "solid.length"),
        ("t_end=0", "t_end"),
        ("dt_f=-1e-7", "dt_f"),
        ("dt_s=0", "dt_s"),
        ("dt_f=1e-5", "fluid stability limit"),
        ("fluid.particles=5", "fluid.particles"),
        ("solid.elements=0", "solid.elements"),
        ("fluid.h_factor=0.5", "fluid.h_factor"),
        ("fluid.cfl=1.5", "fluid.cfl"),
        ("load.p0=nan", "load.p0"),
    ],
)
def test_bad_parameter_raises_value_error_naming_it(setting, name):
    p = apply_overrides(sc.Shock1DParams(), [setting])
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        sc.build(p)


def test_stability_error_states_the_allowed_range():
    p = apply_overrides(sc.Shock1DParams(), ["dt_f=1e-5"])
    with pytest.raises(ValueError, match=r"allowed: 0 < dt_f <= 1e-06"):
        sc.validate(p)
    # a coarse fluid (limit 1e-5 s) and a same step above the bar's limit l_e/c_s = 2e-6 s
    p = apply_overrides(sc.Shock1DParams(), ["fluid.particles=100", "dt_s=5e-6"])
    with pytest.raises(ValueError, match=r"solid stability limit .*allowed: 0 < dt_s <= 2e-06"):
        sc.validate(p)


@pytest.mark.parametrize(
    "settings, message",
    [
        (["scheme=mgc", "dt_f=1e-6", "dt_s=3e-7"], "integer"),
        (["scheme=same-step", "dt_f=1e-6", "dt_s=5e-7"], "dt_f == dt_s"),
        (["scheme=same-step", "m=2"], "m must be 1"),
        (["m=0", "scheme=mgc"], "m must be an integer >= 1"),
    ],
)
def test_step_ratio_rules(settings, message):
    p = apply_overrides(sc.Shock1DParams(), settings)
    with pytest.raises(ValueError, match=message):
        sc.validate(p)


def test_mgc_steps_from_the_limits():
    dt_f, dt_s, m = sc.time_steps(apply_overrides(sc.Shock1DParams(), ["scheme=mgc", "m=5", "dt_f=1e-6"]))
    assert (dt_f, dt_s, m) == (1e-6, 2e-7, 5)
    dt_f, dt_s, m = sc.time_steps(apply_overrides(sc.Shock1DParams(), ["scheme=mgc", "solid.elements=1000"]))
    assert (
        m == round(dt_f / dt_s)
        and m >= 2
        and dt_s <= sc.solid_limit(sc.Shock1DParams(solid=sc.SolidParams(elements=1000)))
    )


def test_unknown_or_malformed_settings():
    with pytest.raises(ValueError, match="unknown parameter"):
        apply_overrides(sc.Shock1DParams(), ["fluid.viscosity=1"])
    with pytest.raises(ValueError, match="one of linear, tait"):
        apply_overrides(sc.Shock1DParams(), ["fluid.eos=ideal"])
    with pytest.raises(ValueError, match="must be an integer"):
        apply_overrides(sc.Shock1DParams(), ["fluid.particles=10.5"])
    with pytest.raises(ValueError, match="name=value"):
        apply_overrides(sc.Shock1DParams(), ["solid.E"])


def test_overrides_and_auto():
    p = apply_overrides(sc.Shock1DParams(), ["solid.E=2e11", "fluid.c0=1400", "dt_f=auto", "load.kind=held"])
    assert p.solid.E == 2e11 and p.fluid.c0 == 1400 and p.dt_f is None and p.load.kind is sc.LoadKind.HELD


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "jaxfsi.cli", *args], capture_output=True, text=True, timeout=300)


def test_cli_bad_input_exits_2_with_one_line():
    res = _cli("run", "shock-1d", "--set", "solid.E=-1", "--out", "unused")
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "solid.E" in lines[0] and "Traceback" not in res.stderr


def test_cli_show_lists_every_parameter_with_units():
    res = _cli("show", "shock-1d")
    assert res.returncode == 0
    for name in (
        "fluid.rho0",
        "fluid.c0",
        "fluid.length",
        "fluid.particles",
        "fluid.eos",
        "solid.rho",
        "solid.E",
        "solid.area",
        "solid.length",
        "solid.elements",
        "load.p0",
        "load.kind",
        "t_end",
        "dt_f",
        "dt_s",
    ):
        assert name in res.stdout
    assert "kg/m^3" in res.stdout and "uniform|held" in res.stdout


def test_float64_needs_x64_is_a_clear_error():
    import jax

    with jax.enable_x64(False), pytest.raises(ValueError, match="jax_enable_x64"):
        sc.validate(dataclasses.replace(sc.Shock1DParams()))


def test_one_scheme_kind_and_each_scene_names_its_schemes():
    """One SchemeKind for every scene; a 2-D scene refuses a scheme it does not support,
    from the command line and from Python, naming the ones it does."""
    from jaxfsi.scenes import dam_break_elastic_wall as dbw
    from jaxfsi.scenes import hydrostatic_plate as hp
    from jaxfsi.scenes.params import SchemeKind

    assert sc.SchemeKind is hp.SchemeKind is dbw.SchemeKind is SchemeKind
    with pytest.raises(ValueError, match="scheme must be one of same-step, mgc, gc"):
        apply_overrides(hp.HydrostaticPlateParams(), ["scheme=fluid-gc"])
    with pytest.raises(ValueError, match="scheme must be one of same-step, gc, mgc"):
        dbw.validate(dbw.DamBreakElasticWallParams(scheme=SchemeKind.FLUID_SUBCYCLE))
    assert apply_overrides(sc.Shock1DParams(), ["scheme=fluid-gc"]).scheme is SchemeKind.FLUID_GC
