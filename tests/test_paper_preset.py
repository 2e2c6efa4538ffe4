"""The `paper` preset (printed law, equilibrium start, the earlier tolerances) reproduces the
default of earlier versions: its output is stored in tests/data from before the contact model
was redesigned around the anchored law. It matched bit for bit until the event locator became
Anderson–Björck's: now every column is within 1.6e-9 of its largest value (the solver's rtol is
1e-8) and every event within 2.5e-11 s."""

from __future__ import annotations

from pathlib import Path

import ciliahop
import numpy as np

REFERENCE = Path(__file__).parent / "data" / "paper_preset_reference.npz"


def test_paper_preset_equals_the_stored_output_of_the_earlier_default():
    stored = np.load(REFERENCE)
    run = ciliahop.simulate(2.0, preset="paper", rate_hz=500.0, record_forces=True)
    assert run.contact_law == "printed"
    for name in stored.files:
        now = np.asarray(run.events["t_s"]) if name == "event_t_s" else np.asarray(run[name])
        reference = stored[name]
        assert now.shape == reference.shape and now.dtype == reference.dtype, name
        if name == "event_t_s":
            np.testing.assert_allclose(now, reference, rtol=0, atol=1e-10, err_msg=name)
        elif np.issubdtype(reference.dtype, np.integer):
            np.testing.assert_array_equal(now, reference, err_msg=name)  # contacts, modes
        else:
            scale = float(np.max(np.abs(reference))) or 1.0
            np.testing.assert_allclose(now, reference, rtol=0, atol=1e-8 * scale, err_msg=name)
    assert len(stored["t_s"]) == 1001 and len(stored["event_t_s"]) == 61


def test_the_anchored_default_differs_and_closes_its_energy_balance():
    run = ciliahop.simulate(2.0, rate_hz=500.0)
    assert run.contact_law == "anchored"
    stored = np.load(REFERENCE)
    assert not np.array_equal(np.asarray(run["x_m"]), stored["x_m"])
    s = run.summary
    budget = s["work_eccentric_j"] + s["dissipated_dampers_j"] + s["dissipated_friction_j"]
    assert abs(s["energy_created_j"]) < 1e-6 * budget
