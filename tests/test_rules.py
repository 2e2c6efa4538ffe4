"""Each rule across keys, written once in the core (`Params::validate`, the anchored law's
`Law::validate`) and mapped to the keys as written by `ciliahop.config.checks`, fires from the
API and from the command line, from overrides and from a config file, with the same one-line
message naming the key, its value and what is valid (and the file and line); and the core's
validation, the guard for direct callers of `ciliahop._core`, refuses the same key."""

from __future__ import annotations

from pathlib import Path

import ciliahop
import pytest
from ciliahop import ConfigError, _core, load_params
from ciliahop.cli import main
from click.testing import CliRunner

OUTLINE_CW = "[[0.05, 0.01], [0.05, -0.01], [-0.05, -0.01], [-0.05, 0.01]]"

# (overrides as --set texts, the key named, the message's start, what it says is valid)
RULES = {
    "anchored: axial damping": (
        ["cilia.damping_n_s_m=0.0"],
        "cilia.damping_n_s_m",
        "`cilia.damping_n_s_m` = 0: the anchored law needs an axial damping > 0",
        'give a value > 0 (N·s/m) or set `contact.law` = "printed"',
    ),
    "anchored: Coulomb friction": (
        ['contact.friction_law="smooth"'],
        "contact.friction_law",
        '`contact.friction_law` = "smooth" is a printed-law option',
        'use "coulomb" or set `contact.law` = "printed"',
    ),
    "anchored: unilateral": (
        ["contact.unilateral=false"],
        "contact.unilateral",
        "`contact.unilateral` = false is a printed-law option",
        'use true or set `contact.law` = "printed"',
    ),
    "eq. 7 under the printed law": (
        ['contact.law="printed"', "cilia.angle_deg=80"],
        "cilia.angle_deg",
        "`cilia.angle_deg` = 80 makes μ0·|tanφ| = 1.30 ≥ 1",
        "eq. 7 undefined for |φ| between 77.0° and 103.0° at μ0 = 0.23",
    ),
    "eq. 7 at anchored tips": (
        ['contact.tip_friction="eq7"', "cilia.angle_deg=80"],
        "cilia.angle_deg",
        "`cilia.angle_deg` = 80 makes μ0·|tanφ| = 1.30 ≥ 1",
        "eq. 7 undefined for |φ| between 77.0° and 103.0° at μ0 = 0.23",
    ),
    "coupled drive: rotor inertia": (
        ["motor.rotor_inertia_kg_m2=1e-8"],
        "motor.rotor_inertia_kg_m2",
        "`motor.rotor_inertia_kg_m2` = 1e-8 is not more than `motor.eccentric_mass_kg` · "
        "`motor.eccentric_radius_m`² = 1.08e-8",
        "J_r = J_M − m r_e² > 0 (J_M includes the eccentric mass) or set "
        '`motor.eccentric` = "centrifugal"',
    ),
    "coupled drive: reaction torque": (
        ['motor.reaction_torque="paper"'],
        "motor.reaction_torque",
        '`motor.reaction_torque` = "paper": the coupled drive applies the physical reaction',
        'use "physical" or set `motor.eccentric` = "centrifugal" (eqs. 8 and 11 as printed)',
    ),
    "coupled drive: gravity load torque": (
        ["motor.gravity_load_torque=true"],
        "motor.gravity_load_torque",
        "`motor.gravity_load_torque` = true: the coupled drive has the eccentric mass's weight",
        'use false or set `motor.eccentric` = "centrifugal"',
    ),
    "outline counter-clockwise": (
        [f"body.outline_m={OUTLINE_CW}"],
        "body.outline_m",
        "`body.outline_m` = [[0.05, 0.01], [0.05, -0.01], [-0.05, -0.01], [-0.05, 0.01]]: the "
        "vertices run clockwise",
        "give them counter-clockwise in the body frame (x forward, z up)",
    ),
}


def _overrides(texts: list[str]) -> dict[str, object]:
    return ciliahop.config.parse_assignments(texts)


@pytest.mark.parametrize("rule", RULES.values(), ids=RULES.keys())
def test_each_rule_fires_from_the_api_and_the_cli_with_one_message(rule, tmp_path: Path) -> None:
    texts, key, start, valid = rule
    with pytest.raises(ConfigError) as info:
        load_params(overrides=_overrides(texts))
    message = str(info.value)
    assert info.value.key == key
    assert message.startswith(start) and valid in message, message

    args = ["simulate", "--duration", "0.01"]
    for text in texts:
        args += ["--set", text]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert lines == [f"error: {message}"], result.output

    # from a config file: the same message, located at the key's line
    body = "\n".join(
        f"[{t.split('.')[0]}]\n{t.split('.', 1)[1].replace('=', ' = ', 1)}" for t in texts
    )
    config = tmp_path / "robot.toml"
    config.write_text(body + "\n", encoding="utf-8")
    with pytest.raises(ConfigError) as located:
        load_params(config=config)
    field = key.split(".", 1)[1]
    line = 1 + next(i for i, text in enumerate(body.splitlines()) if text.startswith(field))
    assert (Path(str(located.value.file)), located.value.line) == (config, line)
    assert str(located.value) == f"{config}:{line}: {message}"

    # the same file through the API's simulate and the command line's --config
    with pytest.raises(ConfigError) as simulated:
        ciliahop.simulate(0.01, config=config)
    assert str(simulated.value) == f"{config}:{line}: {message}"
    result = CliRunner().invoke(main, ["simulate", "--duration", "0.01", "--config", str(config)])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert lines == [f"error: {config}:{line}: {message}"], result.output


def test_the_eq7_rule_binds_only_where_eq7_is_in_use() -> None:
    # the isotropic anchored law has no μ0·|tanφ| limit: 80° loads
    assert load_params(overrides={"cilia.angle_deg": 80}).contact.uses_eq7 is False
    assert load_params(preset="paper").contact.uses_eq7 is True
    assert load_params(overrides={"contact.tip_friction": "eq7"}).contact.uses_eq7 is True
    # the predicate is the core's: every law and tip friction
    table = {
        (law, tip): _core.uses_eq7(law, tip)
        for law in ("anchored", "printed")
        for tip in ("isotropic", "eq7")
    }
    assert table == {
        ("anchored", "isotropic"): False,
        ("anchored", "eq7"): True,
        ("printed", "isotropic"): True,
        ("printed", "eq7"): True,
    }
    with pytest.raises(ValueError, match=r"`contact\.law` = \"stiff\""):
        _core.uses_eq7("stiff", "eq7")


@pytest.mark.parametrize("rule", RULES.values(), ids=RULES.keys())
def test_the_core_refuses_the_same_key_on_its_own(rule) -> None:
    texts, key, _, _ = rule
    d = load_params().to_core_dict()
    for name, value in _overrides(texts).items():
        section, field = name.split(".", 1)
        d[section][field] = [value] * 8 if section == "cilia" else value
    with pytest.raises(ValueError, match=r"`" + key.replace(".", r"\.") + r"(\[\d+\])?`"):
        _core.validate(d)
