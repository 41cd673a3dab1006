"""Parameter files: the sample files load with the paper's values; bad files name file, key, reason."""
from __future__ import annotations

import pytest

from rigreplay.models import ParameterError, load_rig, load_tire
from rigreplay.models.system import with_value


def test_sample_files_hold_appendix_ii(tire1, tire2, rig):
    assert tire1.kt_nm_per_rad == 53000 and tire1.ct_nms_per_rad == 1.1
    assert tire2.kt_table is not None and tire2.ct_nms_per_rad == 1.5
    assert (tire1.mu_s, tire1.mu_c, tire2.mu_s, tire2.mu_c) == (1.1, 0.75, 1.0, 0.6)
    assert tire1.kappa_per_m == pytest.approx(7 / (6 * 0.2))
    assert (rig.kst_nm_per_rad, rig.cst_nms_per_rad, rig.jw_kgm2, rig.normal_load_n) == (9400, 9, 0.2, 2100)
    # Figure 8's axis ranges: ~4000 Nm/rad near 0 rad, ~11000 Nm/rad at 0.15 rad
    assert tire2.tangent_stiffness_nm_per_rad(0.0) == 4000
    assert tire2.tangent_stiffness_nm_per_rad(0.15) == 11000


GOOD_TIRE = (SAMPLE := """
name = "t"
kt_nm_per_rad = 53000.0
ct_nms_per_rad = 1.1
jr_kgm2 = 0.4
radius_m = 0.27
patch_length_m = 0.2
sigma0_per_m = 623.0
sigma1_s_per_m = 1.72
sigma2_s_per_m = 0.0
mu_s = 1.1
mu_c = 0.75
vs_mps = 10.0
alpha = 0.75
""")


def _write(tmp_path, text):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    return f


@pytest.mark.parametrize(
    "edit, key, reason",
    [
        (lambda s: s + "colour = 3\n", "colour", "unknown key"),
        (lambda s: s.replace("jr_kgm2 = 0.4\n", ""), "jr_kgm2", "missing"),
        (lambda s: s.replace("radius_m = 0.27", "radius_m = nan"), "radius_m", "finite"),
        (lambda s: s.replace("radius_m = 0.27", "radius_m = inf"), "radius_m", "finite"),
        (lambda s: s.replace("ct_nms_per_rad = 1.1", "ct_nms_per_rad = 0.0"), "ct_nms_per_rad", "> 0"),
        (lambda s: s.replace("sigma0_per_m = 623.0", "sigma0_per_m = -623.0"), "sigma0_per_m", "> 0"),
        (lambda s: s.replace("mu_s = 1.1", 'mu_s = "high"'), "mu_s", "number"),
        (lambda s: s.replace("kt_nm_per_rad = 53000.0\n", ""), "kt_nm_per_rad", "exactly one"),
        (lambda s: s.replace("kt_nm_per_rad = 53000.0\n", "")
         + "[kt_table]\ndeflection_rad = [0.0, 0.1, 0.05]\ntangent_nm_per_rad = [1.0, 2.0, 3.0]\n",
         "kt_table.deflection_rad", "increasing"),
        (lambda s: s.replace("kt_nm_per_rad = 53000.0\n", "")
         + "[kt_table]\ndeflection_rad = [0.0, 0.1]\ntangent_nm_per_rad = [1.0, -2.0]\n",
         "kt_table.tangent_nm_per_rad", "> 0"),
        (lambda s: s + 'kappa_rule = "parabolic"\n', "kappa_rule", "unknown rule"),
        (lambda s: s + "[[[", None, "not valid TOML"),
    ],
)
def test_bad_tire_file_names_file_key_reason(tmp_path, edit, key, reason):
    f = _write(tmp_path, edit(GOOD_TIRE))
    with pytest.raises(ParameterError) as info:
        load_tire(f)
    err = info.value
    assert err.source == str(f) and err.key == key and reason in err.reason
    assert str(f) in str(err) and (key is None or key in str(err))


def test_good_tire_loads_and_missing_file_is_clear(tmp_path):
    assert load_tire(_write(tmp_path, GOOD_TIRE)).kt_nm_per_rad == 53000
    with pytest.raises(ParameterError, match="no such file"):
        load_tire(tmp_path / "absent.toml")


def test_rig_validation(tmp_path):
    f = _write(tmp_path, 'suspension = "floppy"\ndrum_mass_kg = 400\nnormal_load_n = 2100\n')
    with pytest.raises(ParameterError, match="suspension"):
        load_rig(f)
    f = _write(tmp_path, 'suspension = "compliant"\ndrum_mass_kg = 400\nnormal_load_n = 2100\n')
    with pytest.raises(ParameterError, match="kst_nm_per_rad: missing"):
        load_rig(f)
    f = _write(tmp_path, 'suspension = "rigid"\ndrum_mass_kg = 400\nnormal_load_n = 2100\n')
    assert load_rig(f).model_states == 3


def test_with_value_replaces_one_field(tire2, rig):
    t, r = with_value(tire2, rig, "kt_nm_per_rad", 20000)
    assert t.kt_nm_per_rad == 20000 and t.kt_table is None and r is rig
    t, r = with_value(tire2, rig, "kst_nm_per_rad", 1234)
    assert r.kst_nm_per_rad == 1234 and t is tire2
    with pytest.raises(ParameterError, match="not a parameter"):
        with_value(tire2, rig, "colour", 1)


def test_the_kernel_parameter_table_packs_every_field_at_its_index(tire1, rig):
    """Each named parameter, set to its own value, lands where the kernel reads it (kernel.py
    names the indices independently of the table)."""
    from rigreplay.models import kernel as k
    from rigreplay.models.system import KERNEL_PARAMETERS, pack

    named = {"radius_m": k.R, "jr_kgm2": k.JR, "jw_kgm2": k.JW, "ct_nms_per_rad": k.CT, "kt_nm_per_rad": k.KT,
             "kst_nm_per_rad": k.KST, "cst_nms_per_rad": k.CST, "sigma0_per_m": k.S0, "sigma1_s_per_m": k.S1,
             "sigma2_s_per_m": k.S2, "mu_s": k.MUS, "mu_c": k.MUC, "vs_mps": k.VS, "alpha": k.ALPHA,
             "kappa_per_m": k.KAPPA, "normal_load_n": k.FZ, "drum_mass_kg": k.M}
    assert {kp.name: kp.index for kp in KERNEL_PARAMETERS} == named
    t, r = tire1, rig
    for i, kp in enumerate(KERNEL_PARAMETERS):
        t, r = with_value(t, r, kp.name, 1000.0 + i)
    p, _ = pack(t, r)
    for i, kp in enumerate(KERNEL_PARAMETERS):
        assert p[kp.index] == 1000.0 + i


def test_a_parameter_the_kernel_does_not_read_cannot_be_varied(tire1, rig):
    with pytest.raises(ParameterError, match="patch_length_m.*kappa_per_m"):
        with_value(tire1, rig, "patch_length_m", 0.3)
